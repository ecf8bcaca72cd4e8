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
