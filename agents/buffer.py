"""A replay buffer of preallocated arrays (one per agent, ring order)."""

from __future__ import annotations

from typing import NamedTuple

import chex
import jax
import jax.numpy as jnp
from flax import struct


class Transition(NamedTuple):
    """Transitions (o, a, r, o', terminated), one or a batch (Brax's Transition).

    obs, next_obs: (..., obs_dim); action: (..., action_dim) normalised to
    [-1, 1]; reward: (...,) times reward_scale; terminated: (...,) bool;
    critic_obs, next_critic_obs: (..., critic_obs_dim), the critic's
    observations of o and o', only for a privileged critic (None otherwise, so a
    symmetric agent's buffer holds and costs nothing more).
    """

    obs: jax.Array
    action: jax.Array
    reward: jax.Array
    next_obs: jax.Array
    terminated: jax.Array
    critic_obs: jax.Array | None = None
    next_critic_obs: jax.Array | None = None


@struct.dataclass
class ReplayBuffer:
    """``capacity`` transitions in ring order: ``rows`` a Transition whose
    arrays lead with capacity; ptr: the next write index; size: filled rows."""

    rows: Transition
    ptr: jax.Array
    size: jax.Array

    @property
    def capacity(self) -> int:
        return self.rows.reward.shape[0]


def buffer_init(capacity: int, obs_dim: int, action_dim: int,
                dtype: jnp.dtype = jnp.float32,
                critic_obs_dim: int | None = None) -> ReplayBuffer:
    """An empty buffer of `capacity` transitions (with critic observations of
    critic_obs_dim when that is given)."""
    critic = (None if critic_obs_dim is None
              else jnp.zeros((capacity, critic_obs_dim), dtype))
    rows = Transition(
        obs=jnp.zeros((capacity, obs_dim), dtype),
        action=jnp.zeros((capacity, action_dim), dtype),
        reward=jnp.zeros((capacity,), dtype),
        next_obs=jnp.zeros((capacity, obs_dim), dtype),
        terminated=jnp.zeros((capacity,), bool),
        critic_obs=critic,
        next_critic_obs=None if critic is None else jnp.zeros_like(critic))
    return ReplayBuffer(rows=rows, ptr=jnp.zeros((), jnp.int32),
                        size=jnp.zeros((), jnp.int32))


def buffer_add(buf: ReplayBuffer, obs: jax.Array, action: jax.Array,
               reward: jax.Array, next_obs: jax.Array,
               terminated: jax.Array, critic_obs: jax.Array | None = None,
               next_critic_obs: jax.Array | None = None) -> ReplayBuffer:
    """Write one transition at `ptr` (overwriting the oldest when full).

    critic_obs and next_critic_obs are required exactly when the buffer holds
    critic observations."""
    holds_critic = buf.rows.critic_obs is not None
    if holds_critic and (critic_obs is None or next_critic_obs is None):
        raise ValueError("buffer_add: this buffer holds critic observations; "
                         "pass critic_obs and next_critic_obs")
    if not holds_critic and (critic_obs is not None or next_critic_obs is not None):
        raise ValueError("buffer_add: this buffer holds no critic observations")
    row = Transition(obs, action, reward, next_obs, terminated, critic_obs,
                     next_critic_obs)
    chex.assert_trees_all_equal_shapes(
        row, jax.tree.map(lambda col: col[0], buf.rows),
        custom_message="buffer_add: one transition, shaped as the buffer's rows")
    i = buf.ptr
    rows = jax.tree.map(lambda col, x: col.at[i].set(x.astype(col.dtype)),
                        buf.rows, row)
    return buf.replace(rows=rows, ptr=(i + 1) % buf.capacity,
                       size=jnp.minimum(buf.size + 1, buf.capacity))


def buffer_sample(buf: ReplayBuffer, key: jax.Array, batch_size: int
                  ) -> Transition:
    """`batch_size` transitions drawn uniformly (with replacement) from the filled
    part of the buffer."""
    idx = jax.random.randint(key, (batch_size,), 0, jnp.maximum(buf.size, 1))
    return buffer_gather(buf, idx)


def buffer_gather(buf: ReplayBuffer, idx: jax.Array) -> Transition:
    """The transitions at indices `idx` (any shape), with critic_obs and
    next_critic_obs when the buffer holds them (else None)."""
    return jax.tree.map(lambda col: col[idx], buf.rows)


def buffer_nbytes(capacity: int, obs_dim: int, action_dim: int,
                  dtype: jnp.dtype = jnp.float32,
                  critic_obs_dim: int | None = None) -> int:
    """Bytes of one agent's buffer, computed from the array shapes (no allocation)."""
    shapes = jax.eval_shape(lambda: buffer_init(capacity, obs_dim, action_dim, dtype,
                                                critic_obs_dim))
    return sum(x.size * x.dtype.itemsize for x in jax.tree.leaves(shapes))
