"""Random keys as every learner and rollout takes them."""

from __future__ import annotations

import jax
import jax.numpy as jnp


def raw_key(key: jax.Array) -> jax.Array:
    """A raw uint32 key from either a typed key or a raw one."""
    if jnp.issubdtype(key.dtype, jax.dtypes.prng_key):
        return jax.random.key_data(key)
    return key
