"""Issue 23's research probe: train a few agents in one training air, then fly
every snapshot in S5's conditions (docs/paper-run/robust's air and fair reference)
and in draws of the training air (per kind, with why flights end).

    python research/real_air_probe.py OUT --air real --cues all \
        --seeds 4 --steps 35000 [--p-paper 0.4 --ramp 20000 --critic-air ...]
    python research/real_air_probe.py OUT --baseline docs/paper-run

The distribution's fields are flags (``--p-gedeon``, ``--w0 LOW,HIGH``, ``--radius``,
``--p-paper-turb``, ...): ``--p-paper 0 --p-allen 0 --p-gedeon 0 --max-thermals 1
--offset 0 --w0 8,8 --radius 50,50 --max-wind 0 --p-turb 1 --max-noise 0`` trains in
the paper's thermal with turbulence only (docs/learners.md, Real air: the
turbulence specialist).
``--crash-cost`` trains with CrashCostRealAir: a terminated step also costs the
energy the glider had left (docs/learners.md, Real air: what each technique bought).

Writes OUT/result.json: per chunk and seed the training metrics, the validation R
in the paper's air (16 headings, the study's rule), the in-distribution R per kind
and end reasons, and R per S5 condition (mean over the 8 starts) with R / B2.
A research script: not part of the CLI (issue 23 integrates the recipe later).
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import math
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import agents
from agents.evaluate import batched_rollouts
from glider_jax import SoaringEnv
from glider_jax.env import specific_energy
from glider_jax.memory import CueMemory
from glider_jax.real_air import (
    RealAirDistribution,
    RealAirEnv,
)
from glider_jax.sharding import stack_trees
from glider_jax.turbulence import von_karman_turbulence
from glider_jax.varied_air import VariedAirEnv
from sweeps.recipe import REWARD_SCALE, STUDY_TD3
from sweeps.spec import ALL_CUES, EVAL_STARTS, eval_params
from sweeps.stages.fly import RolloutBatch, fly
from sweeps.stages.robust import CONDITIONS, condition_key, condition_params
from sweeps.stages.select import validation_headings

DEG = math.pi / 180.0
#: S5's fair reference per condition and start (today's air, seed 0), J/kg.
OPTIMUM = Path(__file__).resolve().parents[1] / "docs/paper-run/robust/optimum.csv"
REASONS = ("survived", "low", "slow", "fast", "stall", "other")


def b2_table() -> dict[str, np.ndarray]:
    out: dict[str, list] = {}
    with open(OPTIMUM) as f:
        for r in csv.DictReader(f):
            out.setdefault(r["condition"], [0.0] * 8)[int(r["eval_start"])] = float(
                r["R"])
    return {k: np.asarray(v) for k, v in out.items()}


class RecordedVaried(VariedAirEnv):
    """VariedAirEnv whose step_env puts a record of the draw in info["air"]
    (kind 1 Gaussian / 2 Gedeon, thermals, wind, turbulence factor, noise)."""

    def __init__(self, *args, **kw):
        super().__init__(*args, **kw)
        self._ref = float(von_karman_turbulence(
            jax.random.PRNGKey(0), None, "moderate",
            n_modes=self.distribution.turbulence_modes).sigma()[2])

    def step_env(self, key, state, action, params=None):
        out = super().step_env(key, state, action, params)
        air = state.air
        rec = jnp.stack([1.0 + air.gedeon,
                         jnp.sum(jnp.asarray(air.gaussian.w0) > 0).astype(jnp.float32),
                         jnp.hypot(air.gaussian.north, air.gaussian.east),
                         air.gust.sigma()[2] / self._ref,
                         state.noise_std[0] / 0.02, 1.0, 100.0]).astype(jnp.float32)
        info = dict(out[5], air=rec)
        return out[:5] + (info,)


class CrashCostRealAir(RealAirEnv):
    """RealAirEnv whose terminated step also costs the specific energy the glider
    still had above the floor (g (h - h_min) + V_a^2 / 2, J/kg): a training-only
    shaping under which ending a flight early never pays."""

    def step_env(self, key, state, action, params=None):
        out = super().step_env(key, state, action, params)
        p = self.default_params if params is None else params
        info = out[5]
        h = jnp.maximum(info["altitude"], p.min_altitude)
        lost = specific_energy(p, h, info["airspeed"]) - (
            p.airframe.gravity * p.min_altitude)
        reward = out[2] - jnp.where(out[3], lost, 0.0)
        return out[:2] + (reward,) + out[3:]


def memory_env(frames: int):
    return SoaringEnv() if frames == 0 else CueMemory(SoaringEnv(), frames=frames,
                                                      last_action=False)


def pair(text: str) -> tuple[float, float]:
    lo, hi = (float(x) for x in text.split(","))
    return lo, hi


def make_envs(a):
    """(training env, in-distribution validation env or None, flight env)."""
    flight = memory_env(a.memory)
    if a.air == "paper":
        return flight, None, flight
    if a.air == "varied":
        # memory outside, as sweeps.recipe.with_memory wraps VariedAirEnv
        env = RecordedVaried()
        env = env if a.memory == 0 else CueMemory(env, frames=a.memory,
                                                  last_action=False)
        return env, env, flight
    dist = RealAirDistribution(
        p_paper=a.p_paper, p_allen=a.p_allen, max_thermals=a.max_thermals,
        p_gedeon=a.p_gedeon, w0=pair(a.w0), radius=pair(a.radius),
        centre_offset=a.offset, max_wind=a.max_wind, max_turbulence=a.max_turb,
        p_turbulence=a.p_turb, p_paper_turbulence=a.p_paper_turb, max_noise=a.max_noise,
        turbulence_modes=a.modes, ramp_steps=a.ramp, min_difficulty=a.min_d)
    critic_air = tuple(a.critic_air.split(",")) if a.critic_air else ()
    cls = CrashCostRealAir if a.crash_cost else RealAirEnv
    env = cls(flight, dist, critic_air=critic_air, obs_bounds=a.obs_bounds)
    val = RealAirEnv(flight, dataclasses.replace(dist, ramp_steps=0, p_paper=0.0),
                     critic_air=critic_air, obs_bounds=a.obs_bounds)
    return env, val, flight


def cues_of(name: str) -> tuple[str, ...]:
    return tuple(ALL_CUES) if name == "all" else tuple(name.split(","))


def end_reason(traj) -> np.ndarray:
    """Index into REASONS per flight (n,), from its last valid step."""
    valid = np.asarray(traj["valid"])
    n, steps = valid.shape
    last = np.maximum(valid.sum(axis=1) - 1, 0)
    idx = np.arange(n)
    term = np.asarray(traj["terminated"])[idx, last]
    alt = np.asarray(traj["info"]["altitude"])[idx, last]
    spd = np.asarray(traj["info"]["airspeed"])[idx, last]
    alpha = np.asarray(traj["info"]["cues_si"])[idx, last, 5]
    reason = np.zeros(n, int)
    reason[term & (alt < 20.0)] = 1
    reason[term & (alt >= 20.0) & (spd < 6.0)] = 2
    reason[term & (alt >= 20.0) & (spd > 30.0)] = 3
    reason[term & (alt >= 20.0) & (spd >= 6.0) & (spd <= 30.0) & (alpha > 14 * DEG)] = 4
    reason[term & (reason == 0)] = 5
    return reason


def in_distribution(policy, val_env, agent_cues, n_seeds, draws, key):
    """Each agent's flights in ``draws`` draws of the training air (d = 1)."""
    flyer = batched_rollouts(val_env, 100, True)
    pol = jax.tree.map(lambda x: jnp.repeat(x, draws, axis=0), agents.policy_of(policy))
    par = stack_trees([eval_params((-50.0, -50.0), c).replace(
        start_heading_spread=math.pi) for c in agent_cues for _ in range(draws)])
    keys = jax.random.split(key, draws)
    keys = jnp.tile(keys, (n_seeds, 1))  # the same draws for every seed
    ret, _, traj = flyer(pol, par, keys)
    traj = jax.tree.map(np.asarray, traj)
    rec = traj["info"]["air"][:, 0, :]
    reason = end_reason(traj)
    return {"R": np.asarray(ret).reshape(n_seeds, draws).tolist(),
            "kind": rec[:draws, 0].astype(int).tolist(),
            "record": rec[:draws].tolist(),
            "reason": reason.reshape(n_seeds, draws).tolist(),
            "steps": np.asarray(traj["valid"]).sum(axis=1).reshape(
                n_seeds, draws).tolist()}


