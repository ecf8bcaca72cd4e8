"""Actor and fused twin critic MLPs (Flax linen).

Inputs are normalised observations (obs_dim,) and actions in [-1, 1]^action_dim.
The twin critic is one module with stacked parameters (leading axis 2, via
``nn.vmap``), so both Q heads run as one batched matmul per layer.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import partial

import flax.linen as nn
import jax
import jax.numpy as jnp

MATMUL_DTYPES = {"float32": jnp.float32, "bfloat16": jnp.bfloat16}


def _dense(width: int, matmul_dtype: str) -> nn.Dense:
    """A Dense layer with float32 params whose matmul operands are matmul_dtype.

    With "bfloat16" the inputs and kernel are rounded to bf16 for the dot, which
    accumulates and returns float32 (so bias, ReLU, tanh and losses stay float32).
    """
    if matmul_dtype == "float32":
        return nn.Dense(width)
    return nn.Dense(width, dtype=MATMUL_DTYPES[matmul_dtype],
                    param_dtype=jnp.float32,
                    dot_general=partial(jax.lax.dot_general,
                                        preferred_element_type=jnp.float32))


class MLP(nn.Module):
    """ReLU MLP with hidden widths `hidden` and `out` linear outputs."""

    hidden: Sequence[int]
    out: int
    matmul_dtype: str = "float32"

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        for width in self.hidden:
            x = nn.relu(_dense(width, self.matmul_dtype)(x).astype(jnp.float32))
        return _dense(self.out, self.matmul_dtype)(x).astype(jnp.float32)


class Actor(nn.Module):
    """Deterministic policy: obs (..., obs_dim) -> action (..., act_dim) in [-1, 1]."""

    hidden: Sequence[int]
    action_dim: int
    matmul_dtype: str = "float32"

    @nn.compact
    def __call__(self, obs: jax.Array) -> jax.Array:
        return jnp.tanh(MLP(self.hidden, self.action_dim, self.matmul_dtype)(obs))


class Critic(nn.Module):
    """One Q head: (obs (..., obs_dim), action (..., act_dim)) -> Q (...)."""

    hidden: Sequence[int]
    matmul_dtype: str = "float32"

    @nn.compact
    def __call__(self, obs: jax.Array, action: jax.Array) -> jax.Array:
        x = jnp.concatenate([obs, action], axis=-1)
        return MLP(self.hidden, 1, self.matmul_dtype)(x)[..., 0]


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
