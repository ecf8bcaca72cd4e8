"""glider-sweep robust: S5, a run's agents, B3 and B2 in a table of real air."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from sweeps.analysis import robust as analysis
from sweeps.distributed import is_main, sync
from sweeps.errors import UsageError
from sweeps.recipe import flight_env, learner_config
from sweeps.spec import AIR_CONDITIONS, EVAL_STARTS, RETIRED_AIR_CONDITIONS
from sweeps.stages import robust
from sweeps.stages.fly import refuse_nonfinite
from sweeps.storage.policies import load_policies, read_agents
from sweeps.storage.results import read_csv, write_csv, write_json
from sweeps.storage.rundir import RunDir
from sweeps.storage.schema import (
    BESIDE,
    CONDITIONS,
    OPTIMUM_CSV,
    ROBUST_CSV,
    SUMMARY,
    agents_folder,
    robust_built_on,
)
from sweeps.study import record_devices

COMMAND = "robust"


def parse_conditions(text: str) -> tuple[str, ...]:
    """'all' or names joined by ',' -> condition names (the paper's air first)."""
    if text == "all":
        return AIR_CONDITIONS
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    unknown = [n for n in names if n not in AIR_CONDITIONS + RETIRED_AIR_CONDITIONS]
    if unknown or not names:
        raise UsageError(f"--conditions {text!r}: {(unknown or [''])[0]!r} is unknown;"
                         f" allowed: 'all' or names joined by ',' from "
                         f"{', '.join(AIR_CONDITIONS)}")
    return ("paper",) + tuple(n for n in names if n != "paper")


def _portable(path: Path) -> str:
    """``path`` as the manifest keeps it: relative to the working folder where
    it lies inside it (no machine path in a committed run), else absolute."""
    full, here = path.resolve(), Path.cwd().resolve()
    return str(full.relative_to(here)) if full.is_relative_to(here) else str(full)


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
        spec = {"preset": COMMAND, "run": _portable(args.run),
                "conditions": list(parse_conditions(args.conditions)),
                "own_optimum": [n.strip() for n in own],
                "restarts": args.restarts, "iterations": args.iterations,
                "fine_iterations": args.fine_iterations, "seed": 0,
                "air_versions": {c.name: c.air_version for c in robust.CONDITIONS
                                 if c.name in parse_conditions(args.conditions)},
                "optimum_from": (None if args.optimum_from is None
                                 else _portable(args.optimum_from))}
        if spec["optimum_from"] is not None:
            _check_optimum_from(Path(spec["optimum_from"]),
                                [n for n in spec["conditions"] if n not in own])
        beside = None if args.beside is None else _beside(args.beside,
                                                          spec["conditions"])
        run = RunDir.create(args.out, COMMAND, spec, allow_dirty=args.allow_dirty)
        run.manifest.built_on = robust_built_on(spec)
        if beside is not None and is_main():
            write_json(run.path / BESIDE, beside)
    record_devices(run)
    if is_main():
        print(f"folder: {run.path}", file=sys.stderr)
    policy, table, run_spec = load_policies(agents_folder(Path(spec["run"])),
                                            learner_config)
    env = flight_env(run_spec)
    by_name = {c.name: c for c in robust.CONDITIONS}
    for name in spec["conditions"]:
        if not run.done(f"{COMMAND}:{name}"):
            t0 = time.perf_counter()
            _condition(run, by_name[name], policy, env, table, spec)
            run.finish(f"{COMMAND}:{name}", time.perf_counter() - t0)
            sync(f"robust {name}")
    if is_main():
        _write_outputs(run, spec)
        print(f"done: {run.path / 'report.md'}", file=sys.stderr)
        refuse_nonfinite(read_csv(run.path / ROBUST_CSV), args.allow_nonfinite,
                         str(run.path))


def _condition(run: RunDir, condition, policy, env, table, spec: dict) -> None:
    """One condition's rows and references, in conditions/NAME.csv and .json; the
    policies fly in ``env`` (sweeps.recipe.flight_env of their run's spec)."""
    key = robust.condition_key(spec["seed"], condition.name)
    agent_rows, agent_actions = robust.fly_agents(policy, condition, table, key, env)
    pilot_rows, pilot_actions = robust.fly_classical(condition, key)
    rows = agent_rows + pilot_rows
    random_R = _random_optimum(run, condition, key, spec)
    seeds, flown_R = robust.warm_starts(
        rows, np.concatenate([agent_actions, pilot_actions]), len(EVAL_STARTS))
    warm_R = robust.optimum_R(condition, key, 0, spec["iterations"],
                              spec["fine_iterations"], init_actions=seeds)
    folder = run.path / CONDITIONS
    if is_main():
        folder.mkdir(exist_ok=True)
    write_csv(folder / f"{condition.name}.csv", rows, overwrite=True)
    fair = robust.fair_optimum(random_R, warm_R, flown_R)
    if not condition.own_optimum:  # the paper's air: its reference bounds it too
        fair = np.maximum(fair, _references(run.path, "paper")["optimum_R"])
    write_json(folder / f"{condition.name}.json",
               {"optimum_R": fair.tolist(),
                "random_R": random_R.tolist(), "warm_R": warm_R.tolist(),
                "flown_R": flown_R.tolist(), "what": condition.what})


def _random_optimum(run: RunDir, condition, key, spec: dict) -> np.ndarray:
    """B2 from random restarts alone, (8,) J/kg: from --optimum-from's folder,
    optimised here, or (cue noise: the same air) the paper's air's."""
    if (spec.get("optimum_from")
            and condition.name not in spec.get("own_optimum", [])):
        return _optimum_from(Path(spec["optimum_from"]), condition.name)
    if condition.own_optimum:
        return robust.optimum_R(condition, key, spec["restarts"], spec["iterations"],
                                spec["fine_iterations"])
    return _references(run.path, "paper")["random_R"]


def _references(folder: Path, name: str) -> dict[str, np.ndarray]:
    """A condition's references from conditions/NAME.json: optimum_R (what S5
    scores against) and random_R (B2 from random restarts alone; a folder
    written before the warm start holds it as optimum_R)."""
    saved = json.loads((folder / CONDITIONS / f"{name}.json").read_text())
    out = {k: np.asarray(v) for k, v in saved.items() if k.endswith("_R")}
    out.setdefault("random_R", out["optimum_R"])
    return out


def _check_optimum_from(folder: Path, names, option: str = "--optimum-from"
                        ) -> None:
    """An earlier robust folder of seed 0 asked for every condition (each one's
    B2 is read when that condition flies: the folder may still be running)."""
    spec = RunDir.spec_of(folder) or {}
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
    _check_optimum_from(folder, names, "--beside")
    if not (folder / SUMMARY).is_file():
        raise UsageError(f"--beside {folder}: it has no {SUMMARY} yet; allowed: a "
                         "finished robust folder")
    return {"folder": str(folder), "agents": RunDir.spec_of(folder)["run"],
            "summary": json.loads((folder / SUMMARY).read_text())}


def _optimum_from(folder: Path, name: str) -> np.ndarray:
    """B2 of condition ``name`` from an earlier robust folder: its
    conditions/NAME.json, or the rows of its optimum.csv (a committed run)."""
    file = folder / CONDITIONS / f"{name}.json"
    if not file.is_file() and (folder / OPTIMUM_CSV).is_file():
        rows = [r for r in read_csv(folder / OPTIMUM_CSV) if r["condition"] == name]
        if len(rows) == len(EVAL_STARTS):
            rows.sort(key=lambda r: int(r["eval_start"]))
            column = "R_random" if "R_random" in rows[0] else "R"
            return np.asarray([float(r[column]) for r in rows])
    if not file.is_file():
        raise UsageError(f"--optimum-from {folder}: no B2 for {name!r} yet; "
                         "allowed: continue with --resume once that folder has it")
    return _references(folder, name)["random_R"]


def _write_outputs(run: RunDir, spec: dict) -> None:
    """robust.csv, optimum.csv, summary.json, robust.png and report.md."""
    names = spec["conditions"]
    rows, refs = [], {}
    for name in names:
        rows += read_csv(run.path / CONDITIONS / f"{name}.csv")
        refs[name] = _references(run.path, name)
    write_csv(run.path / ROBUST_CSV, rows, overwrite=True)
    columns = ("condition", "eval_start", "start_x", "start_y", *OPTIMUM_REFERENCES)
    opt_rows = [{"condition": n, "eval_start": s, "start_x": EVAL_STARTS[s][0],
                 "start_y": EVAL_STARTS[s][1],
                 **{c: float(refs[n][k][s]) if k in refs[n] else ""
                    for c, k in OPTIMUM_REFERENCES.items()}}
                for n in names for s in range(len(EVAL_STARTS))]
    write_csv(run.path / OPTIMUM_CSV, opt_rows, columns=columns, overwrite=True)
    what = {c.name: c.what for c in robust.CONDITIONS}
    analysis.write_summary_and_report(
        run.path, run.manifest, rows, {n: refs[n]["optimum_R"] for n in names},
        what, random_optimum={n: refs[n]["random_R"] for n in names})


#: optimum.csv's reference columns (J/kg) and the conditions/NAME.json keys they
#: hold: R, what S5 scores against (robust.fair_optimum); R_random, B2 from
#: random restarts alone (the reference before the warm start); R_warm, B2
#: warm-started from the flown flights; R_flown, the best flight flown there.
OPTIMUM_REFERENCES = {"R": "optimum_R", "R_random": "random_R", "R_warm": "warm_R",
                      "R_flown": "flown_R"}
