"""Short-term memory for a policy without one: past observations and the last
action appended to the observation (an env wrapper, gymnax 1.x contract).

A feed-forward actor sees only the present: with the wingtip updraft difference
tau alone it cannot tell the near side of a thermal's core from the far side
(tau rises and falls again with the distance from the core). ``CueMemory`` gives
it the observations of the last ``frames`` agent steps (frame stacking, as DQN's
Atari agents have it) and, with ``last_action``, its own previous command (an
efference copy: what the policy itself asked for, not a sensor reading). The
observation becomes ``[obs_t, obs_(t-1), ..., obs_(t-frames), a_(t-1)]``; at a
reset the past frames repeat the first observation and the last action is zero.
Masked cues stay masked: every frame is the inner env's observation, so the
actor still sees only its own cues (and what it did).

The critic observation (``critic_observation``, for a privileged critic) is the
inner env's followed by the same memory, since the memory is part of what
decides the policy's next actions. Pure functions of explicit state; ``step``
auto-resets with ``info["final_observation"]`` and
``info["final_critic_observation"]`` holding the pre-reset views.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
from flax import struct

from glider_jax.env import Box, auto_reset_step

#: Largest number of past frames (a guard against a typo such as 100).
MAX_FRAMES = 16


@struct.dataclass
class MemoryState:
    """The inner env's state, its observations (frames + 1, obs_dim), newest
    (the current one) first, and the last action (action_dim,) in [-1, 1]."""

    env: Any
    recent_obs: jax.Array
    last_action: jax.Array


def _concat_boxes(boxes: list[Box]) -> Box:
    low = jnp.concatenate([jnp.broadcast_to(b.low, b.shape) for b in boxes])
    high = jnp.concatenate([jnp.broadcast_to(b.high, b.shape) for b in boxes])
    return Box(low=low, high=high, shape=low.shape, dtype=low.dtype)


class CueMemory:
    """``inner`` (SoaringEnv, VariedAirEnv or any env of the contract) whose
    observation also holds its last ``frames`` observations and, with
    ``last_action``, the previous action (module docstring)."""

    def __init__(self, inner, frames: int = 1, last_action: bool = True):
        if isinstance(frames, bool) or not isinstance(frames, int) or not (
                0 <= frames <= MAX_FRAMES):
            raise ValueError(f"CueMemory frames = {frames!r} is invalid; allowed: "
                             f"an int in [0, {MAX_FRAMES}]")
        if not isinstance(last_action, bool):
            raise ValueError(f"CueMemory last_action = {last_action!r} is invalid; "
                             "allowed: True or False")
        self.inner, self.frames, self.last_action = inner, frames, last_action
        self.num_actions = inner.num_actions

    def __eq__(self, other: object) -> bool:
        return (type(other) is type(self) and other.inner == self.inner
                and other.frames == self.frames
                and other.last_action == self.last_action)

    def __hash__(self) -> int:
        return hash((type(self), self.inner, self.frames, self.last_action))

    def __repr__(self) -> str:
        return (f"CueMemory({self.inner!r}, frames={self.frames}, "
                f"last_action={self.last_action})")

    @property
    def default_params(self):
        return self.inner.default_params

    def action_space(self, params) -> Box:
        return self.inner.action_space(params)

    def _memory_boxes(self, params) -> list[Box]:
        boxes = [self.inner.observation_space(params)] * self.frames
        return boxes + ([self.inner.action_space(params)] if self.last_action
                        else [])

    def observation_space(self, params) -> Box:
        """The inner observation's bounds, repeated for each past frame, then the
        action space's for the last action."""
        return _concat_boxes([self.inner.observation_space(params)]
                             + self._memory_boxes(params))

    def critic_observation_space(self, params) -> Box:
        return _concat_boxes([self.inner.critic_observation_space(params)]
                             + self._memory_boxes(params))

    def _memory(self, state: MemoryState) -> jax.Array:
        parts = [state.recent_obs[1:].reshape(-1)]
        if self.last_action:
            parts.append(state.last_action.astype(state.recent_obs.dtype))
        return jnp.concatenate(parts)

    def _observe(self, state: MemoryState) -> jax.Array:
        return jnp.concatenate([state.recent_obs[0], self._memory(state)])

    def critic_observation(self, params, state: MemoryState) -> jax.Array:
        critic = self.inner.critic_observation(params, state.env)
        return jnp.concatenate([critic, self._memory(state).astype(critic.dtype)])

    def reset(self, key: jax.Array, params=None):
        """The inner reset; the past frames repeat its observation, the last
        action is zero."""
        params = self.default_params if params is None else params
        obs, env_state = self.inner.reset(key, params)
        n_act = self.action_space(params).shape[0]
        state = MemoryState(
            env=env_state,
            recent_obs=jnp.broadcast_to(obs, (self.frames + 1,) + obs.shape),
            last_action=jnp.zeros((n_act,), obs.dtype))
        return self._observe(state), state

    def step_env(self, key, state: MemoryState, action, params=None):
        """One inner step without auto-reset; the memory shifts by one frame."""
        params = self.default_params if params is None else params
        obs, env_state, reward, terminated, truncated, info = self.inner.step_env(
            key, state.env, action, params)
        recent = jnp.concatenate([obs[None].astype(state.recent_obs.dtype),
                                  state.recent_obs])[: self.frames + 1]
        action = jnp.clip(jnp.asarray(action, state.last_action.dtype), -1.0, 1.0)
        new_state = MemoryState(env=env_state, recent_obs=recent,
                                last_action=action.reshape(state.last_action.shape))
        return self._observe(new_state), new_state, reward, terminated, truncated, info

    def step(self, key, state: MemoryState, action, params=None):
        """One step; at the episode's end a reset (gymnax auto-reset), the
        pre-reset observations in info["final_observation"] and
        info["final_critic_observation"]."""
        params = self.default_params if params is None else params
        return auto_reset_step(self, key, state, action, params)
