"""Turbulence that varies in space: a frozen von Karman field of random Fourier modes.

Method (Kraichnan 1970, "Diffusion by a random velocity field"): M modes, each a
wave vector k_m (rad/m) with |k_m| drawn from the von Karman energy spectrum E(k)
and its direction uniform on the sphere, and two Gaussian amplitude vectors a_m,
b_m projected perpendicular to k_m, so that the field is divergence-free:

    u(x, t) = sum_m a_m cos(k_m . (x - W t)) + b_m sin(k_m . (x - W t))   (m/s, NED)

Taylor's hypothesis: the field is frozen and advected by the mean wind W (NED,
m/s). Drawn once from a key; stateless, vmappable over its arrays, smooth and
differentiable in position and time. The CG, the wingtips and the path derivative
all read the same field, so V_w, a_w, tau and the rotary gust p_g = tau / b agree.

Spectrum (isotropic von Karman): E(k) = C sigma^2 L (kL)^4 / (1 + (kL)^2)^(17/6),
C = (55/9) Gamma(5/6) / (sqrt(pi) Gamma(1/3)) = 1.45276 (the integral of E is
1.5 sigma^2); its longitudinal integral scale is 0.7468 L. Intensity and scale
from MIL-F-8785C at low altitude (``dryden_low_altitude``): the vertical
component's sigma_w and integral scale. MIL-F-8785C's L_w = h (JSBSim's Dryden
convention) is the longitudinal integral scale of an isotropic field whose
vertical gust has the transverse spectrum Phi_w; so L = L_w / 0.7468.

Small-scale cut: |k| < 2 pi / min_wavelength_m, with the wing's span as the
default wavelength (docs/conventions.md, Turbulence): a wing averages eddies
shorter than its span (the span average's first zero is at the wavelength b), and
without a cut the path derivative a_w of a von Karman field has no finite
variance (its spectrum grows as k^(1/3)). The modes are stratified in log k: one
in each of M bands equally spaced in log k from kL = 0.01 to the cut, its |k|
drawn from the spectrum within its band and its amplitude carrying its band's
energy. Every cue's statistics are then those of the cut spectrum (in
expectation, whatever M), and the small scales that carry a_w and tau get a
share of the modes that grows with M, so a flight's std of a_w and tau settles
at the mode counts flown (tests/test_turbulence.py).

What it leaves out: anisotropy (MIL-F-8785C's sigma_u > sigma_w and L_u > L_w at
low altitude: the horizontal gusts here are those of the vertical component's
sigma and scale), the growth of the scales with height (one reference altitude),
and decay (the field is frozen).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from glider_jax.airframe import Airframe
from glider_jax.updraft import StillAir
from glider_jax.validation import check_range

FT = 0.3048  # m
KT = 0.514444  # m/s
#: MIL-F-8785C: the wind at 20 ft for each intensity, kt.
W20_KT = {"light": 15.0, "moderate": 30.0, "severe": 45.0}
#: Von Karman's spectrum constant: the integral of E(k) is 1.5 sigma^2.
VON_KARMAN_C = 55.0 / 9.0 * math.gamma(5.0 / 6.0) / (
    math.sqrt(math.pi) * math.gamma(1.0 / 3.0))
#: The longitudinal integral scale of the von Karman field, in units of its L.
INTEGRAL_SCALE_PER_L = (math.sqrt(math.pi) * math.gamma(5.0 / 6.0)
                        / math.gamma(1.0 / 3.0))
#: The default small-scale cut: the airframe's span, m (paper Table 1).
DEFAULT_MIN_WAVELENGTH_M = Airframe().span


def dryden_low_altitude(altitude_m: float, intensity: str):
    """(sigma (3,) m/s, scale L (3,) m) for (u, v, w), MIL-F-8785C below 1000 ft.

    h in ft, clipped at 10 ft: L_w = h, L_u = L_v = h / (0.177 + 0.000823 h)^1.2;
    sigma_w = 0.1 W20, sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4;
    W20 (the wind at 20 ft) 15 / 30 / 45 kt for light / moderate / severe.
    """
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


def von_karman_energy(k, sigma: float, length: float):
    """E(k) in m^3/s^2 at wavenumbers k (rad/m) for sigma m/s and L m."""
    x = np.asarray(k) * length
    return VON_KARMAN_C * sigma ** 2 * length * x ** 4 / (1 + x * x) ** (17 / 6)


def _energy_cdf(n: int = 8001) -> tuple[np.ndarray, np.ndarray]:
    """log(kL) grid and the fraction of the energy below each point."""
    log_x = np.linspace(np.log(1e-4), np.log(1e6), n)
    x = np.exp(log_x)
    density = VON_KARMAN_C * x ** 5 / (1 + x * x) ** (17 / 6) / 1.5  # d/dlog x
    cdf = np.concatenate([[0.0], np.cumsum(0.5 * (density[1:] + density[:-1])
                                           * np.diff(log_x))])
    return log_x, cdf / cdf[-1]


_LOG_X, _CDF = _energy_cdf()


def energy_fraction_below(k_max_l) -> jax.Array:
    """The share of the von Karman energy at kL < k_max_l."""
    log_x = jnp.log(jnp.asarray(k_max_l, jnp.float32))
    return jnp.interp(log_x, jnp.asarray(_LOG_X, jnp.float32),
                      jnp.asarray(_CDF, jnp.float32))


#: The lowest band's edge, kL: the von Karman energy below it (a share of about
#: 1e-6, as E grows as (kL)^4) goes to the lowest band.
LOWEST_KL = 0.1


def _band_edges(n_modes: int, k_max_l: float) -> tuple[jax.Array, jax.Array]:
    """(lower, upper) energy CDF of M bands equally spaced in log k between
    LOWEST_KL / L and the cut (the first band from k = 0)."""
    log_edges = jnp.linspace(jnp.log(min(LOWEST_KL, 0.5 * k_max_l)),
                             jnp.log(k_max_l), n_modes + 1)
    cdf = jnp.interp(log_edges, jnp.asarray(_LOG_X, jnp.float32),
                     jnp.asarray(_CDF, jnp.float32))
    return cdf[:-1].at[0].set(0.0), cdf[1:]


def _draw_wavevectors(key: jax.Array, n_modes: int, k_max_l: float,
                      length: float) -> tuple[jax.Array, jax.Array]:
    """(M, 3) wave vectors, rad/m, and (M,) the share of the energy each mode
    carries: one mode per band equally spaced in log k up to the cut, its |k|
    drawn from the spectrum within the band, its direction uniform on the
    sphere. Log bands give the small scales, where a_w and tau live, modes of
    their own (equal-energy bands left them a few: docs/conventions.md,
    Turbulence)."""
    k_mag, k_z, k_phi = jax.random.split(key, 3)
    lower, upper = _band_edges(n_modes, k_max_l)
    u = lower + jax.random.uniform(k_mag, (n_modes,)) * (upper - lower)
    log_x = jnp.interp(u, jnp.asarray(_CDF, jnp.float32),
                       jnp.asarray(_LOG_X, jnp.float32))
    magnitude = jnp.exp(log_x) / length
    cos_t = jax.random.uniform(k_z, (n_modes,), minval=-1.0, maxval=1.0)
    phi = jax.random.uniform(k_phi, (n_modes,), maxval=2.0 * jnp.pi)
    sin_t = jnp.sqrt(1.0 - cos_t ** 2)
    unit = jnp.stack([sin_t * jnp.cos(phi), sin_t * jnp.sin(phi), cos_t], axis=-1)
    return magnitude[:, None] * unit, upper - lower


#: pi / 2 split in three (Cody and Waite): the first has 11 significant bits, so
#: q x it is exact in float32 for |q| < 2^13 (|x| < 1.2e4 rad).
_HALF_PI = (1.5703125, float(np.float32(np.pi / 2 - 1.5703125)))
_HALF_PI = (*_HALF_PI, float(np.pi / 2 - _HALF_PI[0] - _HALF_PI[1]))


def sincos(x: jax.Array) -> tuple[jax.Array, jax.Array]:
    """(sin x, cos x) by quarter-turn reduction and Taylor polynomials of degree
    11 and 10 on [-pi/4, pi/4]; within 1e-6 of the exact values for |x| < 1e4
    (tests/test_turbulence.py). 5-6 times faster than jnp.sin plus jnp.cos
    on a CPU, and the field's cost is almost all sines (benchmarks/turbulence.py).
    Smooth within each quadrant; its derivative is the polynomials'."""
    q = jnp.round(x * (2.0 / np.pi))
    r = ((x - q * _HALF_PI[0]) - q * _HALF_PI[1]) - q * _HALF_PI[2]
    r2 = r * r
    s = r * (1.0 + r2 * (-1 / 6 + r2 * (1 / 120 + r2 * (-1 / 5040 + r2 * (
        1 / 362880 - r2 / 39916800)))))
    c = 1.0 + r2 * (-0.5 + r2 * (1 / 24 + r2 * (-1 / 720 + r2 * (
        1 / 40320 - r2 / 3628800))))
    quarter = q.astype(jnp.int32) & 3
    sin = jnp.where(quarter == 0, s, jnp.where(quarter == 1, c, jnp.where(
        quarter == 2, -s, -c)))
    cos = jnp.where(quarter == 0, c, jnp.where(quarter == 1, -s, jnp.where(
        quarter == 2, -c, s)))
    return sin, cos


