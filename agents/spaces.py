"""Observation normalisation and action scaling from an env's Box spaces."""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
from flax import struct


@struct.dataclass
class Scaling:
    """obs_n = (obs - obs_offset) * obs_scale; env action = low + (a + 1) / 2 * span.

    obs_offset, obs_scale: (obs_dim,); act_low, act_high: (action_dim,) in the env's
    action units. The policy works in normalised actions a in [-1, 1].
    """

    obs_offset: jax.Array
    obs_scale: jax.Array
    act_low: jax.Array
    act_high: jax.Array

    def obs(self, obs: jax.Array) -> jax.Array:
        """Normalised observation (..., obs_dim)."""
        return (obs - self.obs_offset) * self.obs_scale

    def action(self, a: jax.Array) -> jax.Array:
        """Env action from a normalised action a in [-1, 1]^action_dim."""
        return self.act_low + (a + 1.0) * 0.5 * (self.act_high - self.act_low)


def _bounds(space: Any, dtype: jnp.dtype) -> tuple[jax.Array, jax.Array]:
    shape = tuple(space.shape)
    low = jnp.broadcast_to(jnp.asarray(space.low, dtype), shape)
    high = jnp.broadcast_to(jnp.asarray(space.high, dtype), shape)
    return low, high


def make_scaling(obs_space: Any, act_space: Any, normalize_obs: bool) -> Scaling:
    """Scaling from the spaces; obs dims with a non-finite or empty range are kept.

    With normalize_obs, each dim with finite low < high maps [low, high] to [-1, 1]
    by (obs - mid) / half_range; the others (and all, without it) pass unchanged.
    """
    return window_scaling(obs_space, act_space, normalize_obs, frames=0,
                          last_action=False)


def window_scaling(obs_space: Any, act_space: Any, normalize_obs: bool, *,
                   frames: int, last_action: bool, head_space: Any = None
                   ) -> Scaling:
    """make_scaling's rule for a window (agents/td3/replay.py): the head
    (head_space, default obs_space; a privileged critic's own observation),
    ``frames`` past observations of obs_space and, with last_action, the last
    normalised action, whose bounds are [-1, 1]."""
    dtype = jnp.result_type(float)
    head_low, head_high = _bounds(obs_space if head_space is None else head_space,
                                  dtype)
    low, high = _bounds(obs_space, dtype)
    lows, highs = [head_low] + [low] * frames, [head_high] + [high] * frames
    if last_action:
        n_act = tuple(act_space.shape)[0]
        lows.append(-jnp.ones((n_act,), dtype))
        highs.append(jnp.ones((n_act,), dtype))
    low, high = jnp.concatenate(lows), jnp.concatenate(highs)
    ok = jnp.isfinite(low) & jnp.isfinite(high) & (high > low) & normalize_obs
    mid = jnp.where(ok, 0.5 * (low + high), 0.0)
    scale = jnp.where(ok, 2.0 / jnp.where(ok, high - low, 1.0), 1.0)
    a_low, a_high = _bounds(act_space, dtype)
    return Scaling(mid, scale, a_low, a_high)
