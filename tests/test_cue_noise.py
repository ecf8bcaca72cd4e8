"""Sensor noise on the cues (EnvParams.cue_noise_std, cue_noise_corr_time_s): a
first-order Gauss-Markov process whose stationary std and lag-one correlation
exp(-dt / T) are checked against their formulas; zero noise leaves every
observation bit-identical to the clean cues; the privileged critic sees clean
cues."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import glider_jax as gj
from glider_jax.cues import scale_cues
from glider_jax.env import next_cue_noise

STD = np.array([0.05, 0.05, 0.05, 0.2, 0.5, 0.01, 0.01, 0.01, 0.02, 0.1, 0.3, 0.05])


def _noise_series(params, steps: int, key) -> np.ndarray:
    """The noise over ``steps`` agent steps from its stationary start (steps, 12)."""
    start = params.cue_noise_std * jax.random.normal(jax.random.PRNGKey(99), (12,))

    def one(noise, k):
        noise = next_cue_noise(params, noise, k)
        return noise, noise

    _, series = jax.lax.scan(one, jnp.asarray(start, jnp.float32),
                             jax.random.split(key, steps))
    return np.asarray(series, np.float64)


@pytest.mark.parametrize("corr_time", [0.0, 5.0])
def test_noise_std_and_correlation_match_the_gauss_markov_formulas(corr_time):
    params = gj.make_env_params(cue_noise_std=STD, cue_noise_corr_time_s=corr_time)
    series = _noise_series(params, 40_000, jax.random.PRNGKey(0))
    np.testing.assert_allclose(series.std(axis=0), STD, rtol=0.05)
    lag1 = np.array([np.corrcoef(series[:-1, i], series[1:, i])[0, 1]
                     for i in range(12)])
    expected = math.exp(-1.0 / corr_time) if corr_time else 0.0
    np.testing.assert_allclose(lag1, expected, atol=0.03)


def test_env_observes_noisy_cues_and_the_critic_clean_ones():
    """Through reset and step: obs - the clean cues' observation is the scaled
    noise (std within 5 % over 64 gliders x 100 steps, white noise); the critic
    observation and info['cues_si'] carry no noise."""
    env = gj.SoaringEnv()
    params = gj.make_env_params(cue_noise_std=STD)
    keys = jax.random.split(jax.random.PRNGKey(1), 64)

    def flight(key):
        k_reset, k_steps = jax.random.split(key)
        obs, state = env.reset(k_reset, params)

        def one(carry, k):
            obs, state = carry
            obs2, state2, _, _, _, info = env.step_env(k, state, jnp.zeros(2),
                                                       params)
            clean = env.observe(params, info["cues_si"])
            critic = env.critic_observation(params, state2)[:12]
            return (obs2, state2), (obs2 - clean, critic - scale_cues(
                info["cues_si"]))

        _, (diff, critic_diff) = jax.lax.scan(one, (obs, state),
                                              jax.random.split(k_steps, 100))
        return diff, critic_diff

    diff, critic_diff = jax.jit(jax.vmap(flight))(keys)
    diff = np.asarray(diff, np.float64).reshape(-1, 12)
    scale = np.asarray(scale_cues(jnp.ones(12)), np.float64)  # K on a_w and tau
    np.testing.assert_allclose(diff.std(axis=0) / scale, STD, rtol=0.05)
    assert np.all(np.asarray(critic_diff) == 0.0)


def test_zero_noise_leaves_the_observations_bit_identical():
    """Default params (no noise): the reset's observation and every step's equal
    the observation of the clean cues they were made from, bit for bit."""
    env = gj.SoaringEnv()
    params = gj.make_env_params(start_heading_spread_deg=180.0)
    obs, state = env.reset(jax.random.PRNGKey(2), params)
    assert np.array_equal(np.asarray(obs), np.asarray(env.observe(
        params, env.cues(params, state))))
    assert np.all(np.asarray(state.cue_noise) == 0.0)

    def one(carry, k):
        obs, state = carry
        obs2, state2, _, _, _, info = env.step_env(k, state, jnp.array([0.2, 0.6]),
                                                   params)
        return (obs2, state2), (obs2, env.observe(params, info["cues_si"]),
                                state2.cue_noise)

    _, (got, clean, noise) = jax.lax.scan(
        one, (obs, state), jax.random.split(jax.random.PRNGKey(3), 100))
    assert np.array_equal(np.asarray(got), np.asarray(clean))
    assert np.all(np.asarray(noise) == 0.0)


@pytest.mark.parametrize(("field", "value", "needle"), [
    ("cue_noise_std", -np.ones(12), "EnvParams.cue_noise_std"),
    ("cue_noise_std", np.ones(3), "EnvParams.cue_noise_std"),
    ("cue_noise_corr_time_s", -1.0, "EnvParams.cue_noise_corr_time_s"),
])
def test_bad_noise_is_refused(field, value, needle):
    with pytest.raises(ValueError, match=needle):
        gj.make_env_params(**{field: value})