def validation_paper(policy, flight_env, agent_cues, n_seeds, key):
    """The study's rule: mean R over 16 headings from the training start."""
    batch = RolloutBatch()
    for i in range(n_seeds):
        for h in validation_headings(180.0, 16):
            batch.add(i, eval_params((-50.0, -50.0), agent_cues[i]).replace(
                start_heading=float(h)))
    out = fly(policy, batch, key, env=flight_env, label="validate")
    return out["R"].reshape(n_seeds, -1).mean(axis=1)


def s5(policy, flight_env, agent_cues, n_agents, names):
    """R (n_agents, 8) per condition, the committed robust run's air (seed 0)."""
    res, ends = {}, {}
    for cond in CONDITIONS:
        if cond.name not in names:
            continue
        key = condition_key(0, cond.name)
        batch = RolloutBatch()
        for a in range(n_agents):
            for s in range(len(EVAL_STARTS)):
                batch.add(a, condition_params(cond, s, agent_cues[a], key))
        out = fly(policy, batch, jax.random.fold_in(key, 1), env=flight_env,
                  label=cond.name)
        res[cond.name] = out["R"].reshape(n_agents, 8)
        ends[cond.name] = end_reason(out["trajectory"]).reshape(n_agents, 8)
    return res, ends


def summarise(res, b2):
    return {name: {"R": r.mean(axis=1).tolist(),
                   "ratio": (r.mean(axis=1) / b2[name].mean()).tolist()}
            for name, r in res.items()}


