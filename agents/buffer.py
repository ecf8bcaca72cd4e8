"""A replay buffer of preallocated arrays (one per agent, ring order)."""

from __future__ import annotations

from typing import NamedTuple

import chex
import jax
import jax.numpy as jnp
from flax import struct


@struct.dataclass
class ReplayBuffer:
    """Transitions (o, a, r, o', terminated) in arrays of leading size `capacity`.

    obs, next_obs: (capacity, obs_dim); action: (capacity, action_dim) normalised
    to [-1, 1]; reward: (capacity,) already multiplied by reward_scale;
    terminated: (capacity,) bool; ptr: next write index; size: filled entries.
    critic_obs, next_critic_obs: (capacity, critic_obs_dim), the critic's
    observations of o and o', only for a privileged critic (None otherwise, so a
    symmetric agent's buffer holds and costs nothing more).
    """

    obs: jax.Array
    action: jax.Array
    reward: jax.Array
    next_obs: jax.Array
    terminated: jax.Array
    ptr: jax.Array
    size: jax.Array
    critic_obs: jax.Array | None = None
    next_critic_obs: jax.Array | None = None


class Transition(NamedTuple):
    """Transitions (o, a, r, o', terminated), one or a batch (Brax's Transition).

    obs, next_obs: (..., obs_dim); action: (..., action_dim) normalised to
    [-1, 1]; reward: (...,) times reward_scale; terminated: (...,) bool;
    critic_obs, next_critic_obs: (..., critic_obs_dim) for a privileged critic,
    else None.
    """

    obs: jax.Array
    action: jax.Array
    reward: jax.Array
    next_obs: jax.Array
    terminated: jax.Array
    critic_obs: jax.Array | None = None
    next_critic_obs: jax.Array | None = None


def buffer_init(capacity: int, obs_dim: int, action_dim: int,
                dtype: jnp.dtype = jnp.float32,
                critic_obs_dim: int | None = None) -> ReplayBuffer:
    """An empty buffer of `capacity` transitions (with critic observations of
    critic_obs_dim when that is given)."""
    critic = (None if critic_obs_dim is None
              else jnp.zeros((capacity, critic_obs_dim), dtype))
    return ReplayBuffer(
        obs=jnp.zeros((capacity, obs_dim), dtype),
        action=jnp.zeros((capacity, action_dim), dtype),
        reward=jnp.zeros((capacity,), dtype),
        next_obs=jnp.zeros((capacity, obs_dim), dtype),
        terminated=jnp.zeros((capacity,), bool),
        ptr=jnp.zeros((), jnp.int32),
        size=jnp.zeros((), jnp.int32),
        critic_obs=critic,
        next_critic_obs=None if critic is None else jnp.zeros_like(critic),
    )


def buffer_add(buf: ReplayBuffer, obs: jax.Array, action: jax.Array,
               reward: jax.Array, next_obs: jax.Array,
               terminated: jax.Array, critic_obs: jax.Array | None = None,
               next_critic_obs: jax.Array | None = None) -> ReplayBuffer:
    """Write one transition at `ptr` (overwriting the oldest when full).

    critic_obs and next_critic_obs are required exactly when the buffer holds
    critic observations."""
    i = buf.ptr
    capacity = buf.reward.shape[0]
    msg = "buffer_add: one transition, shaped as the buffer's rows"
    chex.assert_shape([obs, next_obs], buf.obs.shape[1:], custom_message=msg)
    chex.assert_shape(action, buf.action.shape[1:], custom_message=msg)
    chex.assert_rank([reward, terminated], 0, custom_message=msg)
    extra = {}
    if buf.critic_obs is not None:
        if critic_obs is None or next_critic_obs is None:
            raise ValueError("buffer_add: this buffer holds critic observations; "
                             "pass critic_obs and next_critic_obs")
        chex.assert_shape([critic_obs, next_critic_obs], buf.critic_obs.shape[1:],
                          custom_message=msg)
        dt = buf.critic_obs.dtype
        extra = {"critic_obs": buf.critic_obs.at[i].set(critic_obs.astype(dt)),
                 "next_critic_obs": buf.next_critic_obs.at[i].set(
                     next_critic_obs.astype(dt))}
    elif critic_obs is not None or next_critic_obs is not None:
        raise ValueError("buffer_add: this buffer holds no critic observations")
    return buf.replace(
        obs=buf.obs.at[i].set(obs.astype(buf.obs.dtype)),
        action=buf.action.at[i].set(action.astype(buf.action.dtype)),
        reward=buf.reward.at[i].set(reward.astype(buf.reward.dtype)),
        next_obs=buf.next_obs.at[i].set(next_obs.astype(buf.obs.dtype)),
        terminated=buf.terminated.at[i].set(terminated),
        ptr=(i + 1) % capacity,
        size=jnp.minimum(buf.size + 1, capacity),
        **extra,
    )


def buffer_sample(buf: ReplayBuffer, key: jax.Array, batch_size: int
                  ) -> Transition:
    """`batch_size` transitions drawn uniformly (with replacement) from the filled
    part of the buffer."""
    idx = jax.random.randint(key, (batch_size,), 0, jnp.maximum(buf.size, 1))
    return buffer_gather(buf, idx)


def buffer_gather(buf: ReplayBuffer, idx: jax.Array) -> Transition:
    """The transitions at indices `idx` (any shape), with critic_obs and
    next_critic_obs when the buffer holds them (else None)."""
    critic = buf.critic_obs is not None
    return Transition(
        obs=buf.obs[idx], action=buf.action[idx], reward=buf.reward[idx],
        next_obs=buf.next_obs[idx], terminated=buf.terminated[idx],
        critic_obs=buf.critic_obs[idx] if critic else None,
        next_critic_obs=buf.next_critic_obs[idx] if critic else None)


def buffer_nbytes(capacity: int, obs_dim: int, action_dim: int,
                  dtype: jnp.dtype = jnp.float32,
                  critic_obs_dim: int | None = None) -> int:
    """Bytes of one agent's buffer, computed from the array shapes (no allocation)."""
    shapes = jax.eval_shape(lambda: buffer_init(capacity, obs_dim, action_dim, dtype,
                                                critic_obs_dim))
    return sum(x.size * x.dtype.itemsize for x in jax.tree.leaves(shapes))
