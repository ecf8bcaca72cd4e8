"""The PI-feedforward attitude controller (paper eq. 4, Table 3; AIRFRAME.md).

u = Kp e + Ki integral(e) - Kf omega, e = setpoint - angle, omega the body rate
(q for pitch, p for roll) as rate damping; u in rad of surface deflection.
Elevator de = de_trim - u_theta (de > 0 is nose-down), aileron da = u_phi, rudder
held at 0 (the paper is silent on it; the dutch roll is stable without a damper).

de_trim is a feed-forward: the elevator that holds Cm = 0 at the lift a level turn
at the measured airspeed and bank needs (load factor 1 / cos(phi), capped at 2, the
60 deg bank). The integrators carry the rest; each is clamped so that its term alone
cannot exceed the surface limit (anti-windup).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from glider_jax.airframe import Airframe
from glider_jax.trim import alpha_elevator_for_lift

#: Largest load factor the trim feed-forward assumes (a 60 deg level turn).
MAX_FEEDFORWARD_LOAD_FACTOR = 2.0


def elevator_feedforward(af: Airframe, airspeed: jax.Array, roll: jax.Array):
    """Elevator (rad) for Cm = 0 at the lift of a level turn at this bank, airspeed."""
    v = jnp.maximum(airspeed, 1.0)
    cos_phi = jnp.maximum(jnp.cos(roll), 1.0 / MAX_FEEDFORWARD_LOAD_FACTOR)
    cl_required = af.mass * af.gravity / (
        0.5 * af.air_density * v * v * af.wing_area * cos_phi
    )
    return alpha_elevator_for_lift(af, cl_required)[1]


def attitude_errors(euler: jax.Array, setpoints: jax.Array) -> jax.Array:
    """(e_theta, e_phi) = setpoint - angle, rad; setpoints = (theta_sp, phi_sp)."""
    return jnp.stack(
        [setpoints[..., 0] - euler[..., 1], setpoints[..., 1] - euler[..., 0]],
        axis=-1,
    )


def attitude_control(
    af: Airframe,
    euler: jax.Array,
    rates: jax.Array,
    airspeed: jax.Array,
    setpoints: jax.Array,
    integral: jax.Array,
) -> jax.Array:
    """Surface commands (de, da, dr) in rad, saturated at the limits.

    ``integral`` (..., 2) holds the integrated (pitch, roll) errors, rad s.
    """
    err = attitude_errors(euler, setpoints)
    u_theta = (af.pitch_kp * err[..., 0] + af.pitch_ki * integral[..., 0]
               - af.pitch_kf * rates[..., 1])
    u_phi = (af.roll_kp * err[..., 1] + af.roll_ki * integral[..., 1]
             - af.roll_kf * rates[..., 0])
    de = elevator_feedforward(af, airspeed, euler[..., 0]) - u_theta
    de = jnp.clip(de, -af.de_limit, af.de_limit)
    da = jnp.clip(u_phi, -af.da_limit, af.da_limit)
    return jnp.stack([de, da, jnp.zeros_like(da)], axis=-1)


def clamp_integral(af: Airframe, integral: jax.Array) -> jax.Array:
    """Anti-windup: |Ki * integral| <= surface limit for each loop."""
    limit = jnp.stack([af.de_limit / af.pitch_ki, af.da_limit / af.roll_ki])
    return jnp.clip(integral, -limit, limit)
