"""What every command that writes a run folder does around its study: open the
folder it resumes or create the new one, say where it is, and at the end say
where the report is and refuse a run with a non-finite flight (exit status 3)
unless --allow-nonfinite."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from sweeps.distributed import is_main
from sweeps.stages.fly import refuse_nonfinite
from sweeps.storage.results import read_csv
from sweeps.storage.rundir import RunDir, portable  # noqa: F401 (re-exported)
from sweeps.storage.schema import REPORT


def default_out(name: str) -> Path:
    """runs/NAME-YYYYmmdd-HHMMSS: a new folder's place when --out is not given."""
    return Path("runs") / f"{name}-{time.strftime('%Y%m%d-%H%M%S')}"


def open_run(args: argparse.Namespace, command: str, spec: dict,
             name: str) -> RunDir:
    """--resume DIR's folder, else a new one at --out (or default_out(name)),
    refusing uncommitted code for a folder under docs/ unless --allow-dirty."""
    if args.resume is not None:
        return RunDir.open(args.resume, command, spec, allow_dirty=args.allow_dirty)
    out = args.out if args.out is not None else default_out(name)
    return RunDir.create(out, command, spec, allow_dirty=args.allow_dirty)


def announce(run: RunDir) -> None:
    """The folder, on stderr (process 0)."""
    if is_main():
        print(f"run folder: {run.path}", file=sys.stderr)


def finish(run: RunDir, results: str, allow_nonfinite: bool) -> None:
    """The report's path, then the non-finite check of the folder's ``results``
    CSV (process 0)."""
    if is_main():
        print(f"done: {run.path / REPORT}", file=sys.stderr)
        refuse_nonfinite(read_csv(run.path / results), allow_nonfinite,
                         str(run.path))
