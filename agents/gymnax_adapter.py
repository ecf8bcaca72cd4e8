"""A gymnax 1.x environment as agents' Env: ``agents.from_gymnax(env)``.

gymnax 1.x's ``step`` already returns gymnasium's six values and auto-resets with
``info["final_observation"]``; its ``step_env`` is the raw transition in gymnax's
older form, five values ``(obs, state, reward, done, info)`` with
``info["discount"]`` (0 at a natural end, else 1) and without the time limit,
which gymnax's ``step`` adds through ``is_truncated``. agents needs both in
gymnasium's form (agents/contract.py), so the adapter gives:

- ``step_env``: gymnax's ``step_env`` with the key ``step`` would use for it;
  terminated = done with discount 0 (an env without info["discount"] counts
  every done), truncated = a done with another discount or the time limit
  (``is_truncated``); info gains ``discount``, ``terminated``, ``truncated`` and
  ``final_observation`` (the obs itself: nothing resets).
- ``step``: that step then gymnax's auto-reset (the same key split and select as
  gymnax 1.x's ``step``), ``info["final_observation"]`` the observation before
  the reset. For gymnax's own environments it equals ``env.step`` bit for bit.
- ``reset``, the spaces (gymnax's Box has low, high, shape, dtype) and
  ``default_params`` (``env_params`` if given) pass through.

Pass the bare environment: gymnax's wrappers change ``step`` and ``reset`` but
forward ``step_env`` to the environment inside, so the two would disagree. gymnax
is not imported here (it stays an optional extra).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import jax
import jax.numpy as jnp

from agents.contract import Space


@dataclasses.dataclass(frozen=True, eq=False)
class GymnaxEnv:
    """A gymnax 1.x ``Environment`` (``env``) under agents' Env contract;
    ``params`` (None: ``env.default_params``) are its default_params."""

    env: Any
    params: Any = None

    @property
    def default_params(self) -> Any:
        return self.env.default_params if self.params is None else self.params

    def _or_default(self, params: Any) -> Any:
        return self.default_params if params is None else params

    def observation_space(self, params: Any) -> Space:
        return self.env.observation_space(self._or_default(params))

    def action_space(self, params: Any) -> Space:
        return self.env.action_space(self._or_default(params))

    def reset(self, key: jax.Array, params: Any) -> tuple[jax.Array, Any]:
        """(obs, state) of a fresh episode: gymnax's reset."""
        return self.env.reset(key, self._or_default(params))

    def step_env(self, key: jax.Array, state: Any, action: jax.Array, params: Any
                 ) -> tuple[jax.Array, Any, jax.Array, jax.Array, jax.Array, dict]:
        """(obs, state, reward, terminated, truncated, info) without the reset."""
        params = self._or_default(params)
        key_step, _ = jax.random.split(key)  # as gymnax's step splits its key
        obs, state, reward, done, info = self.env.step_env(key_step, state, action,
                                                           params)
        done = jnp.asarray(done, bool)
        discount = jnp.asarray(info.get("discount", jnp.where(done, 0.0, 1.0)))
        terminated = done & (discount == 0)
        truncated = (done & ~terminated) | jnp.asarray(
            self.env.is_truncated(state, params), bool)
        info = {**info, "discount": discount, "terminated": terminated,
                "truncated": truncated, "final_observation": obs}
        return obs, state, reward, terminated, truncated, info

    def step(self, key: jax.Array, state: Any, action: jax.Array, params: Any
             ) -> tuple[jax.Array, Any, jax.Array, jax.Array, jax.Array, dict]:
        """step_env, then gymnax's auto-reset when terminated or truncated;
        info["final_observation"] is the observation before the reset."""
        params = self._or_default(params)
        obs, state, reward, term, trunc, info = self.step_env(key, state, action,
                                                              params)
        _, key_reset = jax.random.split(key)
        obs_re, state_re = self.env.reset_env(key_reset, params)
        done = term | trunc
        state = jax.tree.map(lambda x, y: jax.lax.select(done, x, y), state_re,
                             state)
        obs = jax.tree.map(lambda x, y: jax.lax.select(done, x, y), obs_re, obs)
        return obs, state, reward, term, trunc, info


def _is_gymnax_wrapper(env: Any) -> bool:
    """Whether env is one of gymnax's wrappers (by class name: no import)."""
    return any(c.__name__ == "GymnaxWrapper" for c in type(env).__mro__)


def from_gymnax(env: Any, env_params: Any = None) -> GymnaxEnv:
    """agents' Env for the gymnax 1.x environment ``env`` (see the module
    docstring); env_params become its default_params (None: env's own).

    Raises TypeError for a gymnax wrapper or an object without gymnax's
    step_env / reset / is_truncated.
    """
    if _is_gymnax_wrapper(env):
        raise TypeError(
            f"from_gymnax needs the bare gymnax environment, not the wrapper "
            f"{type(env).__name__}: gymnax's wrappers change step and reset but "
            "forward step_env, which agents' evaluation flies")
    missing = [name for name in ("step_env", "reset", "reset_env", "is_truncated",
                                 "observation_space", "action_space")
               if not callable(getattr(env, name, None))]
    if missing:
        raise TypeError(f"from_gymnax: {type(env).__name__} is no gymnax 1.x "
                        f"Environment (it lacks {', '.join(missing)})")
    return GymnaxEnv(env, env_params)