def _perpendicular(g: jax.Array, k: jax.Array) -> jax.Array:
    """g (M, 3) less its component along k (M, 3): divergence-free modes."""
    unit = k / jnp.linalg.norm(k, axis=-1, keepdims=True)
    return g - jnp.sum(g * unit, axis=-1, keepdims=True) * unit


def _mean_wind(field) -> tuple[float, float, float]:
    """The horizontal wind (north, east, 0) m/s a field carries, if any."""
    return (getattr(field, "north", 0.0), getattr(field, "east", 0.0), 0.0)


@struct.dataclass
class VonKarmanTurbulence:
    """``field`` plus a frozen von Karman gust (module docstring).

    wavevector (M, 3) rad/m and amplitudes amp_cos, amp_sin (M, 3) m/s, NED;
    advection (3,) m/s, the mean wind that carries the frozen field.
    """

    field: object
    wavevector: jax.Array
    amp_cos: jax.Array
    amp_sin: jax.Array
    advection: jax.Array

    def gust_ned(self, pos_ned: jax.Array, t: jax.Array) -> jax.Array:
        """The gust (..., 3) m/s (north, east, down) at pos_ned (..., 3) m, t s.

        Elementwise products and sums over the modes (not matrix products, which
        vmap turns into many tiny ones) and a polynomial sine and cosine.
        """
        dtype = pos_ned.dtype
        t = jnp.asarray(t, dtype)[..., None]
        x = pos_ned - jnp.asarray(self.advection, dtype) * t
        k = jnp.asarray(self.wavevector, dtype)
        phase = sum(x[..., i, None] * k[..., i] for i in range(3))
        sin, cos = sincos(phase)
        a, b = jnp.asarray(self.amp_cos, dtype), jnp.asarray(self.amp_sin, dtype)
        return jnp.stack([jnp.sum(cos * a[..., i] + sin * b[..., i], axis=-1)
                          for i in range(3)], axis=-1)

    def wind_ned(self, pos_ned: jax.Array, t: jax.Array) -> jax.Array:
        return self.field.wind_ned(pos_ned, t) + self.gust_ned(pos_ned, t)

    def sigma(self) -> jax.Array:
        """The field's own std per axis (3,), m/s: sqrt(sum (a^2 + b^2) / 2)."""
        return jnp.sqrt(0.5 * jnp.sum(self.amp_cos ** 2 + self.amp_sin ** 2,
                                      axis=-2))

    def updraft_bounds(self):
        """The field's bounds widened by 3 std of the gust's vertical component
        and 3 times its gradient's expected rms, sqrt(sum k^2 x the modes' mean
        power): a few high-|k| modes carry the gradient, so its realised rms
        varies from draw to draw far more than the std does."""
        w_max, grad_max = self.field.updraft_bounds()
        k2 = jnp.sum(jnp.asarray(self.wavevector) ** 2, axis=-1)
        power = 0.5 * (self.amp_cos[..., 2] ** 2 + self.amp_sin[..., 2] ** 2)
        grad_rms = jnp.sqrt(jnp.sum(k2, axis=-1) * jnp.mean(power, axis=-1))
        return w_max + 3.0 * self.sigma()[..., 2], grad_max + 3.0 * grad_rms

    def validate(self) -> VonKarmanTurbulence:
        if callable(getattr(self.field, "validate", None)):
            self.field.validate()
        shape = np.shape(self.wavevector)
        for name in ("amp_cos", "amp_sin"):
            if np.shape(getattr(self, name)) != shape or shape[-1:] != (3,):
                raise ValueError(
                    f"VonKarmanTurbulence.{name} has shape "
                    f"{np.shape(getattr(self, name))}; allowed: the wavevector's "
                    f"shape {shape}, (M, 3)")
        check_range("VonKarmanTurbulence.advection", self.advection, low=-50.0,
                    high=50.0)
        return self


