"""Deterministic-policy rollouts for batches of policies and env params.

A `Policy` is what flying needs: actor params and the obs/action scaling. Batch
axes of the policy (or TrainState) and of env_params broadcast NumPy-style, so a
(A, 1) batch of policies and a (1, E) batch of env params fly A x E rollouts in
one vmapped call.
"""

from __future__ import annotations

import functools
from typing import Any

import chex
import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from agents import acting
from agents.contract import Env
from agents.keys import raw_key
from agents.networks import actor_module
from agents.spaces import Scaling
from agents.td3.update import TrainState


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


def act(policy: Policy, obs: jax.Array) -> jax.Array:
    """Deterministic env action for one unbatched policy: obs (..., obs_dim)."""
    chex.assert_axis_dimension(obs, -1, policy.scaling.obs_offset.shape[-1],
                               custom_message="act: obs (..., the policy's obs_dim)")
    module = actor_module(policy.actor, policy.scaling.obs_offset.shape[-1])
    return policy.scaling.action(module.apply(policy.actor, policy.scaling.obs(obs)))


def policy_pilot(policy: Policy):
    """The policy as an agents.acting pilot: acts on the observation alone."""
    def pilot(pilot_state, obs, env_state, key):
        return act(policy, obs), pilot_state, {}

    return pilot


def rollout_one(policy: Policy, env: Env, params: Any, key: jax.Array,
                max_steps: int | None = None, trajectory: bool = False):
    """One episode with env.step_env until terminated or truncated.

    Returns (return float32, nonfinite, trajectory or None): nonfinite, whether
    the episode met a non-finite state (agents.acting: its return then counts
    the steps before it). trajectory (needs max_steps): per step obs (before
    the action), action (env units), reward (float32), info, valid (the step
    belongs to the episode), terminated, truncated, nonfinite; arrays of
    leading size max_steps. Without trajectory and max_steps, loops until the
    episode ends.
    """
    k_reset, k_loop = jax.random.split(raw_key(key))
    flight = acting.start(env, params, k_reset)
    pilot = policy_pilot(policy)
    if trajectory:
        flight, rec = acting.unroll(env, params, pilot, flight, k_loop, max_steps)
        rec = {k: v for k, v in rec.items() if k != "extras"}
        return (flight.ret, flight.nonfinite,
                dict(rec, reward=rec["reward"].astype(jnp.float32)))
    flight = acting.unroll_until_done(env, params, pilot, flight, k_loop, max_steps)
    return flight.ret, flight.nonfinite, None


def _policy_batch_shape(policy: Policy) -> tuple[int, ...]:
    return tuple(policy.scaling.obs_offset.shape[:-1])


def _is_leaf(x: Any) -> bool:
    return jax.tree_util.treedef_is_leaf(jax.tree_util.tree_structure(x))


def _children(tree: Any) -> list[Any]:
    """The children of a pytree node, one level down."""
    return jax.tree_util.tree_flatten(tree, is_leaf=lambda x: x is not tree)[0]


def _leaf_ranks(tree: Any, ref: Any, shape: tuple[int, ...] | None) -> list:
    """Per leaf of ``tree`` (in order): its unbatched ndim.

    Read from ``ref`` (env.default_params) where every node on the leaf's path
    has the same type there: a ThermalField's x_c is not a GaussianUpdraft's,
    whatever their names. A subtree ``ref`` does not describe (another type) is
    batched as a whole when every leaf of it leads with ``shape``, else shared
    by the whole batch; None for its leaves while ``shape`` is unknown.
    """
    if _is_leaf(tree) and ref is not None and _is_leaf(ref):
        return [jnp.ndim(ref)]
    if not _is_leaf(tree) and type(tree) is type(ref):
        kids, ref_kids = _children(tree), _children(ref)
        if len(kids) == len(ref_kids):
            return [r for kid, rk in zip(kids, ref_kids, strict=True)
                    for r in _leaf_ranks(kid, rk, shape)]
    leaves = jax.tree.leaves(tree)
    if shape is None:
        return [None] * len(leaves)
    n = len(shape)
    batched = all(jnp.shape(x)[:n] == shape for x in leaves)
    return [jnp.ndim(x) - (n if batched else 0) for x in leaves]


def _params_batch_shape(env: Env, params: Any) -> tuple[int, ...]:
    """Broadcast of the leading axes of every leaf beyond its unbatched ndim,
    over the leaves env.default_params describes (_leaf_ranks)."""
    ranks = _leaf_ranks(params, env.default_params, None)
    shapes = [jnp.shape(x)[: jnp.ndim(x) - r]
              for x, r in zip(jax.tree.leaves(params), ranks, strict=True)
              if r is not None]
    return tuple(np.broadcast_shapes(*shapes)) if shapes else ()


