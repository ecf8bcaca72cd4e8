"""glider-sweep robust: S5, a run's agents, B3 and B2 in a table of real air."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from sweeps.cli import folder
from sweeps.distributed import is_main
from sweeps.errors import UsageError
from sweeps.robust_study import STAGE, run_robust
from sweeps.spec import AIR_CONDITIONS, AIRS, RETIRED_AIR_CONDITIONS
from sweeps.stages import robust
from sweeps.storage.policies import read_agents
from sweeps.storage.results import write_json
from sweeps.storage.rundir import RunDir
from sweeps.storage.schema import (
    BESIDE,
    MANIFEST,
    ROBUST_CSV,
    SUMMARY,
    agents_folder,
    robust_built_on,
)
from sweeps.study import record_devices

COMMAND = STAGE


def parse_conditions(text: str) -> tuple[str, ...]:
    """'all' or names joined by ',' -> condition names (the paper's air first)."""
    if text == "all":
        return AIR_CONDITIONS
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    unknown = [n for n in names if n not in AIRS + RETIRED_AIR_CONDITIONS]
    if unknown or not names:
        raise UsageError(f"--conditions {text!r}: {(unknown or [''])[0]!r} is unknown;"
                         f" allowed: 'all' or names joined by ',' from "
                         f"{', '.join(AIRS)}")
    return ("paper",) + tuple(n for n in names if n != "paper")


def cmd_robust(args: argparse.Namespace) -> None:
    """Fly every condition into a new folder (--out) or continue one (--resume)."""
    if args.resume is not None:
        spec = RunDir.spec_of(args.resume) or {}
        run = RunDir.open(args.resume, COMMAND, spec,
                          allow_dirty=args.allow_dirty)
    else:
        if args.run is None or args.out is None:
            raise UsageError("RUN_DIR and --out DIR are required for a new folder "
                             "(or --resume DIR alone); allowed: a run folder with "
                             "saved agents and a new folder")
        read_agents(agents_folder(args.run))  # refuses a folder without agents, early
        own = [n for n in (args.own_optimum or "").split(",") if n.strip()]
        if own:
            parse_conditions(",".join(own))  # refuses unknown names
        spec = {"preset": COMMAND, "run": folder.portable(args.run),
                "conditions": list(parse_conditions(args.conditions)),
                "own_optimum": [n.strip() for n in own],
                "restarts": args.restarts, "iterations": args.iterations,
                "fine_iterations": args.fine_iterations, "seed": 0,
                "refine_windows": args.refine_windows,
                "air_versions": {c.name: c.air_version for c in robust.CONDITIONS
                                 if c.name in parse_conditions(args.conditions)},
                "optimum_from": (None if args.optimum_from is None
                                 else folder.portable(args.optimum_from)),
                **_reference_from(args)}
        if spec["optimum_from"] is not None:
            check_reference(Path(spec["optimum_from"]),
                                [n for n in spec["conditions"] if n not in own])
        if spec.get("reference_from") is not None:
            check_reference(Path(spec["reference_from"]), spec["conditions"],
                                "--reference-from")
        beside = None if args.beside is None else _beside(args.beside,
                                                          spec["conditions"])
        run = RunDir.create(args.out, COMMAND, spec, allow_dirty=args.allow_dirty)
        run.manifest.built_on = robust_built_on(spec)
        if beside is not None and is_main():
            write_json(run.path / BESIDE, beside)
    record_devices(run)
    folder.announce(run)
    run_robust(run, spec)
    folder.finish(run, ROBUST_CSV, args.allow_nonfinite)


def _reference_from(args: argparse.Namespace) -> dict:
    """--reference-from's spec entries: the folder, no B2 search and no receding
    windows here; refused beside --optimum-from or --own-optimum (B2 is not
    searched at all)."""
    if args.reference_from is None:
        return {}
    if args.optimum_from is not None or args.own_optimum:
        given = "--optimum-from" if args.optimum_from is not None else "--own-optimum"
        raise UsageError(f"--reference-from {args.reference_from} with {given}: the "
                         "whole reference is taken, no B2 is searched here; "
                         "allowed: one of them")
    return {"reference_from": folder.portable(args.reference_from),
            "refine_windows": 0}


def check_reference(folder: Path, names, option: str = "--optimum-from") -> None:
    """An earlier robust folder of seed 0 asked for every condition (each one's
    B2 is read when that condition flies: the folder may still be running)."""
    spec = (RunDir.spec_of(folder) or {}) if (folder / MANIFEST).is_file() else {}
    missing = [n for n in names if n not in spec.get("conditions", [])]
    if spec.get("preset") != COMMAND or spec.get("seed") != 0 or missing:
        why = ("it is not a robust folder" if spec.get("preset") != COMMAND else
               f"it has no condition {missing[0]!r}" if missing else
               f"seed {spec.get('seed')!r}")
        raise UsageError(f"{option} {folder}: {why}"
                         + "; allowed: a robust folder of seed 0 with every "
                           "condition asked for"
                         + (f", or --own-optimum {','.join(missing)}"
                            if missing and option == "--optimum-from" else ""))
    versions = spec.get("air_versions") or {}  # a folder without them: version 1
    current = {c.name: c.air_version for c in robust.CONDITIONS}
    stale = [n for n in names if versions.get(n, 1) != current[n]]
    if stale:
        raise UsageError(
            f"{option} {folder}: its {stale[0]!r} flew air version "
            f"{versions.get(stale[0], 1)}, this code draws version "
            f"{current[stale[0]]} (the same key draws other air now); allowed: "
            + (f"--own-optimum {','.join(stale)} (B2 found here again)"
               if option == "--optimum-from" else
               "a folder that flew today's air, or --conditions without "
               + ", ".join(stale)))


def _beside(folder: Path, names) -> dict:
    """What the report needs of the robust folder given as --beside (its summary
    and its agents' run), checked as --optimum-from is: seed 0, every condition,
    finished."""
    check_reference(folder, names, "--beside")
    if not (folder / SUMMARY).is_file():
        raise UsageError(f"--beside {folder}: it has no {SUMMARY} yet; allowed: a "
                         "finished robust folder")
    return {"folder": str(folder), "agents": RunDir.spec_of(folder)["run"],
            "summary": json.loads((folder / SUMMARY).read_text())}


