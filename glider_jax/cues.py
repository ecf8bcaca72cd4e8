"""The 12 sensorimotor cues of the paper (section 2.4, Table 4; docs/conventions.md).

Units (SI, before the scale K): p, q, r in rad/s (body rates); V_h in m/s (vertical
ground speed, up positive); V_a in m/s (airspeed); alpha, beta, theta, roll in rad;
a_w in m/s^2 (dV_w/dt along the path); V_w in m/s (updraft at the CG); tau in m/s
(updraft at the left wingtip minus the right one). The observation multiplies a_w
and tau by K = 100 (paper section 2.4), so their observed units are 0.01 m/s^2 and
0.01 m/s.
"""

from __future__ import annotations

import enum
import math

import jax
import jax.numpy as jnp

from glider_jax.aerodynamics import air_data
from glider_jax.airframe import Airframe
from glider_jax.dynamics import air_relative_velocity, wingtip_updraft_difference
from glider_jax.state import FlightState, body_to_ned_vector
from glider_jax.updraft import updraft_rate_along_path, updraft_velocity

CUE_NAMES: tuple[str, ...] = (
    "p", "q", "r", "V_h", "V_a", "alpha", "beta", "theta", "roll", "a_w", "V_w", "tau",
)
#: Units of each cue as observed (after the scale K on a_w and tau).
CUE_UNITS: tuple[str, ...] = (
    "rad/s", "rad/s", "rad/s", "m/s", "m/s", "rad", "rad", "rad", "rad",
    "0.01 m/s^2", "m/s", "0.01 m/s",
)
NUM_CUES = len(CUE_NAMES)
#: Named positions in the (12,) cue vector: ``cues[CUE.V_a]`` is the airspeed.
CUE = enum.IntEnum("CUE", {name: i for i, name in enumerate(CUE_NAMES)})
#: The paper's scale factor on a_w and tau (section 2.4).
CUE_GAIN_K = 100.0
CUE_SCALE = tuple(CUE_GAIN_K if n in ("a_w", "tau") else 1.0 for n in CUE_NAMES)


def cue_index(name: str) -> int:
    """Position of a cue in CUE_NAMES; ValueError listing the names otherwise."""
    if name not in CUE_NAMES:
        raise ValueError(f"cue {name!r} is unknown; allowed: {', '.join(CUE_NAMES)}")
    return CUE_NAMES.index(name)


def cues_si(af: Airframe, field, state: FlightState, t: jax.Array) -> jax.Array:
    """The 12 cues (12,) in SI units, for one glider (fields of shape (3,))."""
    vel_ned = body_to_ned_vector(state.euler, state.vel_body)
    ad = air_data(air_relative_velocity(field, state, t))
    v_w = updraft_velocity(field, state.pos_ned, t)
    a_w = updraft_rate_along_path(field, state.pos_ned, vel_ned, t)
    tau = wingtip_updraft_difference(af, field, state, t)
    p, q, r = state.rates[0], state.rates[1], state.rates[2]
    return jnp.stack([
        p, q, r, -vel_ned[2], ad.airspeed, ad.alpha, ad.beta,
        state.euler[1], state.euler[0], a_w, v_w, tau,
    ])


def scale_cues(cues: jax.Array) -> jax.Array:
    """Observation units: a_w and tau multiplied by K = 100."""
    return cues * jnp.asarray(CUE_SCALE, cues.dtype)


def cue_bounds(
    af: Airframe, field, max_airspeed: float = 30.0
) -> tuple[jax.Array, jax.Array]:
    """(low, high) (12,) of each observed cue inside the flight envelope.

    Rates within +-pi rad/s, V_h and V_a within the envelope's airspeed plus the
    updraft, Euler and aerodynamic angles within their ranges; a_w, V_w and tau from
    the field's ``updraft_bounds()`` (max |V_w|, max |grad V_w|) and the span.
    """
    w_max, grad_max = field.updraft_bounds()
    speed = max_airspeed + w_max
    half = math.pi / 2
    high = jnp.stack([
        jnp.asarray(math.pi), jnp.asarray(math.pi), jnp.asarray(math.pi),
        speed, speed, jnp.asarray(math.pi), jnp.asarray(half), jnp.asarray(half),
        jnp.asarray(math.pi), CUE_GAIN_K * grad_max * speed, w_max + 0.0,
        CUE_GAIN_K * grad_max * af.span,
    ]).astype(jnp.result_type(float))
    low = -high.at[CUE.V_a].set(0.0)
    return low, high
