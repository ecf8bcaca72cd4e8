"""6-DOF rigid-body equations of the glider (paper eq. 1-2 with Ixz) and wind terms.

Flat, non-rotating Earth (NED); the state's velocity is ground-relative in body
axes; aerodynamics see the air-relative velocity and the rotary-gust roll rate
p_g = tau / b (AIRFRAME.md, Wind).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from glider_jax.aerodynamics import AirData, aero_forces_moments
from glider_jax.airframe import Airframe
from glider_jax.state import (
    FlightState,
    body_to_ned,
    euler_rates,
)
from glider_jax.updraft import updraft_velocity


def gravity_body(af: Airframe, euler: jax.Array) -> jax.Array:
    """Gravitational acceleration in body axes (..., 3), m/s^2."""
    phi, theta = euler[..., 0], euler[..., 1]
    ct = jnp.cos(theta)
    return af.gravity * jnp.stack(
        [-jnp.sin(theta), jnp.sin(phi) * ct, jnp.cos(phi) * ct], axis=-1
    )


def angular_acceleration(af: Airframe, rates: jax.Array, moment: jax.Array):
    """d(p, q, r)/dt from I w_dot = M - w x (I w), with the Ixz product (eq. 2)."""
    p, q, r = rates[..., 0], rates[..., 1], rates[..., 2]
    lm, mm, nm = moment[..., 0], moment[..., 1], moment[..., 2]
    ixx, iyy, izz, ixz = af.ixx, af.iyy, af.izz, af.ixz
    # Right-hand side M - w x (I w) for I = [[Ixx,0,-Ixz],[0,Iyy,0],[-Ixz,0,Izz]].
    h_x = ixx * p - ixz * r
    h_y = iyy * q
    h_z = izz * r - ixz * p
    rhs_x = lm - (q * h_z - r * h_y)
    rhs_y = mm - (r * h_x - p * h_z)
    rhs_z = nm - (p * h_y - q * h_x)
    det = ixx * izz - ixz * ixz
    p_dot = (izz * rhs_x + ixz * rhs_z) / det
    q_dot = rhs_y / iyy
    r_dot = (ixz * rhs_x + ixx * rhs_z) / det
    return jnp.stack([p_dot, q_dot, r_dot], axis=-1)


def rigid_body_derivative(
    af: Airframe, state: FlightState, force_body: jax.Array, moment_body: jax.Array
) -> FlightState:
    """Time derivative of the state under a body force (N) and moment (N m).

    Gravity is added here; ``force_body`` is the aerodynamic force only.
    """
    c_nb = body_to_ned(state.euler)
    pos_dot = jnp.einsum("...ij,...j->...i", c_nb, state.vel_body)
    omega, vel = state.rates, state.vel_body
    vel_dot = (force_body / af.mass + gravity_body(af, state.euler)
               - jnp.cross(omega, vel))
    return FlightState(
        pos_ned=pos_dot,
        vel_body=vel_dot,
        euler=euler_rates(state.euler, omega),
        rates=angular_acceleration(af, omega, moment_body),
    )


def wingtip_positions(af: Airframe, state: FlightState) -> tuple[jax.Array, jax.Array]:
    """NED positions (m) of the left and right wingtips, at -+b/2 on body y."""
    c_nb = body_to_ned(state.euler)
    half_span_axis = 0.5 * af.span * c_nb[..., :, 1]
    return state.pos_ned - half_span_axis, state.pos_ned + half_span_axis


def wingtip_updraft_difference(
    af: Airframe, field, state: FlightState, t: jax.Array
) -> jax.Array:
    """tau = V_wl - V_wr (m/s): updraft at the left wingtip minus the right (eq. 13)."""
    left, right = wingtip_positions(af, state)
    return updraft_velocity(field, left, t) - updraft_velocity(field, right, t)


def air_relative_velocity(field, state: FlightState, t: jax.Array) -> jax.Array:
    """Air-relative velocity in body axes (..., 3): ground velocity minus wind."""
    wind_ned = field.wind_ned(state.pos_ned, t)
    wind_body = jnp.einsum("...ji,...j->...i", body_to_ned(state.euler), wind_ned)
    return state.vel_body - wind_body


def flight_derivative(
    af: Airframe, field, state: FlightState, surfaces: jax.Array, t: jax.Array
) -> tuple[FlightState, AirData, jax.Array]:
    """State derivative in a wind field, with the air data and aero force (N)."""
    vel_air = air_relative_velocity(field, state, t)
    gust_p = wingtip_updraft_difference(af, field, state, t) / af.span
    force, moment, ad = aero_forces_moments(af, vel_air, state.rates, gust_p, surfaces)
    return rigid_body_derivative(af, state, force, moment), ad, force
