"""Pytree helpers shared by the study's stages."""

from __future__ import annotations

import jax
import jax.numpy as jnp


def stack_trees(trees):
    """Stack a list of equal pytrees (e.g. EnvParams) along a new leading axis."""
    return jax.tree.map(lambda *xs: jnp.stack([jnp.asarray(x) for x in xs]), *trees)
