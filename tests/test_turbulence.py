"""The von Karman field of glider_jax.turbulence against exact references.

References independent of the code under test: the isotropic von Karman
correlation functions in closed form (Bessel functions K_1/3, K_2/3; the check
values 0.495 / 0.732 / 1.019 at 3 / 10 / 30 m for L = 100 m are reproduced below),
and, for the field cut at the span, the same statistics as integrals of the
spectrum E(k) = C sigma^2 L (kL)^4 / (1 + (kL)^2)^(17/6) below the cut (SciPy
quadrature). The field itself is evaluated through the functions the simulator
flies with (gust_ned, updraft_rate_along_path, wingtip_updraft_difference).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import integrate, special

from glider_jax import Airframe, GaussianUpdraft, make_env_params
from glider_jax.dynamics import wingtip_updraft_difference
from glider_jax.env import SoaringEnv
from glider_jax.state import FlightState
from glider_jax.turbulence import (
    DEFAULT_MIN_WAVELENGTH_M,
    INTEGRAL_SCALE_PER_L,
    VON_KARMAN_C,
    dryden_low_altitude,
    sincos,
    von_karman_turbulence,
)
from glider_jax.updraft import updraft_rate_along_path

L = 100.0  # m, the spectrum's L in the synthetic checks
SPAN = Airframe().span
FINE = 0.05  # m: a cut far below every separation checked


def f_exact(r):
    """Longitudinal correlation of the isotropic von Karman field."""
    x = np.asarray(r) / L
    return 2 ** (2 / 3) / special.gamma(1 / 3) * x ** (1 / 3) * special.kv(1 / 3, x)


def g_exact(r):
    """Transverse correlation of the isotropic von Karman field."""
    x = np.asarray(r) / L
    return 2 ** (2 / 3) / special.gamma(1 / 3) * x ** (1 / 3) * (
        special.kv(1 / 3, x) - x / 2 * special.kv(2 / 3, x))


def _spectral(kernel, k_max: float) -> float:
    """int_0^k_max E(k) kernel(k) dk for sigma = 1 (log-spaced quadrature)."""
    def e(k):
        x = k * L
        return VON_KARMAN_C * L * x ** 4 / (1 + x * x) ** (17 / 6)

    edges = np.logspace(-6, math.log10(k_max), 60)
    return sum(integrate.quad(lambda k: e(k) * kernel(k), a, b, limit=200)[0]
               for a, b in zip(edges[:-1], edges[1:], strict=True))


def _transverse_kernel(r):
    def kern(k):
        kr = k * r
        return np.sin(kr) / kr - (np.sin(kr) / kr ** 3 - np.cos(kr) / kr ** 2)
    return kern


def _longitudinal_kernel(r):
    return lambda k: 2 * (np.sin(k * r) / (k * r) ** 3 - np.cos(k * r) / (k * r) ** 2)


def cut_variance(min_wavelength: float) -> float:
    """Per-axis variance of the spectrum cut at min_wavelength, sigma = 1."""
    return 2 / 3 * _spectral(lambda k: 1.0, 2 * math.pi / min_wavelength)


def cut_correlations(min_wavelength: float, r: float) -> tuple[float, float]:
    """(f(r), g(r)) of the spectrum cut at min_wavelength."""
    k_max = 2 * math.pi / min_wavelength
    var = cut_variance(min_wavelength)
    return (_spectral(_longitudinal_kernel(r), k_max) / var,
            _spectral(_transverse_kernel(r), k_max) / var)


def cut_tip_std(min_wavelength: float) -> float:
    """std of w(y + b) - w(y) of the spectrum cut at min_wavelength, sigma = 1."""
    k_max = 2 * math.pi / min_wavelength
    return math.sqrt(2 * (cut_variance(min_wavelength)
                          - _spectral(_transverse_kernel(SPAN), k_max)))


def _fields(n_keys: int, n_modes: int, cut: float, seed: int = 0):
    keys = jax.random.split(jax.random.PRNGKey(seed), n_keys)
    return jax.vmap(lambda k: von_karman_turbulence(
        k, sigma=1.0, length_m=L, n_modes=n_modes, min_wavelength_m=cut))(keys)


def test_air_md_check_values_and_constants():
    """The closed forms reproduce the published wingtip check values; C makes
    the integral of E 1.5 sigma^2; the longitudinal integral scale is 0.7468 L;
    MIL-F-8785C's sigma_w is 0.1 W20 (15 kt light)."""
    np.testing.assert_allclose(np.sqrt(2 * (1 - g_exact([3.0, 10.0, 30.0]))),
                               [0.495, 0.732, 1.019], atol=6e-4)
    assert _spectral(lambda k: 1.0, 1e4) == pytest.approx(1.5, rel=1e-3)
    scale = integrate.quad(lambda r: float(f_exact(r)), 1e-9, 50 * L, limit=400)[0]
    assert scale == pytest.approx(INTEGRAL_SCALE_PER_L * L, rel=1e-3)
    sigma, _ = dryden_low_altitude(100.0, "light")
    assert sigma[2] == pytest.approx(0.1 * 15 * 0.514444)


