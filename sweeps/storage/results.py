"""Tidy results on disk: CSV (one row per rollout), JSON, trajectories (npz)."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import numpy as np

from sweeps.distributed import is_main
from sweeps.storage.atomic import atomic_path, atomic_write_text

COLUMNS = (
    "stage", "cues_live", "held_cue", "fixed_choice", "agent", "agent_group",
    "agent_cues", "train_start_x", "train_start_y", "seed", "eval_start",
    "eval_start_x", "eval_start_y", "R", "steps", "survived", "gained_energy",
    "kept_chunk", "validation_R", "nonfinite", "end",
)


def write_csv(path: Path, rows: list[dict], columns=COLUMNS,
              overwrite: bool = False) -> None:
    """Write rows atomically; refuses to replace an existing file unless told
    (a resumed stage rewrites what its interrupted attempt left). Process 0
    writes; the others return."""
    if not is_main():
        return
    if path.exists() and not overwrite:
        raise FileExistsError(f"refusing to overwrite {path}")
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(columns), extrasaction="ignore")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: row.get(k, "") for k in columns})
    atomic_write_text(path, buf.getvalue())


def read_csv(path: Path) -> list[dict]:
    """Rows back with numbers and flags parsed."""
    ints = {"agent", "seed", "eval_start", "steps", "kept_chunk"}
    floats = {"train_start_x", "train_start_y", "eval_start_x", "eval_start_y", "R",
              "validation_R", "R_random", "R_warm", "R_flown", "R_refined",
              "R_reference"}
    flags = {"survived", "gained_energy", "nonfinite"}
    out = []
    with path.open() as f:
        for row in csv.DictReader(f):
            for k in ints & row.keys():  # empty: not applicable (e.g. B3's seed)
                row[k] = int(row[k]) if row[k] != "" else None
            for k in floats & row.keys():
                row[k] = float(row[k]) if row[k] != "" else None
            for k in flags & row.keys():
                row[k] = row[k] == "True"
            out.append(row)
    return out


def to_json(obj) -> str:
    """JSON text of ``obj`` as the run folder writes it (arrays as lists)."""
    return json.dumps(obj, indent=1, sort_keys=True, default=_jsonable)


def write_json(path: Path, obj) -> None:
    if not is_main():
        return
    atomic_write_text(path, to_json(obj))


def _jsonable(x):
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    raise TypeError(f"cannot write {type(x).__name__} as JSON")


def write_npz(path: Path, **arrays) -> None:
    if not is_main():
        return
    with atomic_path(path) as tmp:
        np.savez_compressed(tmp, **arrays)