def von_karman_turbulence(
    key: jax.Array, field=None, intensity: str = "light",
    altitude_m: float = 100.0, *, n_modes: int = 256,
    min_wavelength_m: float = DEFAULT_MIN_WAVELENGTH_M,
    sigma: float | None = None, length_m: float | None = None,
    advection_ned=None,
) -> VonKarmanTurbulence:
    """A frozen von Karman gust on ``field`` (default still air), from ``key``.

    sigma (m/s) and length_m (the spectrum's L, m) default to MIL-F-8785C's
    sigma_w and L_w / 0.7468 at ``altitude_m`` for ``intensity``; modes shorter
    than min_wavelength_m (m) are cut. advection_ned (3,) m/s defaults to the
    field's horizontal wind (north, east), zero for a field without one.
    Jittable and vmappable over key (the others are Python numbers).
    """
    field = StillAir() if field is None else field
    sigma_w, scale = dryden_low_altitude(altitude_m, intensity)
    sigma = float(sigma_w[2]) if sigma is None else sigma
    length = float(scale[2] / INTEGRAL_SCALE_PER_L) if length_m is None else length_m
    _check_turbulence_args(n_modes, min_wavelength_m, sigma, length)
    k_max_l = 2.0 * math.pi / min_wavelength_m * length
    k_vec, k_cos, k_sin = jax.random.split(key, 3)
    wavevector, share = _draw_wavevectors(k_vec, int(n_modes), k_max_l, length)
    # per-axis variance (2/3) sum_m s_m^2 = sigma^2 x (the energy share kept)
    s = sigma * jnp.sqrt(1.5 * share)[:, None]
    amp = [s * _perpendicular(jax.random.normal(k, (n_modes, 3)), wavevector)
           for k in (k_cos, k_sin)]
    advection = _mean_wind(field) if advection_ned is None else advection_ned
    return VonKarmanTurbulence(
        field=field, wavevector=wavevector, amp_cos=amp[0], amp_sin=amp[1],
        advection=jnp.asarray(advection, jnp.float32) * jnp.ones(3, jnp.float32))


def _check_turbulence_args(n_modes, min_wavelength_m, sigma, length) -> None:
    if int(n_modes) != n_modes or n_modes < 1:
        raise ValueError(f"von_karman_turbulence n_modes = {n_modes!r} is not "
                         "allowed; allowed: a whole number >= 1")
    check_range("von_karman_turbulence min_wavelength_m", min_wavelength_m,
                low=0.0, high=1e4, low_open=True)
    check_range("von_karman_turbulence sigma", sigma, low=0.0, high=20.0)
    check_range("von_karman_turbulence length_m", length, low=0.0, high=1e5,
                low_open=True)


__all__ = ["DEFAULT_MIN_WAVELENGTH_M", "INTEGRAL_SCALE_PER_L", "VON_KARMAN_C",
           "VonKarmanTurbulence", "W20_KT", "dryden_low_altitude",
           "energy_fraction_below", "von_karman_energy", "von_karman_turbulence"]
