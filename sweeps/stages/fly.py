"""Batched rollouts of saved or in-memory agents, as tidy rows.

A rollout is (agent index, EnvParams): its start, live-cue mask and fixed values.
Every rollout of a stage flies in one vmapped call of agents.evaluate_batch.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field

import jax
import jax.numpy as jnp
import numpy as np

import agents
from agents.evaluate import batched_rollouts
from glider_jax import CUE_NAMES, NUM_CUES, SoaringEnv
from glider_jax.cues import CUE
from glider_jax.sharding import shard_batch, stack_trees
from sweeps.distributed import (
    AGENT_AXIS,
    addressable,
    agent_mesh,
    is_multiprocess,
    to_host,
)
from sweeps.errors import NonFiniteFlights
from sweeps.spec import AgentSpec, cue_label
from sweeps.storage.progress import Progress

#: Rollouts per compiled evaluation call.
BLOCK = 256
#: The per-step state kept of a flight (info keys), besides obs and valid.
TRAJECTORY_KEYS = ("pos_ned", "airspeed", "euler", "setpoints", "altitude")


@dataclass
class RolloutBatch:
    """Rollouts to fly: agent indices (n,), stacked EnvParams (n, ...), labels."""

    agent_index: list[int] = field(default_factory=list)
    params: list = field(default_factory=list)
    labels: list[dict] = field(default_factory=list)

    def add(self, agent: int, params, **labels) -> None:
        self.agent_index.append(agent)
        self.params.append(params)
        self.labels.append(labels)

    def __len__(self) -> int:
        return len(self.agent_index)


def merge(*batches: RolloutBatch) -> RolloutBatch:
    """The rollouts of ``batches``, in order, as one batch (flown in one call)."""
    out = RolloutBatch()
    for b in batches:
        out.agent_index += b.agent_index
        out.params += b.params
        out.labels += b.labels
    return out


def _pad(tree, n: int):
    """Repeat the first entry so that the leading axis has length n."""
    def pad(x):
        extra = n - x.shape[0]
        return jnp.concatenate([x, jnp.repeat(x[:1], extra, axis=0)]) if extra else x

    return jax.tree.map(pad, tree)


def fly(policy, batch: RolloutBatch, key: jax.Array, env=None,
        episode_steps: int = 100, block: int = BLOCK, label: str = "evaluate"
        ) -> dict[str, np.ndarray]:
    """Fly a RolloutBatch; returns R (n,), nonfinite (n,: the flight met a
    non-finite state) and per-step trajectories (n, T, ...).

    ``policy`` is an agents.Policy (or TrainState) batched over agents; ``env``
    the one it flies in (sweeps.recipe.flight_env(spec); None: SoaringEnv, no
    memory). The rollouts fly in blocks of ``block`` through one compiled
    function, with a progress bar; the result is the same as agents.evaluate_batch's.
    """
    env = env or SoaringEnv()
    flyer = batched_rollouts(env, episode_steps, True)
    if is_multiprocess():  # a block over every device, so over every process
        block = -(-block // jax.device_count()) * jax.device_count()
    mesh = agent_mesh(block)
    pol_all = addressable(agents.policy_of(policy))
    n = len(batch)
    keys = jax.random.split(key, n)
    bar = Progress(-(-n // block), label)
    parts = []
    for b, lo in enumerate(range(0, n, block)):
        hi = min(lo + block, n)
        idx = jnp.asarray(batch.agent_index[lo:hi])
        chunk = (jax.tree.map(lambda x, i=idx: x[i], pol_all),
                 stack_trees(batch.params[lo:hi]), keys[lo:hi])
        ret, broken, traj = flyer(*shard_batch(_pad(chunk, block), mesh,
                                               AGENT_AXIS))
        parts.append(jax.tree.map(lambda x, m=hi - lo: x[:m],
                                  to_host((ret, broken, traj))))
        bar.update(b + 1, f"{hi}/{n} rollouts")
    ret, broken, traj = jax.tree.map(lambda *xs: np.concatenate(xs), *parts)
    return {"R": ret, "nonfinite": broken, "trajectory": traj}


#: The identity columns of the classical pilot's rows (B3): no agent, training
#: start or seed.
PILOT_IDENTITY = {"agent": -1, "agent_group": "B3", "agent_cues": "classical",
                  "train_start_x": "", "train_start_y": "", "seed": ""}


def flight_labels(stage: str, cues_live: str, eval_start: int,
                  start: tuple[float, float],
                  held_cue: str = "", fixed_choice: str = "live") -> dict:
    """The labels of one flight (RolloutBatch.add's keywords): stage, cue setting
    and start (index and position, m)."""
    return {"stage": stage, "cues_live": cues_live, "held_cue": held_cue,
            "fixed_choice": fixed_choice, "eval_start": eval_start,
            "eval_start_x": start[0], "eval_start_y": start[1]}


def agent_identity(index: int, agent: AgentSpec) -> dict:
    """The identity columns of an agent's rows."""
    return {"agent": index, "agent_group": agent.group,
            "agent_cues": cue_label(agent.cues), "train_start_x": agent.train_start[0],
            "train_start_y": agent.train_start[1], "seed": agent.seed}


def row(labels: dict, identity: dict, ret: float, steps: int, survived: bool,
        nonfinite: bool = False) -> dict:
    """One tidy row (storage.results.COLUMNS) of a flight: its labels, who flew
    it, R (J/kg), its steps, the success flags and whether it met a non-finite
    state (R then counts the steps before it). Agents and pilot alike."""
    return {**labels, **identity, "R": float(ret), "steps": int(steps),
            "survived": bool(survived) and not nonfinite,
            "gained_energy": bool(ret > 0.0), "nonfinite": bool(nonfinite)}


#: How a flight ends (the results' column end): "full" (it flew every step), the
#: break condition that ended it (glider_jax.env.envelope_exceeded, checked in
#: this order: below min_altitude, under min_airspeed, over max_airspeed, alpha
#: over max_alpha), "nonfinite" (it met a non-finite state) or "other" (an env's
#: own end).
END_REASONS = ("full", "low", "slow", "fast", "stall", "nonfinite", "other")


def end_reason(params, full: bool, nonfinite: bool, altitude: float,
               airspeed: float, alpha: float) -> str:
    """One flight's END_REASONS from its last step (m, m/s, rad) against its
    EnvParams' limits."""
    checks = [(nonfinite, "nonfinite"), (full, "full"),
              (altitude < float(params.min_altitude), "low"),
              (airspeed < float(params.min_airspeed), "slow"),
              (airspeed > float(params.max_airspeed), "fast"),
              (alpha > float(params.max_alpha), "stall")]
    return next((name for hit, name in checks if hit), "other")


def end_reasons(batch: RolloutBatch, flown: dict) -> list[str]:
    """END_REASONS of each flight of ``batch``, read at its last step."""
    traj = flown["trajectory"]
    valid = np.asarray(traj["valid"])
    idx = np.arange(valid.shape[0])
    last = np.maximum(valid.sum(axis=1) - 1, 0)
    term = np.asarray(traj["terminated"])[idx, last]
    info = traj["info"]
    alpha = (np.asarray(info["cues_si"])[idx, last, CUE.alpha] if "cues_si" in info
             else np.full(len(idx), np.nan))
    return [end_reason(p, not term[i], bool(flown["nonfinite"][i]),
                       np.asarray(info["altitude"])[i, last[i]],
                       np.asarray(info["airspeed"])[i, last[i]], alpha[i])
            for i, p in enumerate(batch.params)]


def rows(batch: RolloutBatch, flown: dict, table: list[AgentSpec]) -> list[dict]:
    """One tidy row per rollout of ``batch`` (flown by ``fly``)."""
    traj = flown["trajectory"]
    terminated = traj["terminated"].any(axis=1)
    steps = traj["valid"].sum(axis=1)
    ends = end_reasons(batch, flown)
    return [{**row(labels, agent_identity(a, table[a]), flown["R"][i], steps[i],
                   not terminated[i], flown["nonfinite"][i]), "end": ends[i]}
            for i, (a, labels) in enumerate(zip(batch.agent_index, batch.labels,
                                                strict=True))]


def refuse_nonfinite(rows: list[dict], allow: bool, where: str) -> int:
    """Count the rows whose flight met a non-finite state, say so on stderr
    (per stage), and raise NonFiniteFlights unless ``allow``; returns the count."""
    bad = [r for r in rows if r.get("nonfinite")]
    if not bad:
        return 0
    stages: dict[str, int] = {}
    for r in bad:
        stages[r["stage"]] = stages.get(r["stage"], 0) + 1
    per = ", ".join(f"{k} {v}" for k, v in sorted(stages.items()))
    text = (f"{len(bad)} of {len(rows)} flights in {where} met a non-finite state "
            f"({per}); their R counts only the steps before it (column nonfinite)")
    print(f"glider-sweep: warning: {text}", file=sys.stderr)
    if not allow:
        raise NonFiniteFlights(f"{text}; allowed: none, or --allow-nonfinite")
    return len(bad)


def trajectories(flown: dict, select: np.ndarray) -> dict[str, np.ndarray]:
    """The selected flights' TRAJECTORY_KEYS, valid and obs, (n, T, ...) each."""
    info = flown["trajectory"]["info"]
    out = {k: info[k][select] for k in TRAJECTORY_KEYS}
    out["valid"] = flown["trajectory"]["valid"][select]
    # the present cues (an actor's memory follows them in its observation)
    out["obs"] = flown["trajectory"]["obs"][select][..., :NUM_CUES]
    return out


def cue_candidates(obs: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Five candidate fixed values per cue from one live flight: (12, 5).

    obs (T, 12) observations along the flight (obs units), valid (T,) marks the
    steps of the episode. Order: max, min, median, mean, 0 (FIXED_CHOICES).
    """
    o = obs[valid.astype(bool)]
    return np.stack([o.max(0), o.min(0), np.median(o, 0), o.mean(0),
                     np.zeros(len(CUE_NAMES))], axis=-1)
