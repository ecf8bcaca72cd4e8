"""Dryden turbulence (MIL-F-8785C, low altitude) as a frozen random field.

Choice: a sum of random Fourier modes in time, drawn once from a key (Shinozuka's
random-phase method, frequencies stratified):
u_i(t) = sigma_i sqrt(2 / M) sum_m cos(omega_im t + phi_im), the frequencies
drawn from the Dryden spectrum of axis i at the nominal airspeed V (Taylor's
frozen-turbulence hypothesis: Omega = omega / V). Stateless (no filter
state in the env state), smooth and differentiable in t, vmappable over its
arrays, reproducible from the key; over a long flight each axis has the std
sigma_i and, in expectation over the draw, Dryden's autocorrelation:
exp(-V tau / L_u) (longitudinal) and (1 - V tau / (2 L)) exp(-V tau / L)
(lateral, vertical). What it leaves out: the gust is uniform in space (no rotary
gust, the wingtips see the same turbulence), its axes are fixed in the Earth frame
(u north, v east, w down) rather than turning with the glider, and the scales are
those of one reference height.

MIL-F-8785C low-altitude model (h in ft, clipped at 10 ft): L_w = h,
L_u = L_v = h / (0.177 + 0.000823 h)^1.2; sigma_w = 0.1 W20, sigma_u = sigma_v =
sigma_w / (0.177 + 0.000823 h)^0.4; W20 (the wind at 20 ft) 15 / 30 / 45 kt for
light / moderate / severe turbulence.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from glider_jax.updraft import StillAir

FT = 0.3048  # m
KT = 0.514444  # m/s
#: MIL-F-8785C: the wind at 20 ft for each intensity, kt.
W20_KT = {"light": 15.0, "moderate": 30.0, "severe": 45.0}


def dryden_low_altitude(altitude_m: float, intensity: str):
    """(sigma (3,) m/s, scale L (3,) m) for (u, v, w), MIL-F-8785C below 1000 ft."""
    if intensity not in W20_KT:
        raise ValueError(f"intensity = {intensity!r}: allowed: "
                         + ", ".join(repr(k) for k in W20_KT))
    h = float(np.clip(altitude_m / FT, 10.0, 1000.0))
    base = 0.177 + 0.000823 * h
    sigma_w = 0.1 * W20_KT[intensity] * KT
    sigma_uv = sigma_w / base ** 0.4
    l_uv = h / base ** 1.2 * FT
    return (np.array([sigma_uv, sigma_uv, sigma_w]),
            np.array([l_uv, l_uv, h * FT]))


def _lateral_cdf_inverse(n: int = 20001):
    """x grid and CDF of the normalised lateral spectrum (1 + 3x^2)/(1 + x^2)^2
    on x = tan(theta), theta in [0, pi/2)."""
    theta = np.linspace(0.0, np.pi / 2, n)[:-1]
    x = np.tan(theta)
    density = (1 + 3 * x ** 2) / (1 + x ** 2) ** 2 * (1 + x ** 2)  # dx/dtheta
    cdf = np.concatenate([[0.0], np.cumsum(0.5 * (density[1:] + density[:-1])
                                           * np.diff(theta))])
    return x, cdf / cdf[-1]


_LATERAL_X, _LATERAL_CDF = _lateral_cdf_inverse()


def _draw_frequencies(key: jax.Array, n_modes: int, lateral: bool) -> jax.Array:
    """Normalised frequencies x = L Omega (M,) drawn from one axis's spectrum,
    stratified (one draw in each of M equal-probability bands), which keeps the
    realised spectrum close to Dryden's with few modes."""
    u = (jnp.arange(n_modes) + jax.random.uniform(key, (n_modes,))) / n_modes
    u = jnp.clip(u, 1e-6, 1 - 1e-6)
    if not lateral:  # 1 / (1 + x^2): the Cauchy law
        return jnp.tan(0.5 * jnp.pi * u)
    return jnp.interp(u, jnp.asarray(_LATERAL_CDF, u.dtype),
                      jnp.asarray(_LATERAL_X, u.dtype))


@struct.dataclass
class DrydenTurbulence:
    """``field`` plus a frozen Dryden gust: (3, M) arrays of angular frequencies
    omega (rad/s), phases (rad) and the per-axis amplitude sigma sqrt(2 / M)."""

    field: object
    omega: jax.Array
    phase: jax.Array
    amplitude: jax.Array

    def gust_ned(self, t: jax.Array) -> jax.Array:
        """The gust (3,) m/s (north, east, down) at time t s."""
        t = jnp.asarray(t)
        waves = jnp.cos(self.omega * t[..., None, None] + self.phase)
        return jnp.asarray(self.amplitude) * jnp.sum(waves, axis=-1)

    def wind_ned(self, pos_ned: jax.Array, t: jax.Array) -> jax.Array:
        gust = self.gust_ned(jnp.asarray(t, pos_ned.dtype)).astype(pos_ned.dtype)
        return self.field.wind_ned(pos_ned, t) + gust

    def updraft_bounds(self):
        """The field's bounds widened by 3 sigma_w (the gust has no gradient)."""
        w_max, grad_max = self.field.updraft_bounds()
        sigma_w = jnp.asarray(self.amplitude)[..., 2] * jnp.sqrt(
            self.omega.shape[-1] / 2.0)
        return w_max + 3.0 * sigma_w, grad_max

    def validate(self) -> DrydenTurbulence:
        if callable(getattr(self.field, "validate", None)):
            self.field.validate()
        return self


def dryden_turbulence(key: jax.Array, field=None, intensity: str = "light",
                      altitude_m: float = 100.0, airspeed: float = 10.0,
                      n_modes: int = 256) -> DrydenTurbulence:
    """A frozen Dryden gust of ``intensity`` on ``field`` (default still air),
    scaled at ``altitude_m`` and the nominal ``airspeed`` m/s, from ``key``.
    Jittable and vmappable over key (intensity, altitude, airspeed, n_modes are
    Python numbers)."""
    if not airspeed > 0.0 or int(n_modes) < 1:
        raise ValueError(f"airspeed = {airspeed!r}, n_modes = {n_modes!r}: allowed: "
                         "airspeed > 0 m/s and n_modes >= 1")
    sigma, scale = dryden_low_altitude(altitude_m, intensity)
    k_freq, k_phase = jax.random.split(key)
    keys = jax.random.split(k_freq, 3)
    x = jnp.stack([_draw_frequencies(keys[i], n_modes, lateral=i > 0)
                   for i in range(3)])
    omega = x * (airspeed / scale[:, None])
    phase = jax.random.uniform(k_phase, (3, n_modes), maxval=2 * np.pi)
    amplitude = sigma * np.sqrt(2.0 / n_modes)
    return DrydenTurbulence(field=StillAir() if field is None else field,
                            omega=jnp.asarray(omega, jnp.float32),
                            phase=phase, amplitude=jnp.asarray(amplitude,
                                                               jnp.float32))
