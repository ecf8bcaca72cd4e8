"""glider_jax.shear: the named wind profiles, the plume's lean against quadrature
and its derivative, where the core is, and bad input."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from glider_jax import GaussianUpdraft
from glider_jax.shear import ShearedWind


def test_the_power_and_log_laws_by_their_formulas():
    power = ShearedWind(u_ref=3.0, z_ref=100.0, exponent=1 / 7, profile="power")
    log = ShearedWind(u_ref=5.0, z_ref=100.0, roughness=0.03, profile="log")
    z = np.array([10.0, 100.0, 300.0])
    np.testing.assert_allclose(power.speed(z), 3.0 * (z / 100.0) ** (1 / 7),
                               rtol=1e-6)
    np.testing.assert_allclose(log.speed(z), 5.0 * np.log(z / 0.03)
                               / np.log(100.0 / 0.03), rtol=1e-6)
    # held below the floor: finite at the ground
    assert float(log.speed(0.0)) == pytest.approx(float(log.speed(1.0)))


@pytest.mark.parametrize("profile", ["power", "log"])
def test_the_lean_is_the_integral_of_u_over_w_core(profile):
    """lean(z) against a fine trapezoid of u / w_core from 0, and d lean / dz =
    u(z) / w_core by autodiff (the plume's slope is the wind over its rise)."""
    wind = ShearedWind(u_ref=4.0, w_core=6.0, profile=profile)
    grid = np.linspace(0.0, 400.0, 400_001)
    u = np.asarray(wind.speed(grid), np.float64)
    quad = np.concatenate([[0.0], np.cumsum((u[1:] + u[:-1]) / 2 * np.diff(grid))])
    for z in (0.5, 1.0, 50.0, 100.0, 400.0):
        i = int(round(z / 400.0 * (len(grid) - 1)))
        assert float(wind.lean(z)) == pytest.approx(quad[i] / 6.0, rel=1e-4, abs=1e-6)
        slope = jax.grad(lambda h: wind.lean(h))(jnp.float32(z))
        assert float(slope) == pytest.approx(float(wind.speed(z)) / 6.0, rel=1e-4)


def test_the_plume_core_leans_downwind_and_the_air_blows_through_it():
    """At 100 m the updraft peaks lean(100) m east of the source (toward east),
    where the horizontal wind is u(100); at 0 m it stands on the source."""
    wind = ShearedWind(field=GaussianUpdraft(), u_ref=3.0, direction=math.pi / 2)
    lean = float(wind.lean(100.0))
    a, u_floor = 1 / 7, 3.0 * 0.01 ** (1 / 7)  # below 1 m: u(1 m) held
    closed = (3.0 * 100.0 / (8.0 * (1 + a))
              + (u_floor - u_floor / (1 + a)) * 1.0 / 8.0)
    assert lean == pytest.approx(closed, rel=1e-5)
    east = np.linspace(-100.0, 150.0, 2501)
    pos = np.stack([np.zeros_like(east), east, np.full_like(east, -100.0)], -1)
    w = np.asarray(wind.wind_ned(jnp.asarray(pos, jnp.float32), 0.0))
    assert east[np.argmin(w[:, 2])] == pytest.approx(lean, abs=0.2)
    assert -w[:, 2].min() == pytest.approx(8.0, rel=1e-4)
    np.testing.assert_allclose(w[:, 1], float(wind.speed(100.0)), rtol=1e-6)
    np.testing.assert_allclose(w[:, 0], 0.0, atol=1e-5)


def test_the_bubble_drifts_with_the_wind_at_its_height():
    wind = ShearedWind(u_ref=5.0, profile="log", carry="bubble", z_drift=100.0,
                       direction=0.0)
    t = 20.0
    north = np.linspace(-50.0, 200.0, 2501)
    for z in (100.0, 300.0):
        pos = np.stack([north, np.zeros_like(north), np.full_like(north, -z)], -1)
        w = np.asarray(wind.wind_ned(jnp.asarray(pos, jnp.float32), t))
        assert north[np.argmin(w[:, 2])] == pytest.approx(5.0 * t, abs=0.2)
        np.testing.assert_allclose(w[:, 0], float(wind.speed(z)), rtol=1e-6)


@pytest.mark.parametrize(("changes", "needle"), [
    ({"profile": "cubic"}, "ShearedWind.profile"),
    ({"carry": "kite"}, "ShearedWind.carry"),
    ({"u_ref": -1.0}, "ShearedWind.u_ref"),
    ({"roughness": 2.0}, "ShearedWind.roughness"),
    ({"w_core": 0.0}, "ShearedWind.w_core"),
])
def test_bad_input_names_the_field(changes, needle):
    with pytest.raises(ValueError, match=needle):
        ShearedWind(**changes).validate()


def test_a_thermal_field_in_a_sheared_wind_by_the_power_law():
    """ThermalField: a uniform wind's plume leans W z / w (its old rule); with a
    Hellmann exponent the wind at z is W (z / 100)^a, the plume's lean is
    W int_0^z (z'/100)^a dz' / w, and 'blend' is the bubble at 0, the plume at 1."""
    from glider_jax.shear import power_factor_integral
    from glider_jax.thermals import ThermalField

    base = dict(north=2.0, east=0.0, w0=np.array([8.0]))
    z = jnp.asarray([50.0, 300.0])
    uniform = ThermalField(**base, drift="plume")
    np.testing.assert_allclose(uniform.centres(z, 0.0)[0][:, 0], 2.0 * z / 8.0,
                               rtol=1e-6)
    sheared = ThermalField(**base, shear_exponent=0.25, drift="plume").validate()
    lean = np.asarray(sheared.centres(z, 0.0)[0][:, 0])
    np.testing.assert_allclose(lean, 2.0 * np.asarray(
        power_factor_integral(z, 0.25)) / 8.0, rtol=1e-6)
    pos = jnp.asarray([[0.0, 0.0, -50.0], [0.0, 0.0, -300.0]])
    np.testing.assert_allclose(np.asarray(sheared.wind_ned(pos, 0.0))[:, 0],
                               2.0 * (np.asarray(z) / 100.0) ** 0.25, rtol=1e-6)
    for plume, expect in ((0.0, 2.0 * 7.0), (1.0, lean[1])):
        blend = ThermalField(**base, shear_exponent=0.25, plume=plume,
                             drift="blend")
        assert float(blend.centres(z, 7.0)[0][1, 0]) == pytest.approx(expect,
                                                                    rel=1e-6)
    with pytest.raises(ValueError, match="ThermalField.shear_exponent"):
        ThermalField(shear_exponent=1.5).validate()


def test_real_air_draws_sheared_winds_and_plumes_in_their_proportions():
    """Of the windy draws, p_shear carry an exponent uniform in its range and
    p_plume lean; calm draws carry neither; and the other draws do not move
    when the new ones change (their own key)."""
    from glider_jax.real_air import RECORD_FIELDS, RealAirDistribution, draw_real_air

    n = 4000

    def draws(**kw):
        dist = RealAirDistribution(p_paper=0.0, p_wind=0.5, **kw)
        keys = jax.random.split(jax.random.PRNGKey(3), n)
        rec = jax.jit(jax.vmap(lambda k: draw_real_air(dist, k).record()))(keys)
        return dict(zip(RECORD_FIELDS, np.asarray(rec).T, strict=True))

    f = draws(p_shear=0.3, p_plume=0.6, shear_exponent=(0.1, 0.3))
    windy = f["wind_speed"] > 0
    sheared = f["shear_exponent"] > 0
    assert not np.any(sheared & ~windy) and not np.any((f["plume"] > 0) & ~windy)
    tol = 4 * np.sqrt(0.25 / windy.sum())
    assert abs(sheared[windy].mean() - 0.3) < tol
    assert abs((f["plume"][windy] > 0).mean() - 0.6) < tol
    a = f["shear_exponent"][sheared]
    assert a.min() >= 0.1 and a.max() <= 0.3 and a.max() > 0.29 and a.min() < 0.11
    g = draws(p_shear=0.0, p_plume=0.0)
    assert not g["shear_exponent"].any() and not g["plume"].any()
    for name in RECORD_FIELDS[:7]:
        np.testing.assert_array_equal(f[name], g[name])
