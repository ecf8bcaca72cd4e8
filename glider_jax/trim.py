"""Steady wings-level glide in still air, and the elevator that holds a lift demand."""

from __future__ import annotations

import jax
import jax.numpy as jnp

from glider_jax.aerodynamics import drag_coefficient
from glider_jax.airframe import Airframe
from glider_jax.state import FlightState
from glider_jax.validation import check_range

#: The trimmed glide starts here: 100 m altitude at the origin, heading north.
TRIM_ALTITUDE = 100.0

_FIXED_POINT_ITERATIONS = 30


def alpha_elevator_for_lift(af: Airframe, cl_required: jax.Array):
    """(alpha, de) in rad that give lift coefficient ``cl_required`` at Cm = 0, q = 0.

    Solves CL0 + CL_a alpha + CL_de de = CL and Cm0 + Cm_a alpha + Cm_de de = 0.
    """
    det = af.cl_alpha * af.cm_de - af.cl_de * af.cm_alpha
    rhs_lift = cl_required - af.cl0
    rhs_moment = -af.cm0
    alpha = (rhs_lift * af.cm_de - af.cl_de * rhs_moment) / det
    de = (af.cl_alpha * rhs_moment - af.cm_alpha * rhs_lift) / det
    return alpha, de


def glide_condition(af: Airframe, airspeed: jax.Array):
    """Trim (alpha, de, flight-path angle gamma) in rad of the still-air glide.

    Fixed point of CL qS = W cos(gamma), CD qS = -W sin(gamma); it contracts by
    about (CD/CL)^2 per iteration, so 30 iterations reach machine precision.
    """
    weight = af.mass * af.gravity
    qbar_s = 0.5 * af.air_density * airspeed**2 * af.wing_area
    gamma = jnp.zeros_like(airspeed)
    for _ in range(_FIXED_POINT_ITERATIONS):
        cl = weight * jnp.cos(gamma) / qbar_s
        gamma = -jnp.arctan(drag_coefficient(af, cl) / cl)
    alpha, de = alpha_elevator_for_lift(af, weight * jnp.cos(gamma) / qbar_s)
    return alpha, de, gamma


def trim_glide(airspeed, airframe: Airframe | None = None):
    """Wings-level steady glide in still air at 100 m, heading north, at the origin.

    Returns ``(FlightState, surfaces)`` with surfaces = (de, da, dr) in rad.
    ``airspeed`` in m/s, scalar or batched (...,).
    """
    af = Airframe() if airframe is None else airframe
    check_range("airspeed", airspeed, low=0.0, low_open=True)
    v = jnp.asarray(airspeed, dtype=jnp.result_type(float))
    alpha, de, gamma = glide_condition(af, v)
    zero = jnp.zeros_like(v)
    state = FlightState(
        pos_ned=jnp.stack([zero, zero, zero - TRIM_ALTITUDE], axis=-1),
        vel_body=jnp.stack([v * jnp.cos(alpha), zero, v * jnp.sin(alpha)], axis=-1),
        euler=jnp.stack([zero, alpha + gamma, zero], axis=-1),
        rates=jnp.stack([zero, zero, zero], axis=-1),
    )
    return state, jnp.stack([de, zero, zero], axis=-1)
