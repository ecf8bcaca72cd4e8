"""An env in air given by a function: ``ConditionEnv(inner, changes)`` flies
``inner`` (SoaringEnv's contract, or a wrapper of it such as CueMemory) with
the EnvParams changes ``changes(key)`` returns (an updraft field, a start
altitude, cue noise), drawn anew from a key of each episode and held in the
state, so every step of an episode flies the same air and a random field
(turbulence) is a new one each episode.

The observation and critic bounds are those of the params passed in (the
paper's air by default), so an actor trained here scales its cues as one
trained in the paper's air does.
"""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp
from flax import struct

from glider_jax.air_wrapper import AirWrapper
from glider_jax.env_params import EnvParams


@struct.dataclass
class ConditionState:
    """The inner env's state and the episode's EnvParams changes."""

    env: object
    changes: dict


class ConditionEnv(AirWrapper):
    """``inner`` in the air ``changes(key) -> dict of EnvParams fields``, drawn
    per episode from fold_in(key, 2) of the reset's key; gymnax 1.x keys, the
    inner critic observation, raw ``step_env`` (glider_jax.air_wrapper)."""

    def __init__(self, inner, changes: Callable[[jax.Array], dict]):
        self.inner = inner
        self.changes = changes

    def _key(self):
        return (type(self), self.inner, self.changes)

    def _episode(self, params: EnvParams, state: ConditionState) -> EnvParams:
        return params.replace(**state.changes)

    def reset(self, key: jax.Array, params: EnvParams | None = None):
        """The episode's changes from fold_in(key, 2), then the inner reset in
        them from ``key`` itself."""
        params = self.default_params if params is None else params
        changes = jax.tree.map(jnp.asarray,
                               dict(self.changes(jax.random.fold_in(key, 2))))
        obs, env_state = self.inner.reset(key, params.replace(**changes))
        return obs, ConditionState(env=env_state, changes=changes)


__all__ = ["ConditionEnv", "ConditionState"]
