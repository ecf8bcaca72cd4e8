"""glider-sweep full: the full combinatorial study (B1) in a new or resumed folder."""

from __future__ import annotations

import argparse

from sweeps.cli import folder
from sweeps.errors import UsageError
from sweeps.spec import FULL_PRESETS, StudySpec, preset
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
    run = folder.open_run(args, COMMAND, spec.to_dict(), spec.preset)
    folder.announce(run)
    run_full(run, spec)
    folder.finish(run, RESULTS_CSV, args.allow_nonfinite)
