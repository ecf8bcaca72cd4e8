"""SoaringEnv's gymnax-1.0 contract: shapes, spaces, reward, auto-reset, tracing.

The reward is recomputed here from the states (g h + V_a^2 / 2 with V_a from eq. 5
and an own rotation matrix), not read back from the environment.
"""

from __future__ import annotations

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import glider_jax
from glider_jax import EnvParams, SoaringEnv

KEY = jax.random.PRNGKey(0)


@pytest.fixture(scope="module")
def env():
    return SoaringEnv()


@pytest.fixture(scope="module")
def jit_step(env):
    return jax.jit(env.step)


@pytest.fixture(scope="module")
def counted_step(env):
    """jit(step_env) that records each trace; batched actions (n, 2) are vmapped.

    Shared by the tests below (float32, one glider), so that they compile it once;
    returns (step(state, action, params), list of traces). chex.assert_max_traces
    raises at a third trace: one per action shape the module uses, (2,) and (4, 2).
    """
    traces = []

    def counted(state, action, params):
        traces.append(action.shape)
        if action.ndim == 1:
            return env.step_env(KEY, state, action, params)
        return jax.vmap(env.step_env, in_axes=(None, 0, 0, None))(
            KEY, state, action, params)

    return jax.jit(chex.assert_max_traces(counted, n=2)), traces


def test_reset_shapes_and_spaces(env):
    params = env.default_params
    obs, state = env.reset(KEY, params)
    assert obs.shape == (glider_jax.NUM_CUES,) == (12,)
    assert env.observation_space(params).shape == (12,)
    assert env.action_space(params).shape == (2,) and env.num_actions == 2
    assert bool(env.observation_space(params).contains(obs))
    assert int(state.step) == 0
    assert state.integral.shape == (2,)
    np.testing.assert_allclose(np.asarray(state.flight.pos_ned), [-50, -50, -100])
    np.testing.assert_allclose(np.asarray(state.flight.euler), 0.0)
    action = env.action_space(params).sample(KEY)
    assert action.shape == (2,) and bool(env.action_space(params).contains(action))


def test_step_outputs(env, jit_step):
    params = env.default_params
    _, state = env.reset(KEY, params)
    obs, state2, reward, terminated, truncated, info = jit_step(
        KEY, state, jnp.array([0.3, 0.2]), params)
    assert obs.shape == (12,) and reward.shape == () and terminated.shape == ()
    assert terminated.dtype == jnp.bool_ and truncated.dtype == jnp.bool_
    assert int(state2.step) == 1
    assert not bool(terminated) and not bool(truncated)
    for name in ("final_observation", "terminated", "truncated", "cues", "cues_si",
                 "altitude", "airspeed", "pos_ned"):
        assert name in info, name
    np.testing.assert_array_equal(np.asarray(info["final_observation"]),
                                  np.asarray(obs))
    assert bool(info["terminated"]) == bool(terminated)
    assert bool(info["truncated"]) == bool(truncated)
    assert bool(env.observation_space(params).contains(obs))


def _specific_energy(flight, ref, g) -> float:
    """g h + V_a^2 / 2 from the state, V_a against the paper's updraft (float64)."""
    f = jax.tree.map(lambda a: np.asarray(a, np.float64), flight)
    v_air = ref.air_velocity_body(f.pos_ned, f.vel_body, f.euler)
    return g * float(-f.pos_ned[2]) + 0.5 * float(np.sum(v_air ** 2))


def test_reward_is_specific_energy_gain(env, ref, counted_step):
    """Reward = g dh + d(V_a^2)/2 (eq. 12), computed here from the two states.

    float32: the energies are ~1 kJ/kg, so agreement to ~1e-4 J/kg is the
    precision; a reward on the ground speed would be off by ~1 J/kg here.
    """
    step, _ = counted_step
    params = env.default_params
    _, state = env.reset(KEY, params)
    g = params.airframe.gravity
    for action in ([0.0, 0.5], [0.7, 0.7], [-1.0, -0.3]):
        _, new, reward, *_ = step(state, jnp.array(action), params)
        expected = (_specific_energy(new.flight, ref, g)
                    - _specific_energy(state.flight, ref, g))
        assert float(reward) == pytest.approx(expected, abs=5e-3)
        state = new


