"""The paper's study end to end: train (S0 + S4), fly (S0-S4, B3), bound (B2),
plot, report.

Stages, each recorded in the manifest when finished, so a resumed run redoes none:
train (chunked, checkpointed), evaluate, optimum, figures, report.
"""

from __future__ import annotations

import time
from pathlib import Path

import jax
import numpy as np

from glider_jax.sharding import stack_trees
from sweeps.analysis import aggregate, figures, report
from sweeps.spec import EVAL_STARTS, StudySpec
from sweeps.stages import select as selection
from sweeps.stages.fly import RolloutBatch, cue_candidates, fly, rows
from sweeps.stages.mask import masking_flights, own_cue_flights
from sweeps.stages.train import BatchTrainer, train_all
from sweeps.storage.policies import load_policies, read_selection, save_policies
from sweeps.storage.results import write_csv, write_json, write_npz
from sweeps.storage.rundir import RunDir

AGENTS = "agents"
OPTIMUM = "optimum"
TRAJECTORY_KEYS = ("pos_ned", "airspeed", "euler", "setpoints", "altitude")


def _train_stage(run: RunDir, trainer: BatchTrainer, on_chunk) -> None:
    t0 = time.perf_counter()
    spec, table = trainer.spec, trainer.table
    validator = selection.Validator(spec, table)

    def snapshot(k, state):
        selection.save_snapshot(run.path, k, state, validator)

    state, first = train_all(trainer, run.path, on_chunk=on_chunk,
                             snapshot=snapshot)
    if not (run.path / AGENTS / "agents.json").is_file():
        kept, chunk, val_r = selection.kept_policies(run.path, trainer.n_chunks,
                                                     state)
        save_policies(run.path / AGENTS, kept, spec, table, trainer.config,
                      selection={"kept_chunk": chunk.tolist(),
                                 "validation_R": val_r.tolist()})
    if first is not None:
        run.add_time("train_first_chunk_incl_compile", first)
    run.finish("train", time.perf_counter() - t0)


def _merge(*batches: RolloutBatch) -> RolloutBatch:
    out = RolloutBatch()
    for b in batches:
        out.agent_index += b.agent_index
        out.params += b.params
        out.labels += b.labels
    return out


def _trajectories(flown: dict, select: np.ndarray) -> dict[str, np.ndarray]:
    info = flown["trajectory"]["info"]
    out = {k: info[k][select] for k in TRAJECTORY_KEYS}
    out["valid"] = flown["trajectory"]["valid"][select]
    out["obs"] = flown["trajectory"]["obs"][select]
    return out


def _evaluate_stage(run: RunDir, spec: StudySpec) -> None:
    t0 = time.perf_counter()
    policy, table, _ = load_policies(run.path / AGENTS)
    key = jax.random.fold_in(jax.random.PRNGKey(spec.seed), 10_000)
    s0 = [i for i, a in enumerate(table) if a.group == "S0"]
    s4 = [i for i, a in enumerate(table) if a.group == "S4"]
    starts = spec.eval_starts
    own = _merge(own_cue_flights(table, s0, "S0", starts),
                 own_cue_flights(table, s4, "S4", starts))
    flown_own = fly(policy, own, key, label="S0+S4")
    chosen = read_selection(run.path / AGENTS)
    own_rows = _with_selection(rows(own, flown_own, table), chosen)
    best = aggregate.best_s0_agent(own_rows)
    ref = np.array([r["agent"] == best and r["stage"] == "S0" for r in own_rows])
    traj = _trajectories(flown_own, ref)  # one flight per listed start, in order
    candidates = np.zeros((len(EVAL_STARTS), traj["obs"].shape[-1], 5))
    for i, s in enumerate(starts):
        candidates[s] = cue_candidates(traj["obs"][i], traj["valid"][i])
    masked = masking_flights(best, candidates, starts)
    flown_masked = fly(policy, masked, jax.random.fold_in(key, 1), label="S1-S3")
    pilot_rows, pilot_traj = _pilot_flights(starts, jax.random.fold_in(key, 2))
    all_rows = (own_rows
                + _with_selection(rows(masked, flown_masked, table), chosen)
                + pilot_rows)
    write_csv(run.path / "results.csv", all_rows, overwrite=True)
    s4_traj = _trajectories(flown_own, np.array([r["stage"] == "S4"
                                                 for r in own_rows]))
    write_npz(run.path / "trajectories.npz", candidates=candidates,
              reference_start=np.asarray(starts),
              **{f"reference_{k}": v for k, v in traj.items()},
              **{f"s4_{k}": v for k, v in s4_traj.items()},
              s4_agent=np.array([r["agent"] for r in own_rows
                                 if r["stage"] == "S4"]), **pilot_traj)
    write_json(run.path / "results.json",
               {"rows": all_rows, "best_s0_agent": best,
                "summary": summaries(all_rows)})
    run.finish("evaluate", time.perf_counter() - t0)