#: The probe's settings: (option, type, default, help).
PROBE_OPTIONS = (
    ("--seeds", int, 4, None), ("--seed0", int, 0, None),
    ("--steps", int, 35_000, None), ("--chunk", int, 5_000, None),
    ("--memory", int, 2, None), ("--critic-extras", str, "altitude", None),
    ("--critic-air", str, "", None), ("--obs-bounds", str, "paper", None),
    ("--p-paper", float, 0.4, None), ("--p-allen", float, 0.25, None),
    ("--p-turb", float, 0.5, None), ("--p-paper-turb", float, 0.0, None),
    ("--p-gedeon", float, 0.5, None), ("--w0", str, "5,10", "m/s, LOW,HIGH"),
    ("--radius", str, "40,65", "m, LOW,HIGH"), ("--max-thermals", int, 2, None),
    ("--offset", float, 25.0, None), ("--max-wind", float, 4.0, None),
    ("--max-turb", float, 1.0, None), ("--max-noise", float, 2.0, None),
    ("--modes", int, 16, None), ("--ramp", int, 0, None),
    ("--min-d", float, 0.0, None), ("--draws", int, 48, None),
)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--baseline", default=None, help="a run folder: fly its S0 agents")
    ap.add_argument("--air", default="real", choices=("paper", "varied", "real"))
    ap.add_argument("--cues", default="all")
    for name, kind, default, unit in PROBE_OPTIONS:
        ap.add_argument(name, type=kind, default=default, help=unit)
    ap.add_argument("--s5-chunks", default="-3,-2,-1",
                    help="'all' or chunk indices (negative from the end)")
    ap.add_argument("--update-every", type=int, default=1)
    ap.add_argument("--conditions", default="all")
    ap.add_argument("--crash-cost", action="store_true",
                    help="training only: a terminated step costs the energy left")
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    b2 = b2_table()
    names = ([c.name for c in CONDITIONS if c.name in b2] if a.conditions == "all"
             else a.conditions.split(","))
    t_start = time.time()
    result = {"args": vars(a), "chunks": []}

    if a.baseline:
        from sweeps.saved import agent_env, load_agents
        policy, table = load_agents(a.baseline)
        idx = [i for i, t in enumerate(table) if t.group == "S0"]
        if a.cues != "all":
            idx = [i for i, t in enumerate(table) if t.cues == cues_of(a.cues)]
        policy = jax.tree.map(lambda x: np.asarray(x)[idx], policy)
        if a.air != "paper":  # the saved agents in draws of a training air
            _, val_env, _ = make_envs(a)
            result["chunks"] = [{"chunk": -1, "train_s": 0.0, "episodes": [[1]],
                                 "mean_return": [[0.0]], "validation_paper": [0.0],
                                 "dist": in_distribution(
                                     policy, val_env, [table[i].cues for i in idx],
                                     len(idx),
                                     a.draws, jax.random.PRNGKey(777))}]
        res, ends = s5(policy, agent_env(a.baseline), [table[i].cues for i in idx],
                       len(idx), names)
        result["final"] = {"s5": summarise(res, b2),
                           "ends": {k: v.tolist() for k, v in ends.items()}}
        result["wall_s"] = time.time() - t_start
        (out / "result.json").write_text(json.dumps(result))
        print(json.dumps({k: np.round(v["ratio"], 2).tolist()
                          for k, v in result["final"]["s5"].items()}))
        return

    sets = [cues_of(c) for c in a.cues.split(";")]
    cues = [c for c in sets for _ in range(a.seeds)]  # per agent
    result["agent_cues"] = [list(c) for c in cues]
    n_agents = len(cues)
    env, val_env, flight_env = make_envs(a)
    critic_extras = tuple(x for x in a.critic_extras.split(",") if x)
    if a.air != "varied" and critic_extras != ("altitude",):
        inner = SoaringEnv(critic_extras)
        flight_inner = inner if a.memory == 0 else CueMemory(inner, frames=a.memory,
                                                             last_action=False)
        if a.air == "paper":
            env = flight_inner
        else:
            env = type(env)(flight_inner, env.distribution,
                            critic_air=env.critic_air, obs_bounds=env.obs_bounds)
    cfg = agents.TD3Config(total_steps=a.steps, reward_scale=REWARD_SCALE,
                           log_interval=1000, critic="privileged",
                           update_every=a.update_every, buffer_size=100_000,
                           **STUDY_TD3)
    params = stack_trees([eval_params((-50.0, -50.0), c).replace(
        start_heading_spread=math.pi).validate() for c in cues])
    n_chunks = a.steps // a.chunk

    def init_one(key, p):
        return agents.make_train_chunks(cfg, env, p, a.chunk)[0](key)

    def chunk_one(state, p):
        return agents.make_train_chunks(cfg, env, p, a.chunk)[1](state)

    root = jax.random.PRNGKey(a.seed0)
    keys = jax.vmap(lambda i: jax.random.fold_in(root, i % a.seeds))(
        jnp.arange(n_agents))
    state = jax.jit(jax.vmap(init_one))(keys, params)
    chunk_v = jax.jit(jax.vmap(chunk_one), donate_argnums=0)

    def chunk(st):
        return chunk_v(st, params)
    snapshots = []
    for k in range(n_chunks):
        t0 = time.time()
        state, m = chunk(state)
        jax.block_until_ready(state)
        t_train = time.time() - t0
        m = jax.tree.map(np.asarray, m)
        pol = jax.tree.map(np.asarray, agents.policy_of(state))
        snapshots.append(pol)
        t0 = time.time()
        val = validation_paper(pol, flight_env, cues, n_agents,
                               jax.random.PRNGKey(20_000))
        row = {"chunk": k, "train_s": t_train,
               "episodes": m["episodes"].tolist(),
               "mean_return": np.nan_to_num(m["mean_return"]).tolist(),
               "validation_paper": val.tolist()}
        if val_env is not None:
            row["dist"] = in_distribution(pol, val_env, cues, n_agents, a.draws,
                                          jax.random.PRNGKey(777))
        row["val_s"] = time.time() - t0
        result["chunks"].append(row)
        ep = m["episodes"].sum(axis=1).mean()
        print(f"chunk {k}: train {t_train:.0f}s val {row['val_s']:.0f}s episodes/"
              f"seed {ep:.0f} last R {np.nanmean(m['mean_return'][:, -1]):.0f} "
              f"val {np.round(val).tolist()}"
              + (f" dist {np.mean(row['dist']['R']):.0f}" if 'dist' in row else ""),
              flush=True)
        (out / "result.json").write_text(json.dumps(result))
    t_trained = time.time() - t_start
    chunks = (range(n_chunks) if a.s5_chunks == "all"
              else [int(c) % n_chunks for c in a.s5_chunks.split(",")])
    result["s5"] = {}
    for k in chunks:
        res, ends = s5(snapshots[k], flight_env, cues, n_agents, names)
        result["s5"][k] = {"s5": summarise(res, b2),
                           "ends": {c: v.tolist() for c, v in ends.items()}}
        (out / "result.json").write_text(json.dumps(result))
    result["train_wall_s"] = t_trained
    result["wall_s"] = time.time() - t_start
    (out / "result.json").write_text(json.dumps(result))
    last = result["s5"][max(result["s5"])]["s5"]
    print(json.dumps({k: np.round(v["ratio"], 2).tolist() for k, v in last.items()}))
    print(f"wall {result['wall_s']:.0f}s train {t_trained:.0f}s")


if __name__ == "__main__":
    main()
