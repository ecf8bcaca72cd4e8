"""glider-sweep full: the full combinatorial study (B1) in a new or resumed folder."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from sweeps.distributed import is_main
from sweeps.errors import UsageError
from sweeps.spec import FULL_PRESETS, StudySpec, preset
from sweeps.stages.fly import refuse_nonfinite
from sweeps.storage.results import read_csv
from sweeps.storage.rundir import MANIFEST, RunDir
from sweeps.storage.schema import RESULTS_CSV

COMMAND = "full"


def _preset_key(saved_name: str) -> str | None:
    """The --preset that made a saved spec ('full-quick' -> 'quick')."""
    return next((k for k, s in FULL_PRESETS.items() if s.preset == saved_name), None)


def full_spec(args: argparse.Namespace) -> StudySpec:
    """The preset named, or the resumed run's own spec (which must agree)."""
    if args.resume is None:
        try:
            return preset(args.preset, FULL_PRESETS)
        except ValueError as err:
            raise UsageError(f"--preset: {err}") from err
    own = RunDir.spec_of(args.resume) or {}
    key = _preset_key(own.get("preset"))
    if args.preset is not None and key is not None and args.preset != key:
        raise UsageError(f"--preset {args.preset} with --resume {args.resume}: that "
                         f"run is preset {key!r}; allowed: its own preset or none")
    try:
        return StudySpec.from_dict(own)
    except ValueError as err:
        raise UsageError(f"{args.resume / MANIFEST}: {err}") from err


def cmd_full(args: argparse.Namespace) -> None:
    """Run B1 into a new folder (--out) or continue one (--resume)."""
    from sweeps.full_study import run_full

    spec = full_spec(args)
    if args.resume is not None:
        run = RunDir.open(args.resume, COMMAND, spec.to_dict(),
                          allow_dirty=args.allow_dirty)
    else:
        out = args.out or Path("runs") / (
            f"{spec.preset}-{time.strftime('%Y%m%d-%H%M%S')}")
        run = RunDir.create(out, COMMAND, spec.to_dict(),
                            allow_dirty=args.allow_dirty)
    if is_main():
        print(f"run folder: {run.path}", file=sys.stderr)
    run_full(run, spec)
    if is_main():
        print(f"done: {run.path / 'report.md'}", file=sys.stderr)
        refuse_nonfinite(read_csv(run.path / RESULTS_CSV), args.allow_nonfinite,
                         str(run.path))
