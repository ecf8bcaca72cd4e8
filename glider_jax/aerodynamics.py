"""Aerodynamic forces and moments of the glider (docs/airframe.md).

Linear coefficients in alpha, beta, the non-dimensional rates and the surfaces;
parabolic drag CD = CD0 + k CL^2. Forces in body axes (x forward, y right, z down),
moments about the centre of gravity, SI units.
"""

from __future__ import annotations

import math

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


#: atan(a) / a = sum_k c_k a^(2k) on [0, 1], fitted to 1.5e-8 relative error.
_ATAN_COEFFS = (
    0.9999999847656796, -0.33333073343663966, 0.19992619357690813,
    -0.14203644154918796, 0.10640932640716501, -0.0750429123605206,
    0.04269147604743479, -0.016068599749779044, 0.002849881658465458,
)


def atan2(y: jax.Array, x: jax.Array) -> jax.Array:
    """``jnp.arctan2`` for float32 by a polynomial that XLA's CPU backend vectorises.

    XLA lowers arctan2 to a scalar libm call per element (about 10 ns each, the
    largest single cost of a derivative evaluation); this is a few fused
    multiply-adds. Within 2.3 ulp of the exact atan2 (libm's atan2f: 1.4 ulp),
    with its signed zeros and quadrants, NaN in NaN out; atan2(+-inf, +-inf) is
    NaN here. Other dtypes use ``jnp.arctan2``.
    """
    y, x = jnp.asarray(y), jnp.asarray(x)
    if jnp.result_type(y, x) != jnp.float32:
        return jnp.arctan2(y, x)
    ax, ay = jnp.abs(x), jnp.abs(y)
    big, small = jnp.maximum(ax, ay), jnp.minimum(ax, ay)
    a = small / jnp.where(big == 0, 1.0, big)  # in [0, 1]; 0 at the origin
    s = a * a
    poly = _ATAN_COEFFS[-1]
    for c in _ATAN_COEFFS[-2::-1]:
        poly = poly * s + c
    r = a * poly  # atan(a) in [0, pi/4]
    r = jnp.where(ay > ax, jnp.float32(0.5 * math.pi) - r, r)
    r = jnp.where(jnp.signbit(x), jnp.float32(math.pi) - r, r)
    return jnp.where(jnp.signbit(y), -r, r)


def air_data_components(u, v, w):
    """(airspeed, alpha, beta) from the air-relative body velocity components."""
    airspeed = jnp.sqrt(u * u + v * v + w * w)
    alpha = atan2(w, u)
    beta = atan2(v, jnp.sqrt(u * u + w * w))
    return airspeed, alpha, beta


def air_data(vel_air_body: jax.Array) -> AirData:
    """Airspeed, angle of attack and sideslip from the air-relative body velocity."""
    u, v, w = vel_air_body[..., 0], vel_air_body[..., 1], vel_air_body[..., 2]
    airspeed, alpha, beta = air_data_components(u, v, w)
    return AirData(airspeed=airspeed, alpha=alpha, beta=beta)


def lift_coefficient(af: Airframe, alpha, q_hat, de) -> jax.Array:
    """CL = CL0 + CL_alpha alpha + CL_q q_hat + CL_de de (linear to alpha 14 deg)."""
    return af.cl0 + af.cl_alpha * alpha + af.cl_q * q_hat + af.cl_de * de


def drag_coefficient(af: Airframe, cl) -> jax.Array:
    """Parabolic polar CD = CD0 + k CL^2, k = 1 / (pi e AR)."""
    return af.cd0 + af.induced_drag_factor * cl * cl


def aero_coefficient_components(af: Airframe, alpha, beta, p_hat, q_hat, r_hat,
                                de, da, dr):
    """(CX, CY, CZ), (Cl, Cm, Cn) as tuples of arrays; see ``aero_coefficients``."""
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
    return (cx, cy, cz), (c_roll, c_pitch, c_yaw)


def aero_coefficients(
    af: Airframe, ad: AirData, rates_hat: jax.Array, surfaces: jax.Array
) -> tuple[jax.Array, jax.Array]:
    """Body-axis force coefficients (CX, CY, CZ) and moment ones (Cl, Cm, Cn)."""
    p_hat, q_hat, r_hat = rates_hat[..., 0], rates_hat[..., 1], rates_hat[..., 2]
    de, da, dr = surfaces[..., 0], surfaces[..., 1], surfaces[..., 2]
    force_c, moment_c = aero_coefficient_components(
        af, ad.alpha, ad.beta, p_hat, q_hat, r_hat, de, da, dr)
    return jnp.stack(force_c, axis=-1), jnp.stack(moment_c, axis=-1)


def aero_force_moment_components(af: Airframe, air, rates, gust_roll_rate, surfaces):
    """Component form of ``aero_forces_moments``.

    ``air`` = (airspeed, alpha, beta), ``rates`` = (p, q, r) and ``surfaces`` =
    (de, da, dr) are tuples of arrays; returns (force, moment) as 3-tuples.
    """
    airspeed, alpha, beta = air
    p, q, r = rates
    v_safe = jnp.maximum(airspeed, MIN_AIRSPEED_FOR_RATES)
    half_span_over_v = af.span / (2.0 * v_safe)
    p_hat = (p - gust_roll_rate) * half_span_over_v
    q_hat = q * af.chord / (2.0 * v_safe)
    r_hat = r * half_span_over_v
    force_c, moment_c = aero_coefficient_components(
        af, alpha, beta, p_hat, q_hat, r_hat, *surfaces)
    qbar_s = 0.5 * af.air_density * airspeed**2 * af.wing_area
    force = tuple(qbar_s * c for c in force_c)
    lengths = (af.span, af.chord, af.span)
    moment = tuple(qbar_s * c * ln for c, ln in zip(moment_c, lengths, strict=True))
    return force, moment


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
    force, moment = aero_force_moment_components(
        af, (ad.airspeed, ad.alpha, ad.beta),
        (rates[..., 0], rates[..., 1], rates[..., 2]), gust_roll_rate,
        (surfaces[..., 0], surfaces[..., 1], surfaces[..., 2]))
    return jnp.stack(force, axis=-1), jnp.stack(moment, axis=-1), ad
