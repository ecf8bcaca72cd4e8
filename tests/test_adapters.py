"""The optional adapters: gymnasium (single and vector env, registration, the
env checker) and gymnax (base class, spaces, a gymnax wrapper vmapped and jitted)
against SoaringEnv's own step."""

from __future__ import annotations

import gymnasium
import gymnax
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from glider_jax import SoaringEnv, make_env_params
from glider_jax.gym import ENV_ID, GliderSoaringEnv, GliderSoaringVectorEnv
from glider_jax.gymnax import GymnaxSoaringEnv

CORE = SoaringEnv()
STEP_ENV = jax.jit(CORE.step_env)


def test_gymnasium_env_checker_passes():
    from gymnasium.utils.env_checker import check_env

    check_env(GliderSoaringEnv(start_x=50.0, start_y=50.0), skip_render_check=True)


def test_registered_id_makes_the_env_with_overrides():
    env = gymnasium.make(ENV_ID, start_x=-50.0, start_y=50.0, cue_names=["tau", "V_w"])
    obs, _ = env.reset(seed=3)
    inner = env.unwrapped
    assert obs.shape == (12,) and obs.dtype == np.float32
    assert float(inner.params.start_x) == -50.0
    np.testing.assert_array_equal(np.asarray(inner.params.cue_mask)[[10, 11]], [1, 1])
    assert float(np.asarray(inner.params.cue_mask).sum()) == 2.0


def test_gymnasium_step_is_soaring_env_step():
    """The adapter's step equals SoaringEnv.step_env from the same state (float32
    both; the adapter only converts to NumPy)."""
    env = GliderSoaringEnv(start_x=50.0, start_y=-50.0)
    env.reset(seed=0)
    for action in ([0.3, 0.5], [-0.2, 0.9], [0.0, -0.4]):
        state = env._state
        ref = STEP_ENV(jax.random.PRNGKey(0), state, jnp.asarray(action, jnp.float32),
                       env.params)
        obs, reward, term, trunc, info = env.step(np.asarray(action, np.float32))
        np.testing.assert_array_equal(obs, np.asarray(ref[0]))
        assert reward == float(ref[2]) and term == bool(ref[3])
        assert trunc == bool(ref[4]) and info["altitude"] == np.asarray(
            ref[5]["altitude"])


def test_vector_env_auto_resets_in_the_same_step():
    """Four gliders to the 100 s limit: the 100th step truncates all, returns the
    reset observations and keeps the last ones in info['final_obs']."""
    env = GliderSoaringVectorEnv(4, start_x=50.0, start_y=50.0)
    obs0, _ = env.reset(seed=1)
    assert obs0.shape == (4, 12) and env.observation_space.contains(obs0)
    actions = np.tile(np.array([0.6, 0.75], np.float32), (4, 1))
    for _ in range(int(env.params.episode_steps) - 1):
        obs, reward, term, trunc, info = env.step(actions)
        assert not info["_final_obs"].any()
    last = obs
    obs, reward, term, trunc, info = env.step(actions)
    assert trunc.all() and not term.any() and info["_final_obs"].all()
    np.testing.assert_allclose(obs, obs0, rtol=1e-6)  # the fixed start again
    assert not np.allclose(info["final_obs"], last)  # one step further
    assert reward.shape == (4,)


@pytest.mark.slow  # default suite under 10 min on 2 cores
def test_gymnax_wrapper_vmapped_jitted_equals_own_step():
    """gymnax's LogWrapper around GymnaxSoaringEnv, vmapped over 3 gliders and
    jitted, steps as SoaringEnv.step does (auto-reset included)."""
    from gymnax.wrappers import LogWrapper

    env = LogWrapper(GymnaxSoaringEnv())
    params = make_env_params(start_x=-50.0, start_y=-50.0, episode_steps=4)
    keys = jax.random.split(jax.random.PRNGKey(2), 3)
    reset = jax.jit(jax.vmap(env.reset, in_axes=(0, None)))
    step = jax.jit(jax.vmap(env.step, in_axes=(0, 0, 0, None)))
    own_step = jax.jit(jax.vmap(CORE.step, in_axes=(0, 0, 0, None)))
    obs, state = reset(keys, params)
    own_obs, own_state = jax.vmap(CORE.reset, in_axes=(0, None))(keys, params)
    np.testing.assert_array_equal(obs, own_obs)
    rng = np.random.default_rng(0)
    for i in range(6):  # crosses the 4-step limit: one auto-reset
        a = jnp.asarray(rng.uniform(-1, 1, (3, 2)), jnp.float32)
        k = jax.random.split(jax.random.PRNGKey(10 + i), 3)
        obs, state, r, term, trunc, info = step(k, state, a, params)
        own = own_step(k, own_state, a, params)
        own_obs, own_state = own[0], own[1]
        np.testing.assert_allclose(obs, own_obs, rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(r, own[2], rtol=1e-6, atol=1e-6)
        np.testing.assert_array_equal(term, own[3])
        np.testing.assert_array_equal(trunc, own[4])
    assert isinstance(GymnaxSoaringEnv().observation_space(params),
                      gymnax.environments.spaces.Box)
    assert float(state.returned_episode_lengths[0]) == 4.0
