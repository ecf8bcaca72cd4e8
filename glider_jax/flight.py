"""Open-loop simulation: control surfaces held piecewise constant, integrated
by RK4 (no pilot: to "fly", in this project, is for a pilot to fly an episode
of the env)."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp

from glider_jax.airframe import Airframe
from glider_jax.dynamics import flight_derivative
from glider_jax.integrate import rk4_step
from glider_jax.state import FlightState
from glider_jax.updraft import StillAir

#: Largest RK4 step (s) that ``simulate_open_loop`` takes when it picks the
#: sub-steps itself; see ``physics_step_s`` in the environment for the measured
#: error behind it.
MAX_OPEN_LOOP_STEP = 0.01


def _default_substeps(dt) -> int:
    try:
        return max(1, math.ceil(float(dt) / MAX_OPEN_LOOP_STEP - 1e-9))
    except (TypeError, jax.errors.ConcretizationTypeError):
        return 1


def simulate_open_loop(
    state: FlightState,
    surfaces: jax.Array,
    *,
    dt,
    airframe: Airframe | None = None,
    updraft=None,
    substeps: int | None = None,
) -> FlightState:
    """Fly open loop from ``state``; surfaces (T, ..., 3) = (de, da, dr) in rad.

    Each row is held for ``dt`` seconds and integrated with ``substeps`` RK4 steps
    (by default the fewest that keep each step <= 10 ms). ``updraft`` is any wind
    field (``None`` is still air). Returns the states stacked over time, with the
    initial state first: T + 1 entries along a new leading axis.
    """
    af = Airframe() if airframe is None else airframe
    field = StillAir() if updraft is None else updraft
    n_sub = _default_substeps(dt) if substeps is None else int(substeps)
    h = dt / n_sub

    def hold(carry, row):
        s, t = carry

        def deriv(y, tt):
            return flight_derivative(af, field, y, row, tt)[0]

        def sub(i, y):
            return rk4_step(deriv, y, t + i * h, h)

        s = jax.lax.fori_loop(0, n_sub, sub, s)
        return (s, t + dt), s

    t0 = jnp.zeros((), dtype=state.pos_ned.dtype)
    _, traj = jax.lax.scan(hold, (state, t0), surfaces)
    return jax.tree.map(lambda a, b: jnp.concatenate([a[None], b], axis=0), state,
                        traj)