def test_sincos_matches_float64():
    x = jax.random.uniform(jax.random.PRNGKey(3), (200_000,), minval=-1e4,
                           maxval=1e4)
    s, c = jax.jit(sincos)(x)
    exact = np.asarray(x, np.float64)
    assert np.abs(np.asarray(s) - np.sin(exact)).max() < 1e-6
    assert np.abs(np.asarray(c) - np.cos(exact)).max() < 1e-6
    ds = jax.jit(jax.vmap(jax.grad(lambda v: sincos(v)[0])))(x[:5000])
    assert np.abs(np.asarray(ds) - np.cos(exact[:5000])).max() < 1e-6


@pytest.mark.parametrize("cut", [FINE, DEFAULT_MIN_WAVELENGTH_M])
def test_per_axis_std_and_divergence(cut):
    """96 fields of 256 modes at 4,096 points in a 10 km box: each axis's std
    within 5 % of sigma and of the cut spectrum's; |div u| / |grad u| < 1e-3."""
    fields = _fields(96, 256, cut)  # log-k bands: one field's std spreads more
    pts = jax.random.uniform(jax.random.PRNGKey(9), (4096, 3), minval=-5e3,
                             maxval=5e3)
    u = jax.jit(jax.vmap(lambda f: f.gust_ned(pts, 0.0)))(fields)
    std = np.sqrt(np.mean(np.asarray(u, np.float64) ** 2, axis=(0, 1)))
    np.testing.assert_allclose(std, 1.0, rtol=0.05)
    np.testing.assert_allclose(std, math.sqrt(cut_variance(cut)), rtol=0.05)

    def div_ratio(f):
        jac = jax.vmap(jax.jacfwd(lambda p: f.gust_ned(p, 0.0)))(pts[:128])
        div = jnp.trace(jac, axis1=1, axis2=2)
        return jnp.max(jnp.abs(div)) / jnp.sqrt(jnp.mean(jnp.sum(jac ** 2, (1, 2))))

    assert float(jnp.max(jax.jit(jax.vmap(div_ratio))(fields))) < 1e-3


@pytest.mark.parametrize("cut", [FINE, DEFAULT_MIN_WAVELENGTH_M])
def test_correlation_functions_at_a_tenth_one_and_three_scales(cut):
    """The ensemble correlation of 8,192 drawn fields (256 modes each), exact
    over all space for each field (the mean of u_i(x) u_i(x + r e_x) over x is
    sum_m (a_mi^2 + b_mi^2) cos(k_mx r) / 2), within 10 % of the von Karman
    f and g (closed form for the fine cut, the cut spectrum's integrals at the
    span's cut) at r = 0.1 L, L, 3 L."""
    fields = _fields(8192, 256, cut, seed=1)
    power = 0.5 * (np.asarray(fields.amp_cos, np.float64) ** 2
                   + np.asarray(fields.amp_sin, np.float64) ** 2)
    kx = np.asarray(fields.wavevector[..., 0], np.float64)
    var = power.sum(axis=1).mean(axis=0)
    for r in (0.1 * L, L, 3 * L):
        corr = (power * np.cos(kx * r)[..., None]).sum(axis=1).mean(axis=0) / var
        f_ref, g_ref = ((f_exact(r), g_exact(r)) if cut == FINE
                        else cut_correlations(cut, r))
        assert corr[0] == pytest.approx(f_ref, rel=0.10), ("f", r)
        assert corr[1] == pytest.approx(g_ref, rel=0.10), ("g", r)
        assert corr[2] == pytest.approx(g_ref, rel=0.10), ("g", r)