def _flatten_params(env: Env, params: Any, shape: tuple[int, ...]) -> Any:
    """Params flattened to (prod(shape), ...): each leaf's batch axes (beyond
    its unbatched ndim, _leaf_ranks) broadcast to ``shape``."""
    n = int(np.prod(shape))
    leaves, treedef = jax.tree.flatten(params)
    ranks = _leaf_ranks(params, env.default_params, shape)

    def one(x, r):
        x = jnp.asarray(x)
        core = x.shape[x.ndim - r:]
        return jnp.broadcast_to(x, shape + core).reshape((n,) + core)

    return treedef.unflatten([one(x, r) for x, r in zip(leaves, ranks, strict=True)])


def _flatten(tree: Any, ref: Any, shape: tuple[int, ...]) -> Any:
    """Broadcast each leaf's batch axes (beyond ref's leaf) to shape, then flatten."""
    n = int(np.prod(shape))

    def one(x, r):
        x = jnp.asarray(x)
        core = x.shape[x.ndim - jnp.ndim(r):]
        return jnp.broadcast_to(x, shape + core).reshape((n,) + core)

    return jax.tree.map(one, tree, ref)


def _make_batched_rollouts(env: Env, max_steps: int | None, trajectories: bool):
    def one(pol, par, k):
        return rollout_one(pol, env, par, k, max_steps, trajectories)

    return jax.jit(jax.vmap(one))


_cached_rollouts = functools.lru_cache(maxsize=16)(_make_batched_rollouts)


def batched_rollouts(env: Env, max_steps: int | None, trajectories: bool):
    """The compiled flyer f(policies (n,), env params (n,), keys (n, 2)) ->
    (returns (n,), nonfinite (n,), trajectories (n, max_steps, ...) or None):
    jit(vmap(
    rollout_one)) over a flat batch of episodes. The one cache of compiled
    rollouts (evaluate_batch and the study's blocks use it): one per (env,
    max_steps, trajectories), so calls with new values reuse the code."""
    try:
        return _cached_rollouts(env, max_steps, trajectories)
    except TypeError:  # an unhashable env: compile for this call only
        return _make_batched_rollouts(env, max_steps, trajectories)


def evaluate_batch(policy: TrainState | Policy, env: Env, env_params: Any,
                   key: jax.Array, *, episodes: int = 1, max_steps: int | None = None,
                   trajectories: bool = False,
                   params_batch_shape: tuple[int, ...] | None = None
                   ) -> dict[str, Any]:
    """Fly every (policy, env_params) pair of the broadcast batch `episodes` times.

    policy: a TrainState or Policy with batch shape P; env_params: batch shape E,
    the leading axes beyond env.default_params' (matched by type along each
    leaf's path), or ``params_batch_shape`` where given. A field the defaults do
    not have (a ThermalField where they hold a GaussianUpdraft) is stacked when
    all its leaves lead with E, else shared; give params_batch_shape where a
    shared field's arrays could be read as stacked. B = broadcast(P, E). Returns
    {"returns": (*B, episodes) float32} and, with trajectories=True (max_steps
    required), "trajectory": per-step arrays of shape (*B, episodes, max_steps,
    ...) with keys obs, action, reward, info, valid, terminated, truncated,
    nonfinite. "nonfinite" (*B, episodes) marks the episodes that met a
    non-finite state (agents.acting); their returns count the steps before it.
    """
    if trajectories and max_steps is None:
        raise ValueError("trajectories=True needs max_steps (an int)")
    policy = policy_of(policy)
    p_shape = _policy_batch_shape(policy)
    e_shape = (_params_batch_shape(env, env_params) if params_batch_shape is None
               else tuple(params_batch_shape))
    shape = tuple(np.broadcast_shapes(p_shape, e_shape))
    n = int(np.prod(shape))
    one_pol = jax.tree.map(lambda x: x[(0,) * len(p_shape)], policy)
    def per_episode(x):  # (n, ...) -> (n * episodes, ...), episodes innermost
        return jnp.repeat(x, episodes, axis=0)

    flat_pol = jax.tree.map(per_episode, _flatten(policy, one_pol, shape))
    flat_par = jax.tree.map(per_episode, _flatten_params(env, env_params, shape))
    keys = jax.random.split(raw_key(key), n * episodes)
    chex.assert_tree_shape_prefix((flat_pol, flat_par, keys), (n * episodes,))
    ret, broken, traj = batched_rollouts(env, max_steps, trajectories)(
        flat_pol, flat_par, keys)
    unflat = lambda x: x.reshape(shape + (episodes,) + x.shape[1:])  # noqa: E731
    out = {"returns": unflat(ret), "nonfinite": unflat(broken)}
    if trajectories:
        out["trajectory"] = jax.tree.map(unflat, traj)
    return out


def evaluate(state: TrainState | Policy, env: Env, env_params: Any, key: jax.Array,
             episodes: int = 10, max_steps: int | None = None,
             params_batch_shape: tuple[int, ...] | None = None) -> jax.Array:
    """Deterministic-policy episode returns, shape (*B, episodes) (see evaluate_batch).

    A return is the sum of (unscaled) rewards of one episode until terminated or
    truncated (or max_steps, if given).
    """
    return evaluate_batch(state, env, env_params, key, episodes=episodes,
                          max_steps=max_steps,
                          params_batch_shape=params_batch_shape)["returns"]
