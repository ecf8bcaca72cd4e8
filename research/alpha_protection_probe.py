"""Issue 23's research probe: does an alpha protection in the inner loop let the
real-air agents through moderate turbulence? No retraining.

    python research/alpha_protection_probe.py ALPHA_P_DEG K [RUN]

Flies RUN's S0 agents (default docs/real-air-run) from S5's eight starts in five of
its conditions, with the attitude controller's pitch setpoint lowered by
K (alpha - ALPHA_P) above ALPHA_P (K 0: the paper's controller). The protection
is not part of the simulator: this script swaps glider_jax.closed_loop's
derivative for one that applies it, for its own process only. Prints R / B2 per
condition (the fair reference of docs/paper-run/robust) and the flights that last 100 s.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import glider_jax.closed_loop as closed_loop
from glider_jax.aerodynamics import air_data_components
from glider_jax.dynamics import air_relative_velocity_components
from glider_jax.state import EULER, dcm_from_trig, euler_trig
from sweeps.storage.results import read_csv

DEG = math.pi / 180.0
#: Conditions flown; their reference is docs/paper-run/robust's fair one.
NAMES = ("paper", "gedeon", "allen-100m", "turbulence-light", "turbulence-moderate")
OPTIMUM = Path(__file__).resolve().parents[1] / "docs/paper-run/robust/optimum.csv"


def protected_derivative(alpha_p: float, gain: float):
    """closed_loop's derivative with the pitch setpoint lowered by
    gain (alpha - alpha_p) above alpha_p rad: the original, fed that setpoint."""
    original = closed_loop._closed_loop_derivative_components

    def derivative(af, field, y, setpoints, t):
        flight = y[:12]
        keep = closed_loop._fusion_boundary(t)  # as the original computes alpha
        c_nb = dcm_from_trig(keep(euler_trig(*flight[EULER])))
        alpha = keep(air_data_components(
            *air_relative_velocity_components(field, c_nb, flight, t)))[1]
        lowered = (setpoints[0] - gain * jnp.maximum(alpha - alpha_p, 0.0),
                   setpoints[1])
        return original(af, field, y, lowered, t)

    return derivative


def b2_means() -> dict[str, float]:
    """The fair reference per condition in NAMES, the mean over its starts, J/kg."""
    rows = read_csv(OPTIMUM)
    return {n: float(np.mean([float(r["R"]) for r in rows if r["condition"] == n]))
            for n in NAMES}


def main():
    alpha_p, gain = float(sys.argv[1]) * DEG, float(sys.argv[2])
    run = sys.argv[3] if len(sys.argv) > 3 else "docs/real-air-run"
    if gain > 0:
        closed_loop._closed_loop_derivative_components = protected_derivative(
            alpha_p, gain)
    from sweeps.saved import agent_env, load_agents
    from sweeps.stages.fly import RolloutBatch, fly
    from sweeps.stages.robust import CONDITIONS, condition_key, condition_params

    b2 = b2_means()
    policy, table = load_agents(run)
    idx = [i for i, a in enumerate(table) if a.group == "S0"]
    policy = jax.tree.map(lambda x: np.asarray(x)[idx], policy)
    env = agent_env(run)
    for cond in (c for c in CONDITIONS if c.name in NAMES):
        key = condition_key(0, cond.name)
        batch = RolloutBatch()
        for a in range(len(idx)):
            for s in range(8):
                batch.add(a, condition_params(cond, s, table[idx[a]].cues, key))
        out = fly(policy, batch, jax.random.fold_in(key, 1), env=env,
                  label=cond.name)
        ratio = out["R"].reshape(len(idx), 8).mean(axis=1) / b2[cond.name]
        steps = np.asarray(out["trajectory"]["valid"]).sum(axis=1)
        print(f"alpha_p {sys.argv[1]} deg, K {gain}: {cond.name:20s} R / B2 mean "
              f"{ratio.mean():.2f} median {np.median(ratio):.2f}, flights of 100 s "
              f"{int((steps == 100).sum())} of {len(steps)}", flush=True)


if __name__ == "__main__":
    main()
