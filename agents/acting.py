"""One rollout primitive for every pilot of an env (in the spirit of Brax's
``training/acting.py``): a learned policy, a classical pilot or an open-loop
action sequence all fly through ``unroll`` (fixed length, per-step records) or
``unroll_until_done`` (a while loop, returns only).

A pilot is a function ``pilot(pilot_state, obs, env_state, key) -> (action,
pilot_state, extras)``: it may read the observation or, for a privileged pilot,
the env state; ``extras`` is a dict of per-step arrays it wants recorded (may be
empty). Episodes use ``env.step_env`` (no auto-reset): once terminated or
truncated, the env state, observation and pilot state stay frozen, the rest of
the steps are marked invalid and add nothing to the return.

A step of the episode that reaches a NaN anywhere in the env state, or a
non-finite observation or reward, is flagged (``Flight.nonfinite``, the
record's ``nonfinite``): an env may end such an episode as if it crashed
(SoaringEnv does), and the flag is how a caller tells the two apart.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import chex
import jax
import jax.numpy as jnp
from flax import struct

from agents.contract import Env

Pilot = Callable[[Any, jax.Array, Any, jax.Array], tuple[jax.Array, Any, dict]]


@struct.dataclass
class Flight:
    """The carry of a rollout: env state, observation, pilot state, the return so
    far (summed in ``ret``'s dtype), whether the episode still runs and whether
    one of its steps met a non-finite state (module docstring)."""

    env_state: Any
    obs: jax.Array
    pilot_state: Any
    ret: jax.Array
    alive: jax.Array
    nonfinite: jax.Array


def start(env: Env, env_params: Any, key: jax.Array, pilot_state: Any = None,
          return_dtype: Any = jnp.float32) -> Flight:
    """Reset the env with ``key``; a fresh Flight carrying ``pilot_state``."""
    obs, env_state = env.reset(key, env_params)
    return Flight(env_state=env_state, obs=obs, pilot_state=pilot_state,
                  ret=jnp.zeros((), return_dtype), alive=jnp.ones((), bool),
                  nonfinite=jnp.zeros((), bool))


def met_nonfinite(env_state: Any, obs: jax.Array, reward: jax.Array) -> jax.Array:
    """Whether a step's outcome is broken: a NaN in any float leaf of the env
    state (an inf may be a setting, e.g. an unbounded area), or a non-finite
    observation or reward."""
    floats = [x for x in jax.tree.leaves(env_state)
              if jnp.issubdtype(jnp.result_type(x), jnp.inexact)]
    nan = [jnp.any(jnp.isnan(x)) for x in floats]
    return (jnp.any(jnp.stack(nan)) if nan else jnp.zeros((), bool)) | ~(
        jnp.all(jnp.isfinite(obs)) & jnp.isfinite(reward))


def act_and_step(env: Env, env_params: Any, pilot: Pilot, flight: Flight,
                 key: jax.Array) -> tuple[Flight, dict]:
    """One step: the pilot acts on (obs, env state), then ``env.step_env``.

    The record: obs (before the action), action (env units), reward (as the env
    returns it), info, valid (the step belongs to the episode), terminated and
    truncated (of this step, False outside the episode), nonfinite (this step
    of the episode met a non-finite state), extras (the pilot's).
    """
    action, pilot_state, extras = pilot(flight.pilot_state, flight.obs,
                                        flight.env_state, key)
    obs, env_state, reward, term, trunc, info = env.step_env(
        key, flight.env_state, action, env_params)
    chex.assert_rank([reward, term, trunc], 0, custom_message=(
        "step_env's reward, terminated, truncated must be scalars (one env: vmap "
        "the rollout for a batch)"))
    chex.assert_equal_shape([obs, flight.obs], custom_message=(
        "step_env's obs must have the shape of reset's"))
    alive = flight.alive
    broken = alive & met_nonfinite(env_state, obs, reward)

    def keep(new, old):
        return jnp.where(alive, new, old)

    new = Flight(
        env_state=jax.tree.map(keep, env_state, flight.env_state),
        obs=keep(obs, flight.obs),
        pilot_state=jax.tree.map(keep, pilot_state, flight.pilot_state),
        ret=flight.ret + jnp.where(alive, reward, 0.0).astype(flight.ret.dtype),
        alive=alive & ~(term | trunc), nonfinite=flight.nonfinite | broken)
    record = {"obs": flight.obs, "action": action, "reward": reward, "info": info,
              "valid": alive, "terminated": term & alive,
              "truncated": trunc & alive, "nonfinite": broken, "extras": extras}
    return new, record


def unroll(env: Env, env_params: Any, pilot: Pilot, flight: Flight, key: jax.Array,
           num_steps: int) -> tuple[Flight, dict]:
    """``num_steps`` steps under lax.scan; (final Flight, records stacked along a
    leading axis of num_steps). Step i uses the i-th of split(key, num_steps)."""
    keys = jax.random.split(key, num_steps)
    return jax.lax.scan(
        lambda f, k: act_and_step(env, env_params, pilot, f, k), flight, keys)


def unroll_until_done(env: Env, env_params: Any, pilot: Pilot, flight: Flight,
                      key: jax.Array, max_steps: int | None = None) -> Flight:
    """Steps until the episode ends (or max_steps); no records. Each step splits
    its key from the carried one."""
    limit = jnp.iinfo(jnp.int32).max if max_steps is None else max_steps

    def body(c):
        f, t, k = c
        k, k_step = jax.random.split(k)
        f, _ = act_and_step(env, env_params, pilot, f, k_step)
        return f, t + 1, k

    def cond(c):
        return c[0].alive & (c[1] < limit)

    flight, _, _ = jax.lax.while_loop(cond, body,
                                      (flight, jnp.zeros((), jnp.int32), key))
    return flight
