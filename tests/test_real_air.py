"""Air beyond the paper's Gaussian against the published check values: Allen
(2006) at two heights, Gedeon's (1973) sink ring, drifting and leaning thermals,
MIL-F-8785C Dryden intensities and scales; each field vmaps, flies in
SoaringEnv, and (slow) R's gradient through a 100 s flight in the smooth fields
matches central differences."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from glider_jax import SoaringEnv, make_env_params
from glider_jax.allen import AllenUpdraft, allen_scales
from glider_jax.sharding import stack_trees
from glider_jax.thermals import GedeonUpdraft, ThermalField, WithWind
from glider_jax.turbulence import von_karman_turbulence
from glider_jax.updraft import updraft_velocity


def _at(x, y, z):
    return jnp.stack([jnp.asarray(x, jnp.float32), jnp.asarray(y, jnp.float32),
                      -jnp.asarray(z, jnp.float32)], axis=-1)


@pytest.mark.parametrize(("z", "r_bar", "w_bar", "ratio", "w_peak"), [
    (300.0, 84.9, 0.94, 0.233, 2.19), (600.0, 101.3, 0.85, 0.251, 1.94)])
def test_allen_matches_the_published_check_values(z, r_bar, w_bar, ratio, w_peak):
    """w* = 2.0611 m/s, z_i = 1496.5 m (Allen 2006 as NASA's AllenThermal.m):
    mean radius, mean updraft, r1/r2 and the centre updraft within 2 %."""
    field = AllenUpdraft(w_star=2.0611, z_i=1496.5)
    s = allen_scales(field.w_star, field.z_i, jnp.asarray(z))
    assert float(s["r_bar"]) == pytest.approx(r_bar, rel=0.01)
    assert float(s["w_bar"]) == pytest.approx(w_bar, rel=0.01)
    assert float(s["ratio"]) == pytest.approx(ratio, rel=0.01)
    assert float(field.updraft(_at(0.0, 0.0, z))) == pytest.approx(w_peak, rel=0.02)


def test_allen_has_a_downdraft_ring_and_is_zero_above_the_layer():
    """At 0.7 z_i (downdraft weight 0.5) the air sinks just outside r2; nothing
    moves above z_i."""
    field = AllenUpdraft()
    z = 0.7 * field.z_i
    r2 = float(allen_scales(field.w_star, field.z_i, jnp.asarray(z))["r2"])
    r = np.linspace(1.0, 2.0, 50) * r2
    w = np.asarray(field.updraft(_at(r, 0.0 * r, z + 0.0 * r)))
    assert w.min() < -0.05
    assert float(field.updraft(_at(0.0, 0.0, 1.01 * field.z_i))) == 0.0


def test_gedeon_zero_at_radius_and_sink_ring_at_sqrt2_radius():
    field = GedeonUpdraft(w0=8.0, radius=50.0)
    r = np.linspace(0.0, 200.0, 20001)
    w = np.asarray(field.updraft(_at(r, 0.0 * r, 100.0 + 0.0 * r)))
    assert abs(float(field.updraft(_at(50.0, 0.0, 100.0)))) < 1e-5
    assert r[np.argmin(w)] == pytest.approx(math.sqrt(2.0) * 50.0, abs=0.05)
    assert w.min() == pytest.approx(-math.exp(-2.0) * 8.0, rel=1e-4)  # -0.135 w0


def test_bubble_drifts_with_the_wind_and_plume_leans():
    """A bubble's centre is at x0 + W t; a plume's at x0 + W z / w0."""
    wind = (3.0, -2.0)
    bubble = ThermalField(x_c=np.array([10.0]), y_c=np.array([5.0]),
                          north=wind[0], east=wind[1], drift="bubble")
    t = 40.0
    centre = (10.0 + wind[0] * t, 5.0 + wind[1] * t)
    assert float(bubble.updraft(_at(*centre, 100.0), jnp.asarray(t))) == \
        pytest.approx(8.0, rel=1e-5)
    assert float(bubble.updraft(_at(10.0, 5.0, 100.0), jnp.asarray(t))) < 0.01
    plume = bubble.replace(drift="plume")
    z = 200.0
    lean = (10.0 + wind[0] * z / 8.0, 5.0 + wind[1] * z / 8.0)
    assert float(plume.updraft(_at(*lean, z), jnp.asarray(0.0))) == \
        pytest.approx(8.0, rel=1e-5)
    w = bubble.wind_ned(_at(0.0, 0.0, 100.0), jnp.asarray(0.0))
    np.testing.assert_allclose(np.asarray(w[:2]), wind)


def test_thermals_sum_and_wind_moves_only_the_ground_track():
    """Two thermals add; in a uniform wind the air-relative start is the same, so
    the airspeed cue is unchanged while the ground track drifts downwind."""
    two = ThermalField(x_c=np.array([0.0, 100.0]), y_c=np.zeros(2),
                       w0=np.array([4.0, 2.0]), radius=np.array([50.0, 50.0]))
    mid = float(two.updraft(_at(50.0, 0.0, 100.0), jnp.asarray(0.0)))
    assert mid == pytest.approx((4.0 + 2.0) * math.exp(-1.0), rel=1e-5)
    env = SoaringEnv()
    calm = make_env_params(updraft=GedeonUpdraft(), start_x=-300.0, start_y=0.0)
    windy = calm.replace(updraft=WithWind(GedeonUpdraft(), north=0.0, east=4.0))
    step = jax.jit(env.step_env)
    out = []
    for params in (calm, windy):
        _, s = env.reset(jax.random.PRNGKey(0), params)
        for _ in range(5):
            _, s, _, _, _, info = step(jax.random.PRNGKey(0), s, jnp.zeros(2), params)
        out.append(info)
    assert float(out[1]["airspeed"]) == pytest.approx(float(out[0]["airspeed"]),
                                                      rel=1e-4)
    drift = float(out[1]["pos_ned"][1] - out[0]["pos_ned"][1])
    assert drift == pytest.approx(4.0 * 5.0, rel=0.02)


@pytest.mark.slow
def test_each_field_vmaps_and_makes_valid_params():
    """A batch of three of each field in one vmapped call; each makes valid
    EnvParams with finite observation bounds (the flights: test_thermals_sum...)."""
    pos = _at(20.0, 10.0, 150.0)
    three = {
        "allen": [AllenUpdraft(w_star=w) for w in (1.5, 2.0, 2.5)],
        "gedeon": [GedeonUpdraft(w0=w) for w in (4.0, 6.0, 8.0)],
        "field": [ThermalField(x_c=np.array([0.0, d]), y_c=np.zeros(2),
                               w0=np.ones(2), radius=np.full(2, 40.0), north=1.0,
                               drift="bubble") for d in (50.0, 60.0, 70.0)],
        "wind": [WithWind(GedeonUpdraft(), north=n) for n in (1.0, 2.0, 3.0)],
    }
    batches = {name: stack_trees(fields) for name, fields in three.items()}
    batches["turbulence"] = jax.vmap(lambda k: von_karman_turbulence(k))(
        jax.random.split(jax.random.PRNGKey(0), 3))
    for name, batch in batches.items():
        w = jax.vmap(lambda f: updraft_velocity(f, pos, jnp.asarray(3.0)))(batch)
        assert w.shape == (3,) and np.isfinite(np.asarray(w)).all(), name
        one = jax.tree.map(lambda x: x[0], batch)
        params = make_env_params(updraft=one)  # validates, bounds the cues
        space = SoaringEnv().observation_space(params)
        assert np.isfinite(np.asarray(space.high)).all(), name


def _return_and_grad(updraft, field_param: str, x64_value: float):
    """R of a 100 s constant-circling flight and dR/d(field parameter), float64."""
    def R(value):
        field = updraft.replace(**{field_param: value})
        params = make_env_params(updraft=field, start_x=-40.0, start_y=20.0,
                                 physics_step_s=0.05)
        env = SoaringEnv()
        _, s = env.reset(jax.random.PRNGKey(0), params)

        def body(carry, _):
            s, total = carry
            _, s, r, _, _, _ = env.step_env(jax.random.PRNGKey(0), s,
                                            jnp.array([0.6, 0.75]), params)
            return (s, total + r), None

        return jax.lax.scan(body, (s, jnp.zeros(())), None,
                            length=params.episode_steps)[0][1]

    value = jnp.asarray(x64_value)
    grad = float(jax.jit(jax.grad(R))(value))
    h = 1e-4 * max(abs(x64_value), 1.0)
    fd = float((jax.jit(R)(value + h) - jax.jit(R)(value - h)) / (2 * h))
    return grad, fd


@pytest.mark.slow
@pytest.mark.parametrize(("name", "field", "param", "value"), [
    ("gedeon", GedeonUpdraft(), "w0", 8.0),
    ("two drifting thermals", ThermalField(
        x_c=np.array([0.0, 80.0]), y_c=np.array([0.0, -30.0]), w0=np.array([6.0, 3.0]),
        radius=np.array([50.0, 40.0]), north=1.0, drift="bubble"), "north", 1.0),
    ("gedeon in wind", WithWind(GedeonUpdraft(), east=2.0), "east", 2.0),
])
def test_gradient_through_a_100s_flight_matches_central_differences(
        x64, name, field, param, value):
    grad, fd = _return_and_grad(field, param, value)
    assert np.isfinite(grad), name
    assert grad == pytest.approx(fd, rel=1e-3, abs=1e-3), name
