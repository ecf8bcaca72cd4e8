"""Aerodynamic forces and moments of the glider (AIRFRAME.md conventions).

Linear coefficients in alpha, beta, the non-dimensional rates and the surfaces;
parabolic drag CD = CD0 + k CL^2. Forces in body axes (x forward, y right, z down),
moments about the centre of gravity, SI units.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

from glider_jax.airframe import Airframe

#: Below this airspeed (m/s) the non-dimensional rates use this floor, so that the
#: model stays finite; the episode ends far above it (V < 6 m/s).
MIN_AIRSPEED_FOR_RATES = 1.0


@struct.dataclass
class AirData:
    """Air-relative flight condition: airspeed (m/s), alpha and beta (rad)."""

    airspeed: jax.Array
    alpha: jax.Array
    beta: jax.Array


def air_data(vel_air_body: jax.Array) -> AirData:
    """Airspeed, angle of attack and sideslip from the air-relative body velocity."""
    u, v, w = vel_air_body[..., 0], vel_air_body[..., 1], vel_air_body[..., 2]
    airspeed = jnp.sqrt(u * u + v * v + w * w)
    alpha = jnp.arctan2(w, u)
    beta = jnp.arctan2(v, jnp.sqrt(u * u + w * w))
    return AirData(airspeed=airspeed, alpha=alpha, beta=beta)


def lift_coefficient(af: Airframe, alpha, q_hat, de) -> jax.Array:
    """CL = CL0 + CL_alpha alpha + CL_q q_hat + CL_de de (linear to alpha 14 deg)."""
    return af.cl0 + af.cl_alpha * alpha + af.cl_q * q_hat + af.cl_de * de


def drag_coefficient(af: Airframe, cl) -> jax.Array:
    """Parabolic polar CD = CD0 + k CL^2, k = 1 / (pi e AR)."""
    return af.cd0 + af.induced_drag_factor * cl * cl


def aero_coefficients(
    af: Airframe, ad: AirData, rates_hat: jax.Array, surfaces: jax.Array
) -> tuple[jax.Array, jax.Array]:
    """Body-axis force coefficients (CX, CY, CZ) and moment ones (Cl, Cm, Cn)."""
    p_hat, q_hat, r_hat = rates_hat[..., 0], rates_hat[..., 1], rates_hat[..., 2]
    de, da, dr = surfaces[..., 0], surfaces[..., 1], surfaces[..., 2]
    alpha, beta = ad.alpha, ad.beta
    cl = lift_coefficient(af, alpha, q_hat, de)
    cd = drag_coefficient(af, cl)
    ca, sa = jnp.cos(alpha), jnp.sin(alpha)
    cx = -cd * ca + cl * sa
    cz = -cd * sa - cl * ca
    cy = (af.cy_beta * beta + af.cy_p * p_hat + af.cy_r * r_hat
          + af.cy_da * da + af.cy_dr * dr)
    c_roll = (af.cl_beta * beta + af.cl_p * p_hat + af.cl_r * r_hat
              + af.cl_da * da + af.cl_dr * dr)
    c_pitch = af.cm0 + af.cm_alpha * alpha + af.cm_q * q_hat + af.cm_de * de
    c_yaw = (af.cn_beta * beta + af.cn_p * p_hat + af.cn_r * r_hat
             + af.cn_da * da + af.cn_dr * dr)
    return (jnp.stack([cx, cy, cz], axis=-1),
            jnp.stack([c_roll, c_pitch, c_yaw], axis=-1))


def aero_forces_moments(
    af: Airframe,
    vel_air_body: jax.Array,
    rates: jax.Array,
    gust_roll_rate: jax.Array,
    surfaces: jax.Array,
) -> tuple[jax.Array, jax.Array, AirData]:
    """Aerodynamic force (N) and moment (N m) in body axes, and the air data.

    ``gust_roll_rate`` is p_g = tau / b (rad/s), the rotary-gust equivalent of a
    spanwise updraft gradient; the roll-rate terms see p - p_g.
    """
    ad = air_data(vel_air_body)
    v_safe = jnp.maximum(ad.airspeed, MIN_AIRSPEED_FOR_RATES)
    half_span_over_v = af.span / (2.0 * v_safe)
    rates_hat = jnp.stack(
        [
            (rates[..., 0] - gust_roll_rate) * half_span_over_v,
            rates[..., 1] * af.chord / (2.0 * v_safe),
            rates[..., 2] * half_span_over_v,
        ],
        axis=-1,
    )
    force_c, moment_c = aero_coefficients(af, ad, rates_hat, surfaces)
    qbar_s = 0.5 * af.air_density * ad.airspeed**2 * af.wing_area
    force = qbar_s[..., None] * force_c
    lengths = jnp.stack([af.span, af.chord, af.span])
    moment = qbar_s[..., None] * moment_c * lengths
    return force, moment, ad
