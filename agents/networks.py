"""Actor and fused twin critic MLPs (Flax linen).

Inputs are normalised observations (obs_dim,) and actions in [-1, 1]^action_dim.
The twin critic is one module with stacked parameters (leading axis 2, via
``nn.vmap``), so both Q heads run as one batched matmul per layer.
"""

from __future__ import annotations

from collections.abc import Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp


class MLP(nn.Module):
    """ReLU MLP with hidden widths `hidden` and `out` linear outputs."""

    hidden: Sequence[int]
    out: int

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        for width in self.hidden:
            x = nn.relu(nn.Dense(width)(x))
        return nn.Dense(self.out)(x)


class Actor(nn.Module):
    """Deterministic policy: obs (..., obs_dim) -> action (..., act_dim) in [-1, 1]."""

    hidden: Sequence[int]
    action_dim: int

    @nn.compact
    def __call__(self, obs: jax.Array) -> jax.Array:
        return jnp.tanh(MLP(self.hidden, self.action_dim)(obs))


class Critic(nn.Module):
    """One Q head: (obs (..., obs_dim), action (..., act_dim)) -> Q (...)."""

    hidden: Sequence[int]

    @nn.compact
    def __call__(self, obs: jax.Array, action: jax.Array) -> jax.Array:
        x = jnp.concatenate([obs, action], axis=-1)
        return MLP(self.hidden, 1)(x)[..., 0]


TwinCritic = nn.vmap(
    Critic,
    variable_axes={"params": 0},
    split_rngs={"params": True},
    in_axes=None,
    out_axes=0,
    axis_size=2,
)
"""Two independent Critic heads with stacked params: returns Q of shape (2, ...)."""


def first_head(twin_params: dict) -> dict:
    """Parameters of Q1 alone, usable with `Critic.apply`."""
    return jax.tree.map(lambda x: x[0], twin_params)
