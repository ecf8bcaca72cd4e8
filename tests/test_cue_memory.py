"""glider_jax.memory.CueMemory: past observations and the last action appended.

Invariants: the memory holds exactly the inner env's earlier observations
(newest first) and the clipped last action; a reset repeats the first
observation; the auto-reset's info holds the pre-reset views; with no memory the
wrapper is the inner env; a masked cue reaches no frame; the critic view is the
inner critic's followed by the same memory; bad arguments are refused.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from glider_jax import NUM_CUES, SoaringEnv
from glider_jax.env import cue_mask_from_names
from glider_jax.memory import CueMemory

INNER = SoaringEnv()
PARAMS = INNER.default_params.replace(
    cue_mask=jnp.asarray(cue_mask_from_names(["tau", "V_w"]))).validate()


def _roll(env, actions, key=None, params=PARAMS):
    """obs (T + 1, dim) and info of step_env over actions (T, 2), jitted."""
    key = jax.random.PRNGKey(3) if key is None else key
    def run(key):
        obs0, state = env.reset(key, params)

        def body(state, a):
            obs, state, *_, info = env.step_env(None, state, a, params)
            return state, (obs, info["cues"])

        _, (obs, cues) = jax.lax.scan(body, state, actions)
        return jnp.concatenate([obs0[None], obs]), cues
    return jax.jit(run)(key)


ACTIONS = jnp.stack([jnp.sin(0.3 * jnp.arange(12.0)),
                     1.5 * jnp.cos(0.2 * jnp.arange(12.0))], axis=1)


def test_memory_holds_past_frames_and_last_action():
    env = CueMemory(INNER, frames=2, last_action=True)
    obs, _ = _roll(env, ACTIONS)
    inner_obs, _ = _roll(INNER, ACTIONS)
    n = NUM_CUES
    assert obs.shape == (13, 3 * n + 2)
    np.testing.assert_array_equal(obs[:, :n], inner_obs)
    np.testing.assert_array_equal(obs[1:, n:2 * n], inner_obs[:-1])
    np.testing.assert_array_equal(obs[2:, 2 * n:3 * n], inner_obs[:-2])
    # at the reset the past frames repeat the first observation, no action yet
    np.testing.assert_array_equal(obs[0, n:2 * n], inner_obs[0])
    np.testing.assert_array_equal(obs[1, 2 * n:3 * n], inner_obs[0])
    np.testing.assert_array_equal(obs[0, 3 * n:], [0.0, 0.0])
    np.testing.assert_allclose(obs[1:, 3 * n:], np.clip(ACTIONS, -1, 1))


# two compiled rollouts, about 14 s of the default suite
@pytest.mark.slow
def test_no_memory_is_the_inner_env():
    obs, _ = _roll(CueMemory(INNER, frames=0, last_action=False), ACTIONS)
    np.testing.assert_array_equal(obs, _roll(INNER, ACTIONS)[0])


def test_masked_cues_reach_no_frame():
    """Every frame of a tau + V_w glider holds cue_fixed (0) at the ten masked
    cues; only tau, V_w and the actions vary."""
    obs, _ = _roll(CueMemory(INNER, frames=3), ACTIONS)
    frames = np.asarray(obs[:, :4 * NUM_CUES]).reshape(13, 4, NUM_CUES)
    masked = np.asarray(PARAMS.cue_mask) == 0
    assert np.all(frames[..., masked] == 0.0)
    assert np.all(np.std(frames[..., ~masked], axis=0) > 0)


def test_spaces_bound_the_memory():
    env = CueMemory(INNER, frames=1, last_action=True)
    obs_box, inner_box = env.observation_space(PARAMS), INNER.observation_space(PARAMS)
    assert obs_box.shape == (2 * NUM_CUES + 2,)
    np.testing.assert_array_equal(obs_box.low[NUM_CUES:2 * NUM_CUES], inner_box.low)
    np.testing.assert_array_equal(obs_box.high[-2:], [1.0, 1.0])
    critic = env.critic_observation_space(PARAMS)
    inner_critic = INNER.critic_observation_space(PARAMS)
    assert critic.shape == (inner_critic.shape[0] + NUM_CUES + 2,)
    obs, state = env.reset(jax.random.PRNGKey(0), PARAMS)
    view = env.critic_observation(PARAMS, state)
    np.testing.assert_array_equal(view[:inner_critic.shape[0]],
                                  INNER.critic_observation(PARAMS, state.env))
    np.testing.assert_array_equal(view[inner_critic.shape[0]:], obs[NUM_CUES:])


def test_auto_reset_reports_the_pre_reset_views():
    """A step that ends the episode returns the reset's observation (fresh
    memory) and puts step_env's observation and critic view in info."""
    env = CueMemory(INNER, frames=1, last_action=True)
    params = PARAMS.replace(episode_steps=3).validate()
    key = jax.random.PRNGKey(5)
    _, state = env.reset(key, params)
    step = jax.jit(env.step)
    raw = jax.jit(env.step_env)
    for i in range(3):
        k = jax.random.fold_in(key, i)
        raw_obs, raw_state, *_ = raw(jax.random.split(k)[0], state, ACTIONS[i],
                                     params)
        obs, state, _, _, truncated, info = step(k, state, ACTIONS[i], params)
    assert bool(truncated)
    np.testing.assert_array_equal(info["final_observation"], raw_obs)
    # the same view, computed in another compiled program (float rounding)
    np.testing.assert_allclose(info["final_critic_observation"],
                               env.critic_observation(params, raw_state),
                               rtol=1e-5, atol=1e-6)
    np.testing.assert_array_equal(obs[-2:], [0.0, 0.0])  # a new episode
    np.testing.assert_array_equal(obs[:NUM_CUES], obs[NUM_CUES:2 * NUM_CUES])
    assert int(state.env.step) == 0