@pytest.mark.parametrize("cut", [FINE, DEFAULT_MIN_WAVELENGTH_M])
def test_wingtip_difference_std(cut):
    """tau = V_w(left tip) - V_w(right tip) of the simulator, 64 fields x 2,048
    random positions and headings: its std within 10 % of sqrt(2 sigma^2 (1 -
    g(b))) (the fine cut; the cut spectrum's integral at the span's cut)."""
    fields = _fields(64, 256, cut, seed=2)
    k_pos, k_psi = jax.random.split(jax.random.PRNGKey(4))
    pos = jax.random.uniform(k_pos, (2048, 3), minval=-5e3, maxval=5e3)
    psi = jax.random.uniform(k_psi, (2048,), maxval=2 * math.pi)
    zeros = jnp.zeros((2048, 3))
    states = FlightState(pos_ned=pos, vel_body=zeros,
                         euler=zeros.at[:, 2].set(psi), rates=zeros)
    af = Airframe()

    def tau(f):
        return jax.vmap(lambda s: wingtip_updraft_difference(af, f, s, 0.0))(states)

    measured = float(np.sqrt(np.mean(np.asarray(jax.jit(jax.vmap(tau))(fields),
                                                np.float64) ** 2)))
    expected = (math.sqrt(2 * (1 - g_exact(SPAN))) if cut == FINE
                else cut_tip_std(cut))
    assert measured == pytest.approx(expected, rel=0.10)


def _glide(key: jax.Array, n_modes: int):
    """a_w (m/s^2), tau (m/s) and the vertical gust (m/s) along a straight 100 s
    glide at 10 m/s on a random heading, light turbulence at 100 m
    (MIL-F-8785C), every 0.05 s."""
    af = Airframe()
    t = jnp.arange(0.0, 100.0, 0.05)
    field = von_karman_turbulence(key, n_modes=n_modes)
    psi = jax.random.uniform(jax.random.fold_in(key, 1), (), maxval=6.283)
    vel = 10.0 * jnp.stack([jnp.cos(psi), jnp.sin(psi), 0.0])
    pos = jnp.array([0.0, 0.0, -100.0]) + t[:, None] * vel
    a_w = jax.vmap(lambda p, tt: updraft_rate_along_path(field, p, vel, tt))(pos, t)
    euler = jnp.stack([0.0, 0.0, psi])
    tau = jax.vmap(lambda p, tt: wingtip_updraft_difference(af, field, FlightState(
        p, jnp.zeros(3), euler, jnp.zeros(3)), tt))(pos, t)
    return a_w, tau, jax.vmap(field.gust_ned)(pos, t)[:, 2]


def _glide_cue_stds(n_modes: int, n_keys: int = 96) -> tuple[float, float]:
    """(std a_w m/s^2, std tau m/s) over n_keys glides (_glide) pooled."""
    def one(key):
        a_w, tau, _ = _glide(key, n_modes)
        return jnp.mean(a_w ** 2), jnp.mean(tau ** 2)

    keys = jax.random.split(jax.random.PRNGKey(11), n_keys)
    a_w, tau = jax.jit(jax.vmap(one))(keys)
    return float(np.sqrt(np.mean(a_w))), float(np.sqrt(np.mean(tau)))


@pytest.mark.slow
def test_cue_statistics_do_not_change_as_modes_are_doubled():
    """a_w and tau along 96 glides: their std changes by less than 5 % from 256 to
    512 and to 1,024 modes (the cut spectrum fixes them, not the mode count)."""
    stds = {m: _glide_cue_stds(m) for m in (256, 512, 1024)}
    for m in (512, 1024):
        for i, name in enumerate(("a_w", "tau")):
            assert stds[m][i] == pytest.approx(stds[256][i], rel=0.05), (name, m)


