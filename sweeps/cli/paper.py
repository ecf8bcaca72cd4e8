"""glider-sweep paper: the paper's study S0-S4 in a new or a resumed run folder."""

from __future__ import annotations

import argparse

from sweeps.cli import folder, options
from sweeps.errors import UsageError
from sweeps.spec import StudySpec, preset
from sweeps.storage.rundir import MANIFEST, RunDir
from sweeps.storage.schema import RESULTS_CSV
from sweeps.study import run_paper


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
    run = folder.open_run(args, command, spec.to_dict(), f"paper-{spec.preset}")
    folder.announce(run)
    run_paper(run, spec)
    folder.finish(run, RESULTS_CSV, args.allow_nonfinite)
