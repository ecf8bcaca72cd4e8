"""Issue 23's research probe: does an alpha protection in the inner loop let the
real-air agents through moderate turbulence? No retraining.

    python sweeps/experiments/alpha_protection_probe.py ALPHA_P_DEG K [RUN]

Flies RUN's S0 agents (default docs/real-air-run) from S5's eight starts in five of
its conditions, with the attitude controller's pitch setpoint lowered by
K (alpha - ALPHA_P) above ALPHA_P (K 0: the paper's controller). The protection
is not part of the simulator: this script swaps glider_jax.closed_loop's
derivative for one that applies it, for its own process only. Prints R / B2 per
condition (docs/robust-run's B2 with 8 restarts) and the flights that last 100 s.
"""

from __future__ import annotations

import math
import sys

import jax
import jax.numpy as jnp
import numpy as np

import glider_jax.closed_loop as closed_loop
from glider_jax.aerodynamics import air_data_components
from glider_jax.controller import attitude_control_components
from glider_jax.dynamics import (
    air_relative_velocity_components,
    flight_derivative_components,
)
from glider_jax.state import EULER, dcm_from_trig, euler_trig

DEG = math.pi / 180.0
#: docs/robust-run/optimum.csv, the mean over the eight starts, J/kg.
B2 = {"paper": 6362, "gedeon": 3899, "allen-100m": 1371, "turbulence-light": 4422,
      "turbulence-moderate": 2011}


def protected_derivative(alpha_p: float, gain: float):
    """closed_loop's derivative with the pitch setpoint lowered above alpha_p rad."""

    def derivative(af, field, y, setpoints, t):
        flight = y[:12]
        keep = closed_loop._fusion_boundary(t)
        trig = keep(euler_trig(*flight[EULER]))
        c_nb = dcm_from_trig(trig)
        vel_air = air_relative_velocity_components(field, c_nb, flight, t)
        air = keep(air_data_components(*vel_air))
        theta_sp = setpoints[0] - gain * jnp.maximum(air[1] - alpha_p, 0.0)
        phi_sp = setpoints[1]
        phi, theta = flight[6], flight[7]
        de, da = attitude_control_components(
            af, phi, theta, flight[9], flight[10], air[0], theta_sp, phi_sp, y[12],
            y[13], cos_phi=trig[0])
        surfaces = (*keep((de, da)), jnp.zeros_like(da))
        d_flight = flight_derivative_components(
            af, field, flight, surfaces, t, trig=trig, vel_air=vel_air, air=air,
            c_nb=c_nb, boundary=keep)[0]
        return keep((*d_flight, theta_sp - theta, phi_sp - phi))

    return derivative


def main():
    alpha_p, gain = float(sys.argv[1]) * DEG, float(sys.argv[2])
    run = sys.argv[3] if len(sys.argv) > 3 else "docs/real-air-run"
    if gain > 0:
        closed_loop._closed_loop_derivative_components = protected_derivative(
            alpha_p, gain)
    from sweeps.saved import agent_env, load_agents
    from sweeps.stages.fly import RolloutBatch, fly
    from sweeps.stages.robust import CONDITIONS, condition_key, condition_params

    policy, table = load_agents(run)
    idx = [i for i, a in enumerate(table) if a.group == "S0"]
    policy = jax.tree.map(lambda x: np.asarray(x)[idx], policy)
    env = agent_env(run)
    for cond in (c for c in CONDITIONS if c.name in B2):
        key = condition_key(0, cond.name)
        batch = RolloutBatch()
        for a in range(len(idx)):
            for s in range(8):
                batch.add(a, condition_params(cond, s, table[idx[a]].cues, key))
        out = fly(policy, batch, jax.random.fold_in(key, 1), env=env,
                  label=cond.name)
        ratio = out["R"].reshape(len(idx), 8).mean(axis=1) / B2[cond.name]
        steps = np.asarray(out["trajectory"]["valid"]).sum(axis=1)
        print(f"alpha_p {sys.argv[1]} deg, K {gain}: {cond.name:20s} R / B2 mean "
              f"{ratio.mean():.2f} median {np.median(ratio):.2f}, flights of 100 s "
              f"{int((steps == 100).sum())} of {len(steps)}", flush=True)


if __name__ == "__main__":
    main()