def _with_selection(own_rows: list[dict], chosen: dict) -> list[dict]:
    """Add each agent's kept chunk and validation R (stages.select) to its rows."""
    for r in own_rows:
        r["kept_chunk"] = chosen["kept_chunk"][r["agent"]]
        r["validation_R"] = chosen["validation_R"][r["agent"]]
    return own_rows


def _pilot_flights(starts, key) -> tuple[list[dict], dict[str, np.ndarray]]:
    """B3: the classical thermalling pilot from the same starts, same air."""
    from glider_jax import SoaringEnv
    from pilots.thermalling import ThermallingPilot, fly_pilot
    from sweeps.stages.mask import eval_params

    env = SoaringEnv()
    params = stack_trees([eval_params(EVAL_STARTS[s], ()) for s in starts])
    keys = jax.random.split(key, len(starts))
    ret, traj = jax.jit(jax.vmap(lambda p, k: fly_pilot(ThermallingPilot(), env, p,
                                                        k)))(params, keys)
    traj = jax.tree.map(np.asarray, traj)
    valid = traj["valid"].astype(bool)
    out = []
    for i, s in enumerate(starts):
        terminated = valid[i].sum() < valid.shape[1]
        out.append({"stage": "B3", "cues_live": "classical", "held_cue": "",
                    "fixed_choice": "live", "agent": -1, "agent_group": "B3",
                    "agent_cues": "classical", "train_start_x": "",
                    "train_start_y": "", "seed": "", "eval_start": s,
                    "eval_start_x": EVAL_STARTS[s][0],
                    "eval_start_y": EVAL_STARTS[s][1], "R": float(ret[i]),
                    "steps": int(valid[i].sum()), "survived": bool(not terminated),
                    "gained_energy": bool(ret[i] > 0)})
    return out, {"b3_pos_ned": traj["pos_ned"], "b3_valid": traj["valid"],
                 "b3_start": np.asarray(starts)}


def summaries(all_rows: list[dict]) -> dict:
    """Every aggregate the figures and the report use (JSON-ready)."""
    best = aggregate.best_s0_agent(all_rows)
    baseline = np.full(len(EVAL_STARTS), np.nan)
    for r in all_rows:
        if r["stage"] == "S0" and r["agent"] == best:
            baseline[r["eval_start"]] = r["R"]
    pairs = aggregate.s3_pairs_table(all_rows)
    groups = aggregate.s4_groups(all_rows)
    pilot = np.full(len(EVAL_STARTS), np.nan)
    for r in all_rows:
        if r["stage"] == "B3":
            pilot[r["eval_start"]] = r["R"]
    return {
        "baseline_all_live": baseline,
        "classical_pilot": pilot,
        "s1_missing": aggregate.s1_missing(all_rows, baseline),
        "s2_single": aggregate.s2_single(all_rows),
        "s3_pairs": pairs,
        "table5": aggregate.table5(pairs, baseline),
        "s4_groups": {f"{k[0]}@{k[1][0]:g},{k[1][1]:g}": v
                      for k, v in groups.items()},
    }


def _optimum_stage(run: RunDir, spec: StudySpec) -> None:
    """B2: the reachable bound from each evaluation start (run/optimum/)."""
    from sweeps.stages.optimum import CSV_NAME, run_optimum

    folder = run.path / OPTIMUM
    if (folder / CSV_NAME).is_file():  # written by an attempt killed after it
        return
    run_optimum(folder, restarts=spec.optimum_restarts,
                iterations=spec.optimum_iterations,
                fine_iterations=spec.optimum_fine_iterations, key_seed=spec.seed,
                starts=[EVAL_STARTS[s] for s in spec.eval_starts])


def run_paper(run: RunDir, spec: StudySpec, on_chunk=None) -> None:
    """Run (or continue) every stage of the study in ``run``'s folder."""
    run.manifest["devices"] = [str(d) for d in jax.devices()]
    run.save()
    if not run.done("train"):
        _train_stage(run, BatchTrainer(spec), on_chunk)
    if not run.done("evaluate"):
        _evaluate_stage(run, spec)
    if not run.done("optimum"):
        t0 = time.perf_counter()
        _optimum_stage(run, spec)
        run.finish("optimum", time.perf_counter() - t0)
    if not run.done("figures"):
        t0 = time.perf_counter()
        figures.make_all(Path(run.path))
        run.finish("figures", time.perf_counter() - t0)
    if not run.done("report"):
        t0 = time.perf_counter()
        report.write_report(Path(run.path))
        run.finish("report", time.perf_counter() - t0)