@pytest.mark.parametrize("kwargs, field", [({"frames": -1}, "frames"),
                                           ({"frames": 99}, "frames"),
                                           ({"frames": 1.0}, "frames"),
                                           ({"last_action": 1}, "last_action")])
def test_bad_arguments_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=f"CueMemory {field} = "):
        CueMemory(INNER, **kwargs)


def test_equal_wrappers_hash_alike():
    """Compiled-rollout caches key on the env: equal settings, one entry."""
    assert CueMemory(INNER, 1) == CueMemory(SoaringEnv(), 1)
    assert hash(CueMemory(INNER, 1)) == hash(CueMemory(SoaringEnv(), 1))
    assert CueMemory(INNER, 1) != CueMemory(INNER, 2)
    assert CueMemory(INNER, 1, True) != CueMemory(INNER, 1, False)


def test_study_spec_memory_field():
    """StudySpec.memory_frames: range-checked with the field named; a spec saved
    before the field (schema 1) reads as memoryless (0) through the run folder's
    migration, so older runs still load; the
    flight env of a spec has the spec's memory."""
    from sweeps.recipe import flight_env
    from sweeps.spec import PRESETS, StudySpec
    from sweeps.storage.schema import migrate_spec

    spec = PRESETS["tiny"]
    with pytest.raises(ValueError, match="memory_frames = 17 is out of range"):
        StudySpec(**{**spec.__dict__, "memory_frames": 17})
    old = spec.to_dict()
    del old["memory_frames"]
    with pytest.raises(ValueError, match="'memory_frames' is missing"):
        StudySpec.from_dict(old)  # today's specs are whole
    legacy = StudySpec.from_dict(migrate_spec(old, version=1))
    assert legacy.memory_frames == 0
    assert flight_env(legacy) == SoaringEnv()
    env = flight_env(spec)
    assert env == CueMemory(SoaringEnv(), frames=spec.memory_frames,
                            last_action=False)
    assert env.observation_space(env.default_params).shape == (
        (1 + spec.memory_frames) * NUM_CUES,)
