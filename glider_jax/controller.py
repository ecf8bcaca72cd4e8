"""The PI-feedforward attitude controller (paper eq. 4, Table 3; docs/airframe.md).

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


def elevator_feedforward_from_cos(af: Airframe, airspeed: jax.Array, cos_roll):
    """``elevator_feedforward`` given cos(roll) instead of the roll angle."""
    v = jnp.maximum(airspeed, 1.0)
    cos_phi = jnp.maximum(cos_roll, 1.0 / MAX_FEEDFORWARD_LOAD_FACTOR)
    cl_required = af.mass * af.gravity / (
        0.5 * af.air_density * v * v * af.wing_area * cos_phi
    )
    return alpha_elevator_for_lift(af, cl_required)[1]


def elevator_feedforward(af: Airframe, airspeed: jax.Array, roll: jax.Array):
    """Elevator (rad) for Cm = 0 at the lift of a level turn at this bank, airspeed."""
    return elevator_feedforward_from_cos(af, airspeed, jnp.cos(roll))


def attitude_errors(euler: jax.Array, setpoints: jax.Array) -> jax.Array:
    """(e_theta, e_phi) = setpoint - angle, rad; setpoints = (theta_sp, phi_sp)."""
    return jnp.stack(
        [setpoints[..., 0] - euler[..., 1], setpoints[..., 1] - euler[..., 0]],
        axis=-1,
    )


def attitude_control_components(af: Airframe, phi, theta, p, q, airspeed,
                                theta_sp, phi_sp, integral_theta, integral_phi,
                                cos_phi=None):
    """(de, da) in rad, saturated; the component form of ``attitude_control``.

    ``cos_phi`` = cos(phi) may be passed when the caller has it already.
    """
    if cos_phi is None:
        cos_phi = jnp.cos(phi)
    u_theta = (af.pitch_kp * (theta_sp - theta) + af.pitch_ki * integral_theta
               - af.pitch_kf * q)
    u_phi = (af.roll_kp * (phi_sp - phi) + af.roll_ki * integral_phi
             - af.roll_kf * p)
    de = elevator_feedforward_from_cos(af, airspeed, cos_phi) - u_theta
    de = jnp.clip(de, -af.de_limit, af.de_limit)
    da = jnp.clip(u_phi, -af.da_limit, af.da_limit)
    return de, da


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
    de, da = attitude_control_components(
        af, euler[..., 0], euler[..., 1], rates[..., 0], rates[..., 1], airspeed,
        setpoints[..., 0], setpoints[..., 1], integral[..., 0], integral[..., 1])
    return jnp.stack([de, da, jnp.zeros_like(da)], axis=-1)


def integral_limits(af: Airframe):
    """(pitch, roll) anti-windup bounds on the integrals, rad s."""
    return af.de_limit / af.pitch_ki, af.da_limit / af.roll_ki


def clamp_integral(af: Airframe, integral: jax.Array) -> jax.Array:
    """Anti-windup: |Ki * integral| <= surface limit for each loop."""
    limit = jnp.stack(integral_limits(af))
    return jnp.clip(integral, -limit, limit)
