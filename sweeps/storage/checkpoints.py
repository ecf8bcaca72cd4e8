"""The training batch on disk: chunk checkpoints and per-chunk metrics.

After chunk k the whole batch is checkpointed (orbax, through agents.
save_checkpoint) into ``checkpoints/chunk_kkkk`` by an atomic folder write, so a
folder with that name is always complete; a resumed run restores the newest one
and continues bit-identically. Its metrics go to ``train_metrics/chunk_kkkk.npz``.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

import agents
from sweeps.distributed import is_main
from sweeps.storage.atomic import atomic_path, collective_path
from sweeps.storage.schema import TRAIN_METRICS

METRICS = TRAIN_METRICS


def _name(k: int) -> str:
    return f"chunk_{k:04d}"


def complete_chunks(folder: Path) -> list[int]:
    """Indices of the complete chunk checkpoints in ``folder``, ascending."""
    if not folder.is_dir():
        return []
    done = []
    for entry in folder.iterdir():
        if entry.name.startswith("chunk_") and entry.name[6:].isdigit():
            try:
                agents.read_meta(entry)
                done.append(int(entry.name[6:]))
            except (agents.CheckpointError, FileNotFoundError):
                continue
    return sorted(done)


def chunk_path(folder: Path, k: int) -> Path:
    return folder / _name(k)


def remove_stale(folder: Path) -> None:
    """Remove the temporary folders a killed attempt left in ``folder``
    (process 0; sync before looking at the folder on the others)."""
    if not is_main():
        return
    for stale in folder.glob(".chunk_*") if folder.is_dir() else ():
        shutil.rmtree(stale, ignore_errors=True)


def save_chunk(folder: Path, k: int, state, config: agents.TD3Config,
               keep: int = 2) -> None:
    """Checkpoint the batch after chunk k; keep only the newest ``keep``.

    Collective: every process saves its shards (orbax), process 0 the rest.
    """
    folder.mkdir(exist_ok=True)
    with collective_path(chunk_path(folder, k)) as tmp:
        agents.save_checkpoint(tmp, state, config, extra={"chunk": k})
    if not is_main():
        return
    for old in complete_chunks(folder)[:-keep]:
        shutil.rmtree(chunk_path(folder, old))


def save_metrics(run_path: Path, k: int, metrics) -> None:
    """Chunk k's training metrics, (agents, blocks) host arrays, as one npz
    (process 0)."""
    if not is_main():
        return
    out = run_path / METRICS
    out.mkdir(exist_ok=True)
    with atomic_path(out / f"{_name(k)}.npz") as tmp:
        np.savez(tmp, **{name: np.asarray(v) for name, v in metrics.items()})


def load_metrics(run_path: Path) -> dict[str, np.ndarray]:
    """Training metrics of all chunks, concatenated: (agents, blocks) each."""
    files = sorted((run_path / METRICS).glob("chunk_*.npz"))
    parts = [dict(np.load(f)) for f in files]
    return {k: np.concatenate([p[k] for p in parts], axis=1) for k in parts[0]}
