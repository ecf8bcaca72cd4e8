"""S5 end to end (docs/study.md, S5): a run's agents, the classical pilot (B3)
and the optimum (B2) in every condition of a robust folder's spec, one stage per
condition, then the tables, the figure and the report.

Each condition's stage writes conditions/NAME.csv (every flight) and
conditions/NAME.json (the references: B2 from random restarts, B2 warm-started
from the flown flights, the best flight, and the fair optimum S5 scores
against; with --reference-from, an earlier folder's fair optimum raised to the
best flight, and no B2 search) and is recorded in the manifest when finished, so
a resumed folder redoes none. The command line (sweeps.cli.robust) checks the
options and makes the folder; this module computes.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import jax
import numpy as np

from sweeps import airs
from sweeps.airs import AIR_CONDITIONS
from sweeps.analysis import robust as analysis
from sweeps.distributed import is_main, sync
from sweeps.errors import UsageError
from sweeps.recipe import flight_env, learner_config
from sweeps.spec import EVAL_STARTS
from sweeps.stages import robust
from sweeps.storage.policies import load_policies
from sweeps.storage.results import read_csv, write_csv, write_json
from sweeps.storage.rundir import RunDir
from sweeps.storage.schema import CONDITIONS, OPTIMUM_CSV, ROBUST_CSV, agents_folder

#: The manifest's stage names: STAGE:NAME per condition.
STAGE = "robust"


def reference_spec(agents_run: str, reference: str,
                   conditions: tuple[str, ...] = AIR_CONDITIONS) -> dict:
    """The spec of a robust folder that flies ``agents_run``'s agents in
    ``conditions`` against ``reference``'s whole reference (what ``glider-sweep
    robust RUN --reference-from REFERENCE`` records; no B2 settings, none is
    searched); paths as the manifest keeps them."""
    return {"preset": STAGE, "run": agents_run, "conditions": list(conditions),
            "own_optimum": [], "restarts": None, "iterations": None,
            "fine_iterations": None, "seed": 0, "refine_windows": 0,
            "air_versions": {c.name: c.air_version for c in robust.CONDITIONS
                             if c.name in conditions},
            "optimum_from": None, "reference_from": reference}


def run_robust(run: RunDir, spec: dict) -> None:
    """Fly (or continue) every condition of ``spec`` (a robust folder's: its
    agents' run, conditions, B2's settings, seed), then write the outputs.

    Each condition compiles its own flights and B2 searches, and none is reused
    by the next, so the compiled code is dropped after each (jax.clear_caches
    releases its memory maps; the first S5 of docs/real-air-run/robust grew
    from 2.4 to 5.9 GiB over eight conditions and died in LLVM, "Cannot
    allocate memory")."""
    policy, table, run_spec = load_policies(agents_folder(Path(spec["run"])),
                                            learner_config)
    env = flight_env(run_spec)
    for name in spec["conditions"]:
        if not run.done(f"{STAGE}:{name}"):
            t0 = time.perf_counter()
            _condition(run, airs.air(name), policy, env, table, spec)
            run.finish(f"{STAGE}:{name}", time.perf_counter() - t0)
            jax.clear_caches()
            sync(f"robust {name}")
    if is_main():
        _write_outputs(run, spec)


def _condition(run: RunDir, condition, policy, env, table, spec: dict) -> None:
    """One condition's rows and references, in conditions/NAME.csv and .json; the
    policies fly in ``env`` (sweeps.recipe.flight_env of their run's spec)."""
    key = robust.condition_key(spec["seed"], condition.name)
    agent_rows, agent_actions = robust.fly_agents(policy, condition, table, key, env)
    pilot_rows, pilot_actions = robust.fly_classical(condition, key)
    rows = agent_rows + pilot_rows
    seeds, flown_R = robust.warm_starts(
        rows, np.concatenate([agent_actions, pilot_actions]), len(EVAL_STARTS))
    if spec.get("reference_from"):
        refs = _reference_from(Path(spec["reference_from"]), condition.name, flown_R)
    else:
        refs = _searched_references(run, condition, key, spec, seeds, flown_R)
    if not condition.own_optimum:  # the paper's air: its reference bounds it too
        refs["optimum_R"] = np.fmax(refs["optimum_R"],
                                    _references(run.path, "paper")["optimum_R"])
    folder = run.path / CONDITIONS
    if is_main():
        folder.mkdir(exist_ok=True)
    write_csv(folder / f"{condition.name}.csv", rows, overwrite=True)
    write_json(folder / f"{condition.name}.json",
               {**{k: v.tolist() for k, v in refs.items() if v is not None},
                "what": condition.what})


def _searched_references(run: RunDir, condition, key, spec: dict, seeds,
                         flown_R: np.ndarray) -> dict[str, np.ndarray | None]:
    """B2 searched here: from random restarts (or --optimum-from's), warm-started
    from the flown flights ``seeds`` and refined; the fair reference is the best
    of them and of the flights (robust.fair_optimum). (8,) J/kg each."""
    random_R = _random_optimum(run, condition, key, spec)
    warm_R, refined_R = robust.warm_optimum(
        condition, key, spec["iterations"], spec["fine_iterations"], seeds,
        spec.get("refine_windows", 0))
    return {"optimum_R": robust.fair_optimum(random_R, warm_R, flown_R, refined_R),
            "random_R": random_R, "warm_R": warm_R, "flown_R": flown_R,
            "refined_R": refined_R}


def _reference_from(folder: Path, name: str, flown_R: np.ndarray
                    ) -> dict[str, np.ndarray]:
    """--reference-from's: that folder's fair reference of condition ``name``
    (reference_R) raised to the best flight flown here (optimum_R), beside its
    B2 from random restarts. (8,) J/kg each."""
    taken = _saved_references(folder, name, "--reference-from")
    return {"optimum_R": np.fmax(taken["optimum_R"], flown_R),
            "reference_R": taken["optimum_R"], "random_R": taken["random_R"],
            "flown_R": flown_R}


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


def _optimum_from(folder: Path, name: str) -> np.ndarray:
    """B2 from random restarts of condition ``name`` from an earlier robust
    folder (--optimum-from), (8,) J/kg."""
    return _saved_references(folder, name, "--optimum-from")["random_R"]


def _saved_references(folder: Path, name: str, option: str
                      ) -> dict[str, np.ndarray]:
    """Condition ``name``'s optimum_R and random_R in an earlier robust folder:
    its conditions/NAME.json, or the rows of its optimum.csv (a committed run;
    one older than the warm start holds B2 from random restarts as R)."""
    file = folder / CONDITIONS / f"{name}.json"
    if not file.is_file() and (folder / OPTIMUM_CSV).is_file():
        rows = [r for r in read_csv(folder / OPTIMUM_CSV) if r["condition"] == name]
        if len(rows) == len(EVAL_STARTS):
            rows.sort(key=lambda r: int(r["eval_start"]))
            column = "R_random" if "R_random" in rows[0] else "R"
            return {"optimum_R": np.asarray([float(r["R"]) for r in rows]),
                    "random_R": np.asarray([float(r[column]) for r in rows])}
    if not file.is_file():
        raise UsageError(f"{option} {folder}: no B2 for {name!r} yet; "
                         "allowed: continue with --resume once that folder has it")
    return _references(folder, name)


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
#: warm-started from the flown flights; R_flown, the best flight flown there;
#: R_refined, R_warm's sequence refined in receding windows (pilots.receding;
#: empty for folders made without --refine-windows); R_reference, the reference
#: taken whole from --reference-from's folder (then R is it raised to R_flown,
#: and R_warm and R_refined are empty).
OPTIMUM_REFERENCES = {"R": "optimum_R", "R_random": "random_R", "R_warm": "warm_R",
                      "R_flown": "flown_R", "R_refined": "refined_R",
                      "R_reference": "reference_R"}
