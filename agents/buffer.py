"""A replay buffer of preallocated arrays (one per agent, ring order)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct


@struct.dataclass
class ReplayBuffer:
    """Transitions (o, a, r, o', terminated) in arrays of leading size `capacity`.

    obs, next_obs: (capacity, obs_dim); action: (capacity, action_dim) normalised
    to [-1, 1]; reward: (capacity,) already multiplied by reward_scale;
    terminated: (capacity,) bool; ptr: next write index; size: filled entries.
    """

    obs: jax.Array
    action: jax.Array
    reward: jax.Array
    next_obs: jax.Array
    terminated: jax.Array
    ptr: jax.Array
    size: jax.Array


def buffer_init(capacity: int, obs_dim: int, action_dim: int,
                dtype: jnp.dtype = jnp.float32) -> ReplayBuffer:
    """An empty buffer of `capacity` transitions."""
    return ReplayBuffer(
        obs=jnp.zeros((capacity, obs_dim), dtype),
        action=jnp.zeros((capacity, action_dim), dtype),
        reward=jnp.zeros((capacity,), dtype),
        next_obs=jnp.zeros((capacity, obs_dim), dtype),
        terminated=jnp.zeros((capacity,), bool),
        ptr=jnp.zeros((), jnp.int32),
        size=jnp.zeros((), jnp.int32),
    )


def buffer_add(buf: ReplayBuffer, obs: jax.Array, action: jax.Array,
               reward: jax.Array, next_obs: jax.Array,
               terminated: jax.Array) -> ReplayBuffer:
    """Write one transition at `ptr` (overwriting the oldest when full)."""
    i = buf.ptr
    capacity = buf.reward.shape[0]
    return buf.replace(
        obs=buf.obs.at[i].set(obs.astype(buf.obs.dtype)),
        action=buf.action.at[i].set(action.astype(buf.action.dtype)),
        reward=buf.reward.at[i].set(reward.astype(buf.reward.dtype)),
        next_obs=buf.next_obs.at[i].set(next_obs.astype(buf.obs.dtype)),
        terminated=buf.terminated.at[i].set(terminated),
        ptr=(i + 1) % capacity,
        size=jnp.minimum(buf.size + 1, capacity),
    )


def buffer_sample(buf: ReplayBuffer, key: jax.Array, batch_size: int) -> dict:
    """`batch_size` transitions drawn uniformly (with replacement) from the filled
    part of the buffer."""
    idx = jax.random.randint(key, (batch_size,), 0, jnp.maximum(buf.size, 1))
    return buffer_gather(buf, idx)


def buffer_gather(buf: ReplayBuffer, idx: jax.Array) -> dict:
    """The transitions at indices `idx` (any shape) as a dict of arrays."""
    return {
        "obs": buf.obs[idx],
        "action": buf.action[idx],
        "reward": buf.reward[idx],
        "next_obs": buf.next_obs[idx],
        "terminated": buf.terminated[idx],
    }


def buffer_nbytes(capacity: int, obs_dim: int, action_dim: int,
                  dtype: jnp.dtype = jnp.float32) -> int:
    """Bytes of one agent's buffer, computed from the array shapes (no allocation)."""
    shapes = jax.eval_shape(lambda: buffer_init(capacity, obs_dim, action_dim, dtype))
    return sum(x.size * x.dtype.itemsize for x in jax.tree.leaves(shapes))
