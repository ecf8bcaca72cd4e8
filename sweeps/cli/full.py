"""glider-sweep full: the full combinatorial study (B1) in a new or resumed folder."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from sweeps.airs import AIR_CONDITIONS
from sweeps.analysis.combinatorial_beside import beside_record
from sweeps.cli import folder
from sweeps.cli.robust import check_reference
from sweeps.distributed import is_main
from sweeps.errors import UsageError
from sweeps.spec import FULL_PRESETS, StudySpec, preset
from sweeps.storage.results import write_json
from sweeps.storage.rundir import MANIFEST, RunDir
from sweeps.storage.schema import BESIDE, REPORT_STAGE, RESULTS_CSV, SUMMARY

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


def _beside(path: Path) -> dict:
    """--beside's record (beside.json), checked before anything is written: a
    finished B1 folder."""
    try:
        manifest = RunDir.read_manifest(path)
    except UsageError as err:
        raise UsageError(f"--beside {path}: {err}") from err
    if manifest.command != COMMAND or not (path / SUMMARY).is_file():
        why = (f"it was made by {manifest.command!r}" if manifest.command != COMMAND
               else f"it has no {SUMMARY} yet")
        raise UsageError(f"--beside {path}: {why}; allowed: a finished B1 folder "
                         "(glider-sweep full)")
    return beside_record(folder.portable(path), manifest.git_revision,
                         manifest.spec, json.loads((path / SUMMARY).read_text()))


def _keep_beside(run: RunDir, beside: dict) -> None:
    """beside.json and the manifest's built_on; a finished report is redrawn."""
    run.manifest.built_on["beside"] = beside["folder"]
    if REPORT_STAGE in run.manifest.stages_done:
        run.manifest.stages_done.remove(REPORT_STAGE)
    if is_main():
        write_json(run.path / BESIDE, beside)
    run.save()


def cmd_full(args: argparse.Namespace) -> None:
    """Run B1 into a new folder (--out) or continue one (--resume), beside an
    earlier one (--beside)."""
    from sweeps.full_study import run_full

    spec = full_spec(args)
    if spec.air == "real":  # S5's reference, checked before anything is written
        from sweeps.full_study import REAL_AIR_REFERENCE

        check_reference(REAL_AIR_REFERENCE, AIR_CONDITIONS, "S5's reference")
    beside = None if args.beside is None else _beside(args.beside)
    run = folder.open_run(args, COMMAND, spec.to_dict(), spec.preset)
    if beside is not None:
        _keep_beside(run, beside)
    folder.announce(run)
    run_full(run, spec)
    folder.finish(run, RESULTS_CSV, args.allow_nonfinite)
