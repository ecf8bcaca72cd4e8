"""B2 taken from a committed run instead of computed again (about 4 min on 2 cores).

B2 (sweeps.stages.optimum) depends only on the simulator, the pilots' optimiser and
its own settings: not on the learner, the cues or the preset's training. Every
committed run in docs/ holds it. A new run copies a committed run's optimum/ when
all of these hold, and computes it otherwise:

- the committed run's code was clean (``git_dirty`` false) and its optimum stage
  finished, with both files;
- B2's settings (B2_SETTINGS) are the same, and the CSV's start coordinates are the
  evaluation starts this run flies;
- it computed on the same devices, with the same jax and jaxlib;
- none of B2's code (B2_CODE) differs from the commit that ran its optimum stage,
  in this working tree (uncommitted and untracked files count).

The run's manifest then names the source in ``built_on["optimum"]``, and its report
says so ("Built on:").
"""

from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path
from typing import Any

from sweeps.storage.atomic import atomic_path
from sweeps.storage.rundir import _git, read_json, versions
from sweeps.storage.schema import MANIFEST, OPTIMUM, OPTIMUM_CSV, OPTIMUM_TRAJECTORIES

#: What B2's numbers depend on, relative to the repository's root.
B2_CODE = ("glider_jax", "pilots", "agents/acting.py", "agents/contract.py",
           "sweeps/stages/optimum.py", "pyproject.toml")
#: The spec fields that set B2.
B2_SETTINGS = ("optimum_restarts", "optimum_iterations", "optimum_fine_iterations",
               "seed", "eval_starts")
#: The libraries whose versions must match.
B2_LIBRARIES = ("jax", "jaxlib")


def committed_runs() -> Path | None:
    """The repository's docs/ (where committed runs live), or None without git."""
    root = _git("rev-parse", "--show-toplevel")
    return None if root is None else Path(root) / "docs"


def code_unchanged_since(commit: str, paths: tuple[str, ...],
                         root: Path | None = None) -> bool:
    """Whether ``paths`` in the working tree of ``root`` (default: this source
    tree) equal their state at ``commit``: no tracked change and no untracked
    file git does not ignore. False without git, or for an unknown commit."""
    top = str(root) if root is not None else _git("rev-parse", "--show-toplevel")
    if top is None or _git("-C", top, "cat-file", "-e", f"{commit}^{{commit}}"
                           ) is None:
        return False
    changed = _git("-C", top, "diff", "--name-only", commit, "--", *paths)
    untracked = _git("-C", top, "ls-files", "--others", "--exclude-standard", "--",
                     *paths)
    return changed == "" and untracked == ""


def _as_json(value: Any) -> Any:
    return json.loads(json.dumps(value))


def _csv_starts(file: Path) -> list[list[float]] | None:
    try:
        with file.open(newline="") as f:
            return [[float(r["start_x"]), float(r["start_y"])]
                    for r in csv.DictReader(f)]
    except (OSError, KeyError, ValueError):
        return None


def _matches(folder: Path, spec: Any, starts: list, devices: list[str],
             root: Path | None) -> bool:
    """Whether the committed run in ``folder`` may lend its B2 (module doc)."""
    optimum = folder / OPTIMUM
    if not ((folder / MANIFEST).is_file() and (optimum / OPTIMUM_CSV).is_file()
            and (optimum / OPTIMUM_TRAJECTORIES).is_file()):
        return False
    m = read_json(folder / MANIFEST, "a committed run's manifest")
    here = versions()
    same = (m.get("git_dirty") is False and "optimum" in m.get("stages_done", [])
            and m.get("devices") == devices
            and all(m.get("versions", {}).get(k) == here[k] for k in B2_LIBRARIES)
            and all(m.get("spec", {}).get(k, object()) == _as_json(getattr(spec, k))
                    for k in B2_SETTINGS)
            and _csv_starts(optimum / OPTIMUM_CSV) == _as_json(starts))
    commit = m.get("stage_commits", {}).get("optimum", "")
    return same and code_unchanged_since(commit, B2_CODE, root)


def optimum_source(spec: Any, starts: list, devices: list[str],
                   runs: Path | None = None, root: Path | None = None
                   ) -> Path | None:
    """The first committed run (sorted folders of ``runs``, default docs/) whose
    B2 this run may take, or None: compute it."""
    runs = committed_runs() if runs is None else runs
    if runs is None or not runs.is_dir():
        return None
    for folder in sorted(p for p in runs.iterdir() if p.is_dir()):
        if _matches(folder, spec, starts, devices, root):
            return folder
    return None


def copy_optimum(source: Path, folder: Path) -> None:
    """Copy ``source``/optimum's files into ``folder``, each through a temporary
    file, the CSV last (a folder with the CSV holds a finished B2)."""
    folder.mkdir(parents=True, exist_ok=True)
    for name in (OPTIMUM_TRAJECTORIES, OPTIMUM_CSV):
        with atomic_path(folder / name) as tmp:
            shutil.copyfile(source / OPTIMUM / name, tmp)
