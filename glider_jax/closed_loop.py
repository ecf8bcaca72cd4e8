"""Closed-loop flight: the attitude controller flying pitch and roll setpoints."""

from __future__ import annotations

import jax
import jax.numpy as jnp

from glider_jax.aerodynamics import air_data
from glider_jax.airframe import Airframe
from glider_jax.controller import attitude_control, attitude_errors, clamp_integral
from glider_jax.dynamics import air_relative_velocity, flight_derivative
from glider_jax.integrate import rk4_step
from glider_jax.state import FlightState


def closed_loop_derivative(
    af: Airframe, field, y: tuple[FlightState, jax.Array], setpoints, t
) -> tuple[FlightState, jax.Array]:
    """d/dt of (flight state, controller integrals) for setpoints (theta, phi) rad.

    The controller reads the measured airspeed (a pitot sees the air-relative
    velocity) and the attitude and rates.
    """
    flight, integral = y
    airspeed = air_data(air_relative_velocity(field, flight, t)).airspeed
    surfaces = attitude_control(
        af, flight.euler, flight.rates, airspeed, setpoints, integral
    )
    d_flight = flight_derivative(af, field, flight, surfaces, t)[0]
    return d_flight, attitude_errors(flight.euler, setpoints)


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
) -> tuple[FlightState, jax.Array]:
    """Fly ``substeps`` RK4 steps of ``dt`` s holding the setpoints (theta, phi).

    The integrators are clamped after each step (anti-windup). Returns the flight
    state and the integrals at t0 + substeps * dt.
    """

    def deriv(y, t):
        return closed_loop_derivative(af, field, y, setpoints, t)

    def body(i, y):
        f, integ = rk4_step(deriv, y, t0 + i * dt, dt)
        return f, clamp_integral(af, integ)

    return jax.lax.fori_loop(0, substeps, body, (flight, integral))


def zero_integral(like: jax.Array) -> jax.Array:
    """Fresh controller integrals (2,) in the dtype of ``like``."""
    return jnp.zeros(like.shape[:-1] + (2,), like.dtype)
