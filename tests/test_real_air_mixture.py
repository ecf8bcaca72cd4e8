"""glider_jax.real_air: the mixture draws what it says (kinds in their
proportions, every range, the paper's air exactly), the curriculum's difficulty
scales the departures from the paper's air and rises with the env's step count
across auto-resets, and the critic's extra view of the air has its size."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from glider_jax import GaussianUpdraft, SoaringEnv
from glider_jax.memory import CueMemory
from glider_jax.real_air import (
    AIR_EXTRAS,
    KINDS,
    RECORD_FIELDS,
    RealAirDistribution,
    RealAirEnv,
    draw_real_air,
)
from glider_jax.varied_air import TYPICAL_CUE_NOISE

# Issue 23's research module (not yet wired into the study): its checks draw
# and fly many episodes (about 2 min on 2 cores), so they run with the slow ones.
pytestmark = pytest.mark.slow

N = 4000


def _draws(dist, d=1.0, n=N, seed=0):
    keys = jax.random.split(jax.random.PRNGKey(seed), n)
    return jax.jit(jax.vmap(lambda k: draw_real_air(dist, k, d)))(keys)


def _field(draws):
    return {f: np.asarray(x) for f, x in zip(RECORD_FIELDS, np.asarray(
        jax.vmap(lambda d: d.record())(draws)).T, strict=True)}


def test_kinds_in_their_proportions():
    dist = RealAirDistribution(p_paper=0.4, p_allen=0.25, p_gedeon=0.5)
    kind = _field(_draws(dist))["kind"].astype(int)
    frac = np.bincount(kind, minlength=len(KINDS)) / N
    rest = 0.6
    expected = [0.4, rest * 0.75 * 0.5, rest * 0.75 * 0.5, rest * 0.25]
    # 4 sigma of a binomial of N draws
    assert np.all(np.abs(frac - expected) < 4 * np.sqrt(0.25 / N)), frac


def test_modifiers_in_their_proportions_and_ranges():
    dist = RealAirDistribution(p_paper=0.0, p_wind=0.5, p_turbulence=0.3,
                               p_noise=0.7, max_wind=3.0, max_turbulence=0.8,
                               max_noise=1.5)
    draws = _draws(dist)
    f = _field(draws)
    for name, p, top in (("wind_speed", 0.5, 3.0), ("turbulence", 0.3, 0.8),
                         ("noise", 0.7, 1.5)):
        on = f[name] > 0
        assert abs(on.mean() - p) < 4 * np.sqrt(0.25 / N), (name, on.mean())
        assert f[name].max() <= top and f[name].max() > 0.95 * top, name
    noise = np.asarray(draws.noise_std)
    np.testing.assert_allclose(noise, f["noise"][:, None] * TYPICAL_CUE_NOISE,
                               rtol=1e-5, atol=1e-7)
    # the gust's amplitude is zero where no turbulence was drawn
    amp = np.abs(np.asarray(draws.air.gust.amp_cos)).sum(axis=(1, 2))
    assert np.all(amp[f["turbulence"] == 0] == 0) and np.all(
        amp[f["turbulence"] > 0] > 0)


def test_paper_turbulence_in_its_proportion_and_range():
    """p_paper_turbulence: of the paper's-air draws, that share carries a gust of
    0 to max_turbulence; the thermal, wind and noise stay the paper's."""
    dist = RealAirDistribution(p_paper=0.5, p_turbulence=0.2,
                               p_paper_turbulence=0.7, max_turbulence=1.5)
    f = _field(_draws(dist))
    paper = f["kind"] == KINDS.index("paper")
    on = f["turbulence"] > 0
    n_paper, n_rest = paper.sum(), (~paper).sum()
    assert abs(on[paper].mean() - 0.7) < 4 * np.sqrt(0.25 / n_paper)
    assert abs(on[~paper].mean() - 0.2) < 4 * np.sqrt(0.25 / n_rest)
    top = f["turbulence"][paper].max()
    assert top <= 1.5 and top > 0.95 * 1.5
    assert np.all(f["wind_speed"][paper] == 0) and np.all(f["noise"][paper] == 0)
    assert np.all(f["start_altitude"][paper] == 100.0)


def test_thermal_ranges_and_counts():
    dist = RealAirDistribution(p_paper=0.0, p_allen=0.0, max_thermals=3,
                               w0=(5.0, 10.0), radius=(40.0, 65.0),
                               centre_offset=25.0, others_distance=(100.0, 200.0))
    draws = _draws(dist)
    g = draws.air.gaussian
    w0, radius = np.asarray(g.w0), np.asarray(g.radius)
    count = np.asarray(draws.n_thermals)
    assert set(np.unique(count)) == {1, 2, 3}
    assert np.all((w0 > 0).sum(axis=1) == count)
    active = w0 > 0
    assert w0[active].min() >= 5.0 and w0[active].max() <= 10.0
    assert radius.min() >= 40.0 and radius.max() <= 65.0
    x, y = np.asarray(g.x_c), np.asarray(g.y_c)
    first = np.hypot(x[:, 0], y[:, 0])
    assert first.max() <= 25.0 + 1e-4 and first.max() > 24.0
    others = np.hypot(x[:, 1:] - x[:, :1], y[:, 1:] - y[:, :1])
    assert others.min() >= 100.0 - 1e-3 and others.max() <= 200.0 + 1e-3


