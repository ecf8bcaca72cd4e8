"""Small configs and toy environments shared by the TD3 tests."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct
from pendulum_env import Box, PendulumEnv

import agents

ENV = PendulumEnv()
PARAMS = ENV.default_params


def tiny_config(**kw) -> agents.TD3Config:
    """A config small enough to compile and run in a few seconds."""
    base = dict(total_steps=400, learning_starts=100, log_interval=100,
                batch_size=32, buffer_size=500, actor_hidden=(16, 16),
                critic_hidden=(16, 16))
    base.update(kw)
    return agents.TD3Config(**base)


def assert_trees_equal(a, b) -> None:
    """Bitwise equality of two pytrees of arrays."""
    la, lb = jax.tree.leaves(a), jax.tree.leaves(b)
    assert jax.tree.structure(a) == jax.tree.structure(b)
    for x, y in zip(la, lb, strict=True):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


@struct.dataclass
class CountParams:
    """Episode terminates after n steps (terminated, not truncated)."""

    n: jax.Array = struct.field(default_factory=lambda: jnp.asarray(5))


@struct.dataclass
class CountState:
    t: jax.Array


class CountEnv:
    """Reward 1 + action per step, obs (12,) = t, terminates when t reaches n."""

    default_params = CountParams()

    def observation_space(self, params):
        return Box(-jnp.inf, jnp.inf, (12,))

    def action_space(self, params):
        return Box(-1.0, 1.0, (2,))

    def reset(self, key, params):
        s = CountState(jnp.zeros((), jnp.int32))
        return jnp.zeros((12,), jnp.float32), s

    def step_env(self, key, state, action, params):
        s = CountState(state.t + 1)
        obs = jnp.full((12,), s.t, jnp.float32)
        reward = 1.0 + 0.0 * action[0]
        term = s.t >= params.n
        return obs, s, reward, term, jnp.zeros((), bool), {"final_observation": obs}

    def step(self, key, state, action, params):
        obs, s, r, term, trunc, info = self.step_env(key, state, action, params)
        obs0, s0 = self.reset(key, params)
        done = term | trunc
        s = jax.tree.map(lambda a, b: jnp.where(done, a, b), s0, s)
        return jnp.where(done, obs0, obs), s, r, term, trunc, info
