"""The env contract agents needs, as typing Protocols: gymnasium's terminated /
truncated in gymnax's functional style.

Any object with these methods trains and flies; agents knows nothing else of it.
Functional as gymnax's: ``reset(key, params)`` and ``step(key, state, action,
params)`` are pure, with explicit state and params. The flags are gymnasium's:
both steps return ``(obs, state, reward, terminated, truncated, info)``, terminated
a natural end of the episode (no bootstrap), truncated a time limit or another
end outside the task (both may be true). ``step`` auto-resets and puts the
observation reached before the reset in ``info["final_observation"]``;
``step_env`` is the same step without the reset, its time limit included.
Only ``terminated`` stops the TD3 bootstrap; truncated transitions bootstrap from
the final observation.

gymnax 1.x's own ``step`` returns these six values too, but its ``step_env``
returns gymnax's older five, ``(obs, state, reward, done, info)`` with
``info["discount"]`` and without the time limit (and gymnax before 1.0 returned
five from ``step``, done folding in the time limit): ``agents.from_gymnax``
(agents/gymnax_adapter.py) adapts a gymnax 1.x environment.

Optional, for ``TD3Config(critic="privileged")`` (an asymmetric actor-critic,
Pinto et al. 2018): an env that also has the methods of ``PrivilegedEnv`` gives
the critics, which only training uses, an observation of its own (the full state,
say), while the actor, and so every flight of a trained policy, sees only
``obs``. Its ``step`` must then put the critic observation of the state reached
before the reset in ``info["final_critic_observation"]``, as it does the
observation in ``info["final_observation"]``.

Optional, for the gradient learner (agents.shac): an env with the method of
``SmoothBreaksEnv`` tells how far each step ended from its break conditions, so
that the loss can weight rewards by a smooth survival instead of the hard stop
(Suh et al. 2022; as the glider's optimum B2 does).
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
    """reset / step / step_env / spaces / default_params (the module docstring)."""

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


@runtime_checkable
class PrivilegedEnv(Protocol):
    """The optional critic observation (see the module docstring)."""

    def critic_observation(self, params: Any, state: Any) -> jax.Array:
        """The critics' view (critic_obs_dim,) of env state ``state``."""
        ...

    def critic_observation_space(self, params: Any) -> Space:
        """A Box of shape (critic_obs_dim,); its finite bounds normalise the
        critics' inputs as observation_space's do the actor's."""
        ...


@runtime_checkable
class SmoothBreaksEnv(Protocol):
    """The optional break margins (see the module docstring)."""

    def break_margins(self, params: Any, info: dict) -> jax.Array:
        """(k,) signed distances of the state a step reached (read from that
        step's info) to the env's k break conditions, each in units of its own
        softness scale: positive inside the envelope, 0 on a break boundary."""
        ...


def has_break_margins(env: Any) -> bool:
    """Whether ``env`` provides break_margins (SmoothBreaksEnv)."""
    return callable(getattr(env, "break_margins", None))


#: The key of ``step``'s info holding the pre-reset critic observation.
FINAL_CRITIC_OBSERVATION = "final_critic_observation"


def has_critic_observation(env: Any) -> bool:
    """Whether ``env`` provides the optional critic observation."""
    return all(callable(getattr(env, name, None)) for name in
               ("critic_observation", "critic_observation_space"))
