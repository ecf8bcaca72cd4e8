"""The env contract agents needs (gymnax 1.x's), as typing Protocols.

Any object with these methods trains and flies; agents knows nothing else of it.
``step`` auto-resets and puts the observation reached before the reset in
``info["final_observation"]``; ``step_env`` is the same step without the reset.
Only ``terminated`` stops the TD3 bootstrap; truncated transitions bootstrap from
the final observation.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import jax


class Space(Protocol):
    """A Box: ``low`` and ``high`` broadcast to ``shape``; ``dtype``."""

    low: Any
    high: Any
    shape: tuple[int, ...]
    dtype: Any


@runtime_checkable
class Env(Protocol):
    """reset / step / step_env / spaces / default_params, as gymnax 1.x has them."""

    def reset(self, key: jax.Array, params: Any) -> tuple[jax.Array, Any]:
        """(obs, state) of a fresh episode."""
        ...

    def step(self, key: jax.Array, state: Any, action: jax.Array, params: Any
             ) -> tuple[jax.Array, Any, jax.Array, jax.Array, jax.Array, dict]:
        """(obs, state, reward, terminated, truncated, info), auto-resetting."""
        ...

    def step_env(self, key: jax.Array, state: Any, action: jax.Array, params: Any
                 ) -> tuple[jax.Array, Any, jax.Array, jax.Array, jax.Array, dict]:
        """The same step without the reset (for evaluation and gradients)."""
        ...

    def observation_space(self, params: Any) -> Space:
        ...

    def action_space(self, params: Any) -> Space:
        ...

    @property
    def default_params(self) -> Any:
        ...
