"""glider-sweep paper: the paper's study S0-S4 in a new or a resumed run folder."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from sweeps.cli import options
from sweeps.distributed import is_main
from sweeps.errors import UsageError
from sweeps.spec import StudySpec, preset
from sweeps.stages.fly import refuse_nonfinite
from sweeps.storage.results import read_csv
from sweeps.storage.rundir import MANIFEST, RunDir
from sweeps.storage.schema import RESULTS_CSV
from sweeps.study import run_paper


def _default_out(preset: str) -> Path:
    return Path("runs") / f"paper-{preset}-{time.strftime('%Y%m%d-%H%M%S')}"


def _spec(args: argparse.Namespace) -> StudySpec:
    """The preset named, or the resumed run's own spec, with the overrides given."""
    name = args.preset
    own = RunDir.spec_of(args.resume) if args.resume is not None else None
    if own is not None and name is None:
        name = own.get("preset")
    try:
        spec = preset(name)
    except ValueError as err:
        raise UsageError(f"--preset: {err}") from err
    if own is not None and own.get("preset") == spec.preset:
        try:  # the run's own spec, overrides included
            spec = StudySpec.from_dict(own)
        except ValueError as err:
            raise UsageError(f"{args.resume / MANIFEST}: {err}") from err
    return options.with_spec_options(spec, args, "paper")


def cmd_paper(args: argparse.Namespace) -> None:
    """Run the study into a new folder (--out) or continue one (--resume)."""
    spec = _spec(args)
    command = "paper"
    if args.resume is not None:
        run = RunDir.open(args.resume, command, spec.to_dict(),
                          allow_dirty=args.allow_dirty)
    else:
        run = RunDir.create(args.out or _default_out(spec.preset), command,
                            spec.to_dict(), allow_dirty=args.allow_dirty)
    if is_main():
        print(f"run folder: {run.path}", file=sys.stderr)
    run_paper(run, spec)
    if is_main():
        print(f"done: {run.path / 'report.md'}", file=sys.stderr)
        refuse_nonfinite(read_csv(run.path / RESULTS_CSV), args.allow_nonfinite,
                         str(run.path))