def _glide_mean_stds(n_modes: int, n_keys: int, seed: int) -> np.ndarray:
    """The mean over n_keys glides (_glide) of each one's std of (a_w, tau, the
    vertical gust)."""
    def one(key):
        return jnp.stack([jnp.std(x) for x in _glide(key, n_modes)])

    keys = jax.random.split(jax.random.PRNGKey(seed), n_keys)
    return np.asarray(jax.lax.map(one, keys, batch_size=32)).mean(axis=0)


@pytest.mark.slow
def test_the_mode_counts_flown_give_the_converged_cue_statistics():
    """Issue 35: the mean over fields of a glide's std at S5's modes is within
    5 % of the 2,048-mode value for a_w and tau and within 2 % for the gust
    itself; at training's within 10 % for a_w (512 fields each, 128 at 2,048
    modes; the equal-energy bands gave a_w 15 % low at 64 modes)."""
    from sweeps.recipe import REAL_AIR_MODES
    from sweeps.stages.robust import TURBULENCE_MODES

    converged = _glide_mean_stds(2048, 128, seed=3)
    s5 = _glide_mean_stds(TURBULENCE_MODES, 512, seed=4)
    np.testing.assert_allclose(s5[:2], converged[:2], rtol=0.05)
    np.testing.assert_allclose(s5[2], converged[2], rtol=0.02)
    training = _glide_mean_stds(REAL_AIR_MODES, 512, seed=5)
    np.testing.assert_allclose(training[0], converged[0], rtol=0.10)


@pytest.mark.slow
def test_gradient_of_R_through_a_100s_flight_in_turbulence(x64):
    """dR / d(turbulence amplitude) through a 100 s circling flight in the paper's
    thermal plus light von Karman turbulence, float64: finite and within 1e-3 of
    central differences."""
    base = von_karman_turbulence(jax.random.PRNGKey(2), GaussianUpdraft(), "light",
                                 n_modes=32)
    env = SoaringEnv()

    def R(scale):
        field = base.replace(amp_cos=base.amp_cos * scale,
                             amp_sin=base.amp_sin * scale)
        params = make_env_params(updraft=field, start_x=-40.0, start_y=20.0,
                                 physics_step_s=0.05)
        _, s = env.reset(jax.random.PRNGKey(0), params)

        def body(carry, _):
            s, total = carry
            _, s, r, _, _, _ = env.step_env(None, s, jnp.array([0.6, 0.75]), params)
            return (s, total + r), None

        return jax.lax.scan(body, (s, jnp.zeros(())), None,
                            length=params.episode_steps)[0][1]

    grad = float(jax.jit(jax.grad(R))(jnp.asarray(1.0)))
    h = 1e-4
    fd = float((jax.jit(R)(1.0 + h) - jax.jit(R)(1.0 - h)) / (2 * h))
    assert np.isfinite(grad)
    assert grad == pytest.approx(fd, rel=1e-3, abs=1e-3)


def test_field_is_advected_by_the_mean_wind():
    """Taylor's hypothesis: u(x, t) = u(x - W t, 0), W the base field's wind."""
    from glider_jax import ThermalField

    base = ThermalField(w0=np.zeros(1), north=2.0, east=-1.0, drift="bubble")
    field = von_karman_turbulence(jax.random.PRNGKey(0), base, n_modes=16)
    np.testing.assert_allclose(field.advection, [2.0, -1.0, 0.0])
    p = jnp.array([10.0, 20.0, -100.0])
    moved = field.gust_ned(p + 5.0 * jnp.array([2.0, -1.0, 0.0]), 5.0)
    np.testing.assert_allclose(moved, field.gust_ned(p, 0.0), atol=1e-5)


@pytest.mark.parametrize(("kwargs", "needle"), [
    ({"n_modes": 0}, "n_modes = 0"),
    ({"min_wavelength_m": -1.0}, "min_wavelength_m"),
    ({"sigma": -0.5}, "sigma"),
    ({"intensity": "gale"}, "intensity = 'gale'"),
])
def test_bad_turbulence_arguments_are_refused(kwargs, needle):
    with pytest.raises(ValueError, match=needle):
        von_karman_turbulence(jax.random.PRNGKey(0), **kwargs)
