"""Closed-loop flight: the attitude controller flying pitch and roll setpoints."""

from __future__ import annotations

import jax
import jax.numpy as jnp

from glider_jax.aerodynamics import air_data_components
from glider_jax.airframe import Airframe
from glider_jax.controller import attitude_control_components, integral_limits
from glider_jax.dynamics import (
    air_at_cg_and_wingtips,
    air_relative_velocity_components,
    flight_derivative_components,
)
from glider_jax.integrate import rk4_step
from glider_jax.state import (
    EULER,
    FlightState,
    dcm_from_trig,
    euler_rates_from_trig,
    euler_trig,
    flight_from_components,
    flight_to_components,
    rotate_components,
)


def _closed_loop_derivative_components(af: Airframe, field, y, setpoints, t,
                                       sampled=None):
    """d/dt of the 14-tuple (12 flight components, 2 integrals); setpoints a 2-tuple.

    The one evaluation behind ``closed_loop_derivative`` and ``hold_setpoints``:
    the Euler-angle sines and cosines, C_nb, the wind at the CG and the air data
    are computed once and shared by the controller and the dynamics. ``sampled``
    (wind north, east, down at the CG; tau), if given, is the air used instead of
    reading ``field`` (hold_setpoints' sampled_air).
    """
    flight = y[:12]
    theta_sp, phi_sp = setpoints
    keep = _fusion_boundary(t)
    trig = keep(euler_trig(*flight[EULER]))
    c_nb = dcm_from_trig(trig)
    wind, tau = (None, None) if sampled is None else (sampled[:3], sampled[3])
    vel_air = air_relative_velocity_components(field, c_nb, flight, t, wind)
    air = keep(air_data_components(*vel_air))
    phi, theta = flight[6], flight[7]
    de, da = attitude_control_components(
        af, phi, theta, flight[9], flight[10], air[0], theta_sp, phi_sp, y[12], y[13],
        cos_phi=trig[0])
    surfaces = (*keep((de, da)), jnp.zeros_like(da))
    d_flight = flight_derivative_components(
        af, field, flight, surfaces, t, trig=trig, vel_air=vel_air, air=air,
        c_nb=c_nb, boundary=keep, tau=tau)[0]
    return keep((*d_flight, theta_sp - theta, phi_sp - phi))


def _fusion_boundary(t):
    """A function that divides a tuple of arrays by 1.0: exact, and a fusion hint.

    XLA's CPU fusion counts sin, cos and the elementwise arithmetic as cheap and
    re-evaluates them inside every fused kernel that consumes them, which costs
    several-fold in a derivative this size. A division is "expensive", so XLA
    computes it, and what feeds it, once per element and keeps the result. The 1.0
    comes from ``(t == t) | (t != t)`` (true for every t, NaN included) so that XLA
    cannot fold it away when t is traced; ``jax.lax.optimization_barrier`` does not
    help, as XLA's CPU pipeline strips it before fusion.
    """
    t = jnp.asarray(t)
    one = ((t == t) | (t != t)).astype(jnp.result_type(float))

    def keep(values):
        return tuple(v / one.astype(v.dtype) for v in values)

    return keep


def closed_loop_derivative(
    af: Airframe, field, y: tuple[FlightState, jax.Array], setpoints, t
) -> tuple[FlightState, jax.Array]:
    """d/dt of (flight state, controller integrals) for setpoints (theta, phi) rad.

    The controller reads the measured airspeed (a pitot sees the air-relative
    velocity) and the attitude and rates.
    """
    flight, integral = y
    d = _closed_loop_derivative_components(
        af, field, (*flight_to_components(flight), integral[..., 0], integral[..., 1]),
        (setpoints[..., 0], setpoints[..., 1]), t)
    return flight_from_components(d[:12]), jnp.stack(d[12:], axis=-1)


def _kinematic_prediction(y, dt):
    """The 12-tuple state ``y`` with its position and attitude moved on by dt (s)
    at their present rates (the ground velocity and the Euler-angle rates, which
    the air does not enter): where the CG and the wingtips are at the end of an
    RK4 step, to first order."""
    trig = euler_trig(*y[EULER])
    pos_dot = rotate_components(dcm_from_trig(trig), *y[3:6])
    euler_dot = euler_rates_from_trig(trig, *y[9:12])
    return (*(a + dt * b for a, b in zip(y[:3], pos_dot, strict=True)), *y[3:6],
            *(a + dt * b for a, b in zip(y[6:9], euler_dot, strict=True)), *y[9:12])


def hold_setpoints(
    af: Airframe,
    field,
    flight: FlightState,
    integral: jax.Array,
    t0: jax.Array,
    setpoints: jax.Array,
    *,
    dt: float,
    substeps: int,
    remat: bool = False,
    sampled_air: bool = False,
) -> tuple[FlightState, jax.Array]:
    """Fly ``substeps`` RK4 steps of ``dt`` s holding the setpoints (theta, phi).

    The integrators are clamped after each step (anti-windup). Returns the flight
    state and the integrals at t0 + substeps * dt. ``remat``: checkpoint each RK4
    step (jax.checkpoint), so reverse-mode gradients through long flights keep
    one state per RK4 step instead of every intermediate (about 4 forward passes
    of compute); the values are the same either way.

    ``sampled_air``: read the air (the wind at the CG and tau) once per RK4 step,
    at the step's end as the kinematics predict it, and take it linear in time
    between the samples (the first sample at t0), instead of at each of the four
    RK4 stages: substeps + 1 evaluations of the field instead of 4 x substeps,
    second order in dt for the air's part (fourth for the rest). For fields
    whose evaluation dominates (turbulence of many modes); the paper's air is
    read at every stage (False).

    The loop carries the state as a tuple of 14 component arrays (not (..., 3)
    vectors), so that under vmap every operation is a contiguous elementwise one.
    """
    sp = (setpoints[..., 0], setpoints[..., 1])
    lim_theta, lim_phi = integral_limits(af)

    def clamp(y):
        return (*y[:12], jnp.clip(y[12], -lim_theta, lim_theta),
                jnp.clip(y[13], -lim_phi, lim_phi))

    def body(i, y):
        def deriv(y, t):
            return _closed_loop_derivative_components(af, field, y, sp, t)

        return clamp(rk4_step(deriv, y, t0 + i * dt, dt))

    def sampled_body(i, carry):
        y, start = carry
        t = t0 + i * dt
        end = _fusion_boundary(t)(air_at_cg_and_wingtips(
            af, field, _kinematic_prediction(y[:12], dt), t + dt))

        def deriv(y, ts):
            c = (ts - t) / dt
            air = tuple(a + c * (b - a) for a, b in zip(start, end, strict=True))
            return _closed_loop_derivative_components(af, field, y, sp, ts, air)

        return clamp(rk4_step(deriv, y, t, dt)), end

    y0 = (*flight_to_components(flight), integral[..., 0], integral[..., 1])
    if sampled_air:
        carry = (y0, air_at_cg_and_wingtips(af, field, y0[:12], t0))
        step = jax.checkpoint(sampled_body) if remat else sampled_body
        y = jax.lax.fori_loop(0, substeps, step, carry)[0]
    else:
        y = jax.lax.fori_loop(0, substeps, jax.checkpoint(body) if remat else body,
                              y0)
    return flight_from_components(y[:12]), jnp.stack(y[12:], axis=-1)


def zero_integral(like: jax.Array) -> jax.Array:
    """Fresh controller integrals (2,) in the dtype of ``like``."""
    return jnp.zeros(like.shape[:-1] + (2,), like.dtype)
