"""6-DOF rigid-body equations of the glider (paper eq. 1-2 with Ixz) and wind terms.

Flat, non-rotating Earth (NED); the state's velocity is ground-relative in body
axes; aerodynamics see the air-relative velocity and the rotary-gust roll rate
p_g = tau / b (docs/airframe.md, Wind terms).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from glider_jax.aerodynamics import (
    AirData,
    aero_force_moment_components,
    air_data_components,
)
from glider_jax.airframe import Airframe
from glider_jax.state import (
    EULER,
    POS,
    RATES,
    FlightState,
    dcm_from_trig,
    euler_rates_from_trig,
    euler_trig,
    flight_from_components,
    flight_to_components,
    rotate_components,
    rotate_transpose_components,
)
from glider_jax.updraft import updraft_velocity


def _unstack3(v: jax.Array):
    return v[..., 0], v[..., 1], v[..., 2]


def angular_acceleration_components(af: Airframe, p, q, r, lm, mm, nm):
    """(p_dot, q_dot, r_dot); the component form of ``angular_acceleration``."""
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
    return p_dot, q_dot, r_dot


def rigid_body_derivative_components(af: Airframe, trig, y, force, moment, c_nb=None):
    """Component form of ``rigid_body_derivative``.

    ``y`` = (x, y, z, u, v, w, phi, theta, psi, p, q, r) as a 12-tuple of arrays,
    ``trig`` its ``euler_trig`` (and ``c_nb`` its ``dcm_from_trig``, if the caller
    has it); force and moment are 3-tuples. Returns the 12-tuple of derivatives.
    """
    _, _, _, u, v, w, _, _, _, p, q, r = y
    if c_nb is None:
        c_nb = dcm_from_trig(trig)
    pos_dot = rotate_components(c_nb, u, v, w)
    # Gravity in body axes is g times the last row of C_nb.
    gx, gy, gz = (af.gravity * c for c in c_nb[2])
    fx, fy, fz = force
    vel_dot = (
        fx / af.mass + gx - (q * w - r * v),
        fy / af.mass + gy - (r * u - p * w),
        fz / af.mass + gz - (p * v - q * u),
    )
    euler_dot = euler_rates_from_trig(trig, p, q, r)
    rates_dot = angular_acceleration_components(af, p, q, r, *moment)
    return (*pos_dot, *vel_dot, *euler_dot, *rates_dot)


def rigid_body_derivative(
    af: Airframe, state: FlightState, force_body: jax.Array, moment_body: jax.Array
) -> FlightState:
    """Time derivative of the state under a body force (N) and moment (N m).

    Gravity is added here; ``force_body`` is the aerodynamic force only.
    """
    y = flight_to_components(state)
    return flight_from_components(rigid_body_derivative_components(
        af, euler_trig(*y[EULER]), y, _unstack3(force_body), _unstack3(moment_body)))


def _wind_components(field, x, y, z, t):
    return _unstack3(field.wind_ned(jnp.stack([x, y, z], axis=-1), t))


def wingtip_position_components(af: Airframe, c_nb, x, y, z):
    """(left, right) wingtip NED positions as 3-tuples, from C_nb in tuple form."""
    half = tuple(0.5 * af.span * c_nb[i][1] for i in range(3))
    left = (x - half[0], y - half[1], z - half[2])
    right = (x + half[0], y + half[1], z + half[2])
    return left, right


def wingtip_updraft_difference_components(af: Airframe, field, c_nb, x, y, z, t):
    """tau = V_wl - V_wr (m/s) from the position components and C_nb tuple form."""
    left, right = wingtip_position_components(af, c_nb, x, y, z)
    return (updraft_velocity(field, jnp.stack(left, axis=-1), t)
            - updraft_velocity(field, jnp.stack(right, axis=-1), t))


def wingtip_updraft_difference(
    af: Airframe, field, state: FlightState, t: jax.Array
) -> jax.Array:
    """tau = V_wl - V_wr (m/s): updraft at the left wingtip minus the right (eq. 13)."""
    c_nb = dcm_from_trig(euler_trig(*_unstack3(state.euler)))
    return wingtip_updraft_difference_components(
        af, field, c_nb, *_unstack3(state.pos_ned), t)


def air_relative_velocity_components(field, c_nb, y, t, wind_ned=None):
    """(u, v, w) air-relative in body axes from the 12-tuple state and C_nb tuples
    (the wind at the CG, a NED 3-tuple in m/s, read from ``field`` unless given)."""
    if wind_ned is None:
        wind_ned = _wind_components(field, *y[POS], t)
    wind_body = rotate_transpose_components(c_nb, *wind_ned)
    return y[3] - wind_body[0], y[4] - wind_body[1], y[5] - wind_body[2]


def air_at_cg_and_wingtips(af: Airframe, field, y, t):
    """(wind north, east, down at the CG, m/s; tau, m/s) of ``field`` for the
    12-tuple state ``y`` at time t: what one evaluation of the derivative reads
    of the air."""
    c_nb = dcm_from_trig(euler_trig(*y[EULER]))
    tau = wingtip_updraft_difference_components(af, field, c_nb, *y[POS], t)
    return (*_wind_components(field, *y[POS], t), tau)


def air_relative_velocity(field, state: FlightState, t: jax.Array) -> jax.Array:
    """Air-relative velocity in body axes (..., 3): ground velocity minus wind."""
    y = flight_to_components(state)
    c_nb = dcm_from_trig(euler_trig(*y[EULER]))
    return jnp.stack(air_relative_velocity_components(field, c_nb, y, t), axis=-1)


def flight_derivative_components(af: Airframe, field, y, surfaces, t, trig=None,
                                 vel_air=None, air=None, c_nb=None, boundary=None,
                                 tau=None):
    """Component form of ``flight_derivative``: (12-tuple derivative, air, force).

    ``y`` is the 12-tuple state, ``surfaces`` = (de, da, dr); ``euler_trig``, C_nb
    (``dcm_from_trig``), the air-relative velocity, the air data (airspeed,
    alpha, beta) and the wingtip updraft difference ``tau`` (m/s) may be passed
    when the caller has them already (``field`` is then not read for them).
    ``air`` and ``force`` are 3-tuples. ``boundary``, if given, is applied to the
    force and moment tuples (see ``closed_loop``: an exact no-op that steers
    XLA's fusion).
    """
    if trig is None:
        trig = euler_trig(*y[EULER])
    if c_nb is None:
        c_nb = dcm_from_trig(trig)
    if vel_air is None:
        vel_air = air_relative_velocity_components(field, c_nb, y, t)
    if air is None:
        air = air_data_components(*vel_air)
    if tau is None:
        tau = wingtip_updraft_difference_components(af, field, c_nb, *y[POS], t)
    gust_p = tau / af.span
    force, moment = aero_force_moment_components(af, air, y[RATES], gust_p, surfaces)
    if boundary is not None:
        force, moment = boundary(force), boundary(moment)
    return (rigid_body_derivative_components(af, trig, y, force, moment, c_nb=c_nb),
            air, force)


def flight_derivative(
    af: Airframe, field, state: FlightState, surfaces: jax.Array, t: jax.Array
) -> tuple[FlightState, AirData, jax.Array]:
    """State derivative in a wind field, with the air data and aero force (N)."""
    d, air, force = flight_derivative_components(
        af, field, flight_to_components(state), _unstack3(surfaces), t)
    ad = AirData(airspeed=air[0], alpha=air[1], beta=air[2])
    return flight_from_components(d), ad, jnp.stack(force, axis=-1)
