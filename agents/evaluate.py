"""Deterministic-policy rollouts for batches of policies and env params.

A `Policy` is what flying needs: actor params and the obs/action scaling. Batch
axes of the policy (or TrainState) and of env_params broadcast NumPy-style, so a
(A, 1) batch of policies and a (1, E) batch of env params fly A x E rollouts in
one vmapped call.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from agents.networks import Actor
from agents.spaces import Scaling
from agents.td3 import TrainState, raw_key


@struct.dataclass
class Policy:
    """Actor params (flax variables) and the Scaling the agent was trained with."""

    actor: Any
    scaling: Scaling


def policy_of(state: TrainState | Policy) -> Policy:
    """The policy part of a (batch of) TrainState(s)."""
    if isinstance(state, Policy):
        return state
    return Policy(actor=state.actor, scaling=state.scaling)


def _actor_module(actor_params: Any, batch_ndim: int) -> Actor:
    """The Actor whose widths match these params (read from the kernel shapes)."""
    mlp = actor_params["params"]["MLP_0"]
    widths = [mlp[f"Dense_{i}"]["kernel"].shape[-1] for i in range(len(mlp))]
    return Actor(tuple(widths[:-1]), widths[-1])


def act(policy: Policy, obs: jax.Array) -> jax.Array:
    """Deterministic env action for one unbatched policy: obs (..., obs_dim)."""
    module = _actor_module(policy.actor, 0)
    return policy.scaling.action(module.apply(policy.actor, policy.scaling.obs(obs)))


def _step(policy, env, params, carry, key):
    env_state, obs, ret, alive = carry
    action = act(policy, obs)
    obs2, env_state2, reward, term, trunc, info = env.step_env(
        key, env_state, action, params)
    reward = jnp.asarray(reward, jnp.float32)
    keep = lambda new, old: jnp.where(alive, new, old)  # noqa: E731
    env_state2 = jax.tree.map(keep, env_state2, env_state)
    ret = ret + jnp.where(alive, reward, 0.0)
    new_alive = alive & ~(term | trunc)
    record = {"obs": obs, "action": action, "reward": reward, "info": info,
              "valid": alive, "terminated": term & alive, "truncated": trunc & alive}
    return (env_state2, keep(obs2, obs), ret, new_alive), record


def rollout_one(policy: Policy, env: Any, params: Any, key: jax.Array,
                max_steps: int | None = None, trajectory: bool = False):
    """One episode with env.step_env until terminated or truncated.

    Returns (return, trajectory or None). trajectory (needs max_steps): per step
    obs (before the action), action (env units), reward, info, valid (the step
    belongs to the episode), terminated, truncated; arrays of leading size
    max_steps. Without trajectory and max_steps, loops until the episode ends.
    """
    k_reset, k_loop = jax.random.split(raw_key(key))
    obs, env_state = env.reset(k_reset, params)
    carry = (env_state, obs, jnp.zeros((), jnp.float32), jnp.ones((), bool))
    if trajectory:
        keys = jax.random.split(k_loop, max_steps)
        carry, traj = jax.lax.scan(
            lambda c, k: _step(policy, env, params, c, k), carry, keys)
        return carry[2], traj
    limit = jnp.iinfo(jnp.int32).max if max_steps is None else max_steps

    def body(c):
        inner, t, k = c
        k, k_step = jax.random.split(k)
        inner, _ = _step(policy, env, params, inner, k_step)
        return inner, t + 1, k

    def cond(c):
        return c[0][3] & (c[1] < limit)

    carry, _, _ = jax.lax.while_loop(cond, body, (carry, jnp.zeros((), jnp.int32),
                                                  k_loop))
    return carry[2], None