def test_allen_draws():
    dist = RealAirDistribution(p_paper=0.0, p_allen=1.0, allen_w_star=(1.5, 3.0),
                               allen_altitude=(100.0, 300.0))
    draws = _draws(dist, n=1000)
    f = _field(draws)
    assert np.all(f["kind"] == KINDS.index("allen"))
    assert np.all(np.asarray(draws.air.weights) == np.array([0.0, 0.0, 1.0]))
    w = np.asarray(draws.air.allen.w_star)
    assert w.min() >= 1.5 and w.max() <= 3.0
    alt = f["start_altitude"]
    assert alt.min() >= 100.0 and alt.max() <= 300.0 and alt.std() > 40.0


def test_paper_draws_are_the_paper_air():
    dist = RealAirDistribution(p_paper=1.0)
    draws = _draws(dist, n=16)
    f = _field(draws)
    assert np.all(f["kind"] == 0) and np.all(f["wind_speed"] == 0)
    assert np.all(f["turbulence"] == 0) and np.all(f["noise"] == 0)
    assert np.all(f["start_altitude"] == 100.0)
    pos = jax.random.uniform(jax.random.PRNGKey(3), (64, 3), minval=-150.0,
                             maxval=150.0).at[:, 2].set(-100.0)
    air = jax.tree.map(lambda x: x[5], draws.air)
    np.testing.assert_allclose(air.wind_ned(pos, jnp.asarray(30.0)),
                               GaussianUpdraft().wind_ned(pos, 30.0), atol=1e-5)


def test_difficulty_zero_is_paper_like_and_scales():
    dist = RealAirDistribution(p_paper=0.0, p_allen=0.0, max_thermals=1)
    zero = _draws(dist, d=0.0, n=500)
    f0 = _field(zero)
    assert np.all(f0["wind_speed"] == 0) and np.all(f0["turbulence"] == 0)
    assert np.all(f0["noise"] == 0)
    np.testing.assert_allclose(np.asarray(zero.air.gaussian.w0), 8.0)
    np.testing.assert_allclose(np.asarray(zero.air.gaussian.radius), 50.0)
    half = _field(_draws(dist, d=0.5))
    full = _field(_draws(dist, d=1.0))
    for name in ("wind_speed", "turbulence", "noise"):
        assert abs(half[name].max() / full[name].max() - 0.5) < 0.02, name


def test_curriculum_ramps_with_the_count_across_resets():
    dist = RealAirDistribution(ramp_steps=300, min_difficulty=0.2)
    assert float(dist.difficulty(0)) == pytest.approx(0.2)
    assert float(dist.difficulty(150)) == pytest.approx(0.6)
    assert float(dist.difficulty(10_000)) == 1.0
    env = RealAirEnv(SoaringEnv(), dist)
    params = env.default_params
    _, state = env.reset(jax.random.PRNGKey(0), params)
    step = jax.jit(lambda k, s: env.step(k, s, jnp.array([-1.0, 1.0]), params))
    counts, diffs = [], []
    for i in range(260):
        _, state, _, term, trunc, info = step(jax.random.PRNGKey(i + 1), state)
        if bool(term | trunc):
            counts.append(i + 1)
            diffs.append(float(state.draw.difficulty))
    assert int(state.count) == 260
    assert len(counts) >= 2, "a hard dive should end episodes"
    np.testing.assert_allclose(diffs, [0.2 + 0.8 * c / 300 for c in counts],
                               rtol=1e-6)


def test_critic_sees_the_air_extras():
    inner = CueMemory(SoaringEnv(), frames=2, last_action=False)
    plain = RealAirEnv(inner)
    rich = RealAirEnv(inner, critic_air=tuple(AIR_EXTRAS))
    params = plain.default_params
    extra = sum(size for size, _ in AIR_EXTRAS.values())
    _, state = rich.reset(jax.random.PRNGKey(1), params)
    c_plain = plain.critic_observation(params, state)
    c_rich = rich.critic_observation(params, state)
    assert c_rich.shape[0] == c_plain.shape[0] + extra
    assert rich.critic_observation_space(params).shape == c_rich.shape
    np.testing.assert_array_equal(c_rich[:c_plain.shape[0]], c_plain)
    # the actor's view and scaling ("paper" bounds) are the inner env's
    np.testing.assert_array_equal(rich.observation_space(params).high,
                                  inner.observation_space(params).high)
    wide = RealAirEnv(inner, obs_bounds="widest")
    assert np.all(wide.observation_space(params).high
                  >= inner.observation_space(params).high)
    with pytest.raises(ValueError, match="critic_air"):
        RealAirEnv(inner, critic_air=("nope",))


def test_bad_distribution():
    with pytest.raises(ValueError, match="p_paper"):
        RealAirDistribution(p_paper=1.5)
    with pytest.raises(ValueError, match="w0"):
        dataclasses.replace(RealAirDistribution(), w0=(10.0, 5.0))
