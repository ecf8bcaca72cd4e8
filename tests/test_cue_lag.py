"""EnvParams.cue_lag_s, the sensors' first-order lag: the exact solution of the
lag's ODE (checked against a fine numerical integration), wired into the env's
observation, zero lag bit-identical to the ideal cues, bad values refused."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from glider_jax import NUM_CUES, SoaringEnv, make_env_params
from glider_jax.cues import CUE, scale_cues
from glider_jax.env import sensed_cues

ENV = SoaringEnv()


def _integrate_lag(y0: float, x0: float, x1: float, lag: float, dt: float) -> float:
    """dy/dt = (x(t) - y) / lag, x linear from x0 to x1 over dt: 20,000 RK4 steps."""
    n = 20_000
    h = dt / n
    y = y0

    def f(t, y):
        return (x0 + (x1 - x0) * t / dt - y) / lag

    for i in range(n):
        t = i * h
        k1 = f(t, y)
        k2 = f(t + h / 2, y + h / 2 * k1)
        k3 = f(t + h / 2, y + h / 2 * k2)
        k4 = f(t + h, y + h * k3)
        y += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return y


@pytest.mark.parametrize("lag", [0.3, 1.0, 5.0])
def test_lag_is_the_exact_solution_for_a_cue_linear_over_the_step(lag):
    params = make_env_params(cue_lag_s=np.full(NUM_CUES, lag))
    y0, x0, x1 = 0.4, -1.0, 2.5
    got = sensed_cues(params, jnp.full(NUM_CUES, y0, jnp.float32),
                      jnp.full(NUM_CUES, x0, jnp.float32),
                      jnp.full(NUM_CUES, x1, jnp.float32))
    want = _integrate_lag(y0, x0, x1, lag, params.agent_step_s)
    np.testing.assert_allclose(np.asarray(got), want, rtol=1e-5, atol=1e-6)


def _flight(params, steps=30):
    _, s = ENV.reset(jax.random.PRNGKey(0), params)
    step = jax.jit(ENV.step_env)
    out = []
    for i in range(steps):
        action = jnp.array([0.3, 0.8 * np.sin(0.3 * i)])
        obs, s, _, _, _, info = step(jax.random.PRNGKey(i), s, action, params)
        out.append((np.asarray(obs), np.asarray(info["cues_si"])))
    return out, s


def test_zero_lag_observes_the_cues_bit_for_bit():
    for obs, cues in _flight(make_env_params(start_x=-30.0, start_y=10.0))[0]:
        assert np.array_equal(obs, np.asarray(scale_cues(jnp.asarray(cues))))


def test_the_observation_is_the_lagged_cue_and_the_critic_sees_it_clean():
    """A 2 s lag on V_w only: observed V_w follows the lag's recursion over the
    clean cues (info["cues_si"]), lags behind them, and every other cue and the
    critic observation stay the clean ones."""
    lag = np.zeros(NUM_CUES)
    lag[CUE.V_w] = 2.0
    params = make_env_params(start_x=-30.0, start_y=10.0, cue_lag_s=lag)
    flight, last = _flight(params)
    _, s0 = ENV.reset(jax.random.PRNGKey(0), params)
    sensed = float(ENV.cues(params, s0)[CUE.V_w])
    before = sensed
    a = np.exp(-1.0 / 2.0)
    gaps = []
    for obs, cues in flight:
        after = float(cues[CUE.V_w])
        sensed = after + a * (sensed - before) - 2.0 * (after - before) * (1 - a)
        before = after
        assert obs[CUE.V_w] == pytest.approx(sensed, rel=1e-4, abs=1e-5)
        others = np.arange(NUM_CUES) != CUE.V_w
        clean = np.asarray(scale_cues(jnp.asarray(cues)))
        assert np.array_equal(obs[others], clean[others])
        gaps.append(abs(obs[CUE.V_w] - after))
    assert max(gaps) > 0.05  # the lag shows where V_w changes
    assert not np.isclose(last.cue_sensed[CUE.V_w], cues[CUE.V_w])
    critic = ENV.critic_observation(params, last)
    assert np.array_equal(np.asarray(critic[:NUM_CUES]),
                          np.asarray(scale_cues(ENV.cues(params, last))))


@pytest.mark.parametrize(("value", "needle"), [
    (np.full(NUM_CUES, -1.0), r"EnvParams.cue_lag_s = -1 is outside"),
    (np.zeros(3), r"EnvParams.cue_lag_s"),
])
def test_bad_lag_is_refused(value, needle):
    with pytest.raises(ValueError, match=needle):
        make_env_params(cue_lag_s=value)