def test_obs_dtype_follows_the_default_float(env):
    """float32 by default (the RL setting)."""
    obs, state = env.reset(KEY, env.default_params)
    assert obs.dtype == jnp.float32 and state.flight.pos_ned.dtype == jnp.float32


def test_auto_reset_on_truncation(env, jit_step):
    """At the 100th step: truncated, not terminated; state and obs are reset."""
    params = env.default_params
    obs0, state0 = env.reset(KEY, params)
    _, state = env.reset(KEY, params)
    state = state.replace(step=jnp.asarray(params.episode_steps - 1, jnp.int32))
    obs, new, _, terminated, truncated, info = jit_step(
        KEY, state, jnp.zeros(2), params)
    assert bool(truncated) and not bool(terminated)
    assert int(new.step) == 0
    np.testing.assert_allclose(np.asarray(obs), np.asarray(obs0), rtol=1e-6)
    np.testing.assert_allclose(np.asarray(new.flight.pos_ned),
                               np.asarray(state0.flight.pos_ned))
    # final_observation keeps the observation reached before the reset.
    assert not np.allclose(np.asarray(info["final_observation"]), np.asarray(obs0))


def test_step_env_does_not_reset(env, counted_step):
    step, _ = counted_step
    params = env.default_params
    _, state = env.reset(KEY, params)
    state = state.replace(step=jnp.asarray(params.episode_steps - 1, jnp.int32))
    _, new, _, _, truncated, _ = step(state, jnp.zeros(2), params)
    assert bool(truncated) and int(new.step) == params.episode_steps


def test_action_is_clipped(env, counted_step):
    """Actions beyond [-1, 1] act as +-1 (the setpoints are bounded)."""
    step, _ = counted_step
    params = env.default_params
    _, state = env.reset(KEY, params)
    out_big = step(state, jnp.array([5.0, -7.0]), params)
    out_one = step(state, jnp.array([1.0, -1.0]), params)
    np.testing.assert_array_equal(np.asarray(out_big[0]), np.asarray(out_one[0]))
    np.testing.assert_allclose(np.asarray(out_one[5]["setpoints"]),
                               [params.pitch_limit, -params.roll_limit], rtol=1e-6)


class TestTracing:
    """The step is traced once per input shape, not once per value."""

    def test_new_values_do_not_retrace(self, env, counted_step):
        step, traces = counted_step
        variants = [
            EnvParams(),
            EnvParams(start_x=30.0, start_y=-10.0, start_heading=1.0),
            EnvParams(cue_mask=glider_jax.cue_mask_from_names(["tau", "V_w"]),
                      cue_fixed=np.full(12, 0.5)),
            EnvParams(updraft=glider_jax.GaussianUpdraft(w0=3.0, x_c=10.0)),
            glider_jax.make_env_params(roll_limit_deg=45.0, start_altitude=300.0),
        ]
        for i, params in enumerate(variants):
            _, state = env.reset(jax.random.PRNGKey(i), params)
            out = step(state, jnp.array([0.1 * i, -0.2]), params)
            out = step(out[1], jnp.array([-0.3, 0.1 * i]), params)
            jax.block_until_ready(out)
        assert traces.count((2,)) == 1

    def test_new_batch_shape_traces_once_more(self, env, counted_step):
        step, traces = counted_step
        params = EnvParams()
        _, state = env.reset(KEY, params)
        step(state, jnp.array([0.5, 0.5]), params)  # the unbatched shape
        before = len(traces)
        state = jax.tree.map(lambda a: jnp.broadcast_to(a, (4, *a.shape)), state)
        for i in range(3):
            actions = jax.random.uniform(jax.random.PRNGKey(i), (4, 2),
                                         minval=-1, maxval=1)
            out = step(state, actions, params)
            assert out[2].shape == (4,)
        assert len(traces) == before + 1
        assert traces.count((4, 2)) == 1
