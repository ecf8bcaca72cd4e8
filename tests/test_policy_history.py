"""History belongs to the policy: a TD3 learner that keeps its own window of
past frames (TD3Config.history_frames, rebuilt by the replay at sampling)
trains bit for bit like a memoryless learner on glider_jax.CueMemory's frame
stacking around the same env (the reference: the env-side window the study
used before), and the policy it learns flies in CueMemory unchanged."""

from __future__ import annotations

import chex
import jax
import numpy as np
import pytest

import agents
import glider_jax as gj

FRAMES = 2
ENV = gj.SoaringEnv()
PARAMS = gj.make_env_params(start_x=-50.0, start_y=-50.0,
                            cue_mask=gj.cue_mask_from_names(["tau", "V_w"]),
                            start_heading_spread_deg=180.0)
#: 300 steps: a 100-step episode truncates (a final in the replay) and a
#: replay of 250 steps wraps.
BASE = dict(total_steps=300, log_interval=100, learning_starts=100,
            batch_size=32, buffer_size=250, actor_hidden=(16, 16),
            critic_hidden=(16, 16), critic="privileged", reward_scale=0.01)


@pytest.fixture(scope="module")
def both():
    """(policy-side window on SoaringEnv, memoryless on CueMemory(SoaringEnv))."""
    key = jax.random.PRNGKey(5)
    own = agents.TD3Config(**BASE, history_frames=FRAMES)
    wrapped = agents.TD3Config(**BASE)
    memory_env = gj.CueMemory(ENV, frames=FRAMES, last_action=False)
    a = jax.jit(agents.make_train(own, ENV, PARAMS))(key)
    b = jax.jit(agents.make_train(wrapped, memory_env, PARAMS))(key)
    return a, b, memory_env


def test_policy_window_trains_bit_for_bit_like_cue_memory(both):
    (sa, ma), (sb, mb), _ = both
    assert int(sa.buffer.finals) >= 1 and int(sa.buffer.lost_finals) == 0
    for name in ("actor", "actor_target", "critic", "critic_target", "actor_opt",
                 "critic_opt", "key", "step", "episode_return", "scaling",
                 "critic_scaling"):
        chex.assert_trees_all_equal(getattr(sa, name), getattr(sb, name),
                                    custom_message=name)
    chex.assert_trees_all_equal(ma, mb)
    # the window the policy acts on is CueMemory's observation
    np.testing.assert_array_equal(sa.acting_obs, sb.obs)
    # the replay holds one step's observation a slot, not the window
    assert sa.buffer.obs.shape[-1] == ENV.observation_space(PARAMS).shape[0]


def test_the_learned_policy_flies_in_cue_memory(both):
    (sa, _), (sb, _), memory_env = both
    key = jax.random.PRNGKey(9)
    got = [agents.evaluate(agents.policy_of(s), memory_env, PARAMS, key,
                           episodes=2) for s in (sa, sb)]
    np.testing.assert_array_equal(np.asarray(got[0]), np.asarray(got[1]))
    assert np.all(np.isfinite(np.asarray(got[0])))
