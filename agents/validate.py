"""Checks a TD3Config (and its fit to an environment) before anything compiles."""

from __future__ import annotations

import math
from typing import Any

import jax
import numpy as np

from agents.config import TD3Config
from agents.contract import Env, has_critic_observation
from agents.replay import MAX_FRAMES

#: The allowed values of TD3Config.critic.
CRITICS = ("symmetric", "privileged")

# field -> (low, high, low_inclusive, high_inclusive)
_RANGES: dict[str, tuple[float, float, bool, bool]] = {
    "learning_rate": (0.0, math.inf, False, False),
    "gamma": (0.0, 1.0, True, True),
    "tau": (0.0, 1.0, False, True),
    "policy_noise": (0.0, math.inf, True, False),
    "noise_clip": (0.0, math.inf, True, False),
    "exploration_noise": (0.0, math.inf, True, False),
    "reward_scale": (0.0, math.inf, False, False),
}


def _range_text(lo: float, hi: float, lo_in: bool, hi_in: bool) -> str:
    return f"{'[' if lo_in else '('}{lo:g}, {hi:g}{']' if hi_in else ')'}"


def _fail(name: str, value: Any, allowed: str, owner: str = "TD3Config") -> None:
    raise ValueError(f"{owner}.{name} = {value!r} is invalid; allowed: {allowed}")


def _check_numeric(config: TD3Config) -> None:
    for name, (lo, hi, lo_in, hi_in) in _RANGES.items():
        value = getattr(config, name)
        if isinstance(value, jax.core.Tracer):
            continue  # mapped hyper-parameters: checked by the caller, unbatched
        v = np.asarray(value, dtype=np.float64)
        ok = ~np.isnan(v)
        ok &= (v >= lo) if lo_in else (v > lo)
        ok &= (v <= hi) if hi_in else (v < hi)
        if not np.all(ok):
            _fail(name, value, _range_text(lo, hi, lo_in, hi_in))


def _check_int(name: str, value: Any, lo: int, hi: float | None = None) -> None:
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        _fail(name, value, "an integer")
    if value < lo or (hi is not None and value > hi):
        _fail(name, value, f"integers in [{lo}, {hi if hi is not None else 'inf'}]")


def _check_static(c: TD3Config) -> None:
    fraction = c.lr_final_fraction
    if fraction is not None and (isinstance(fraction, bool) or not isinstance(
            fraction, int | float) or not 0.0 < fraction <= 1.0):
        _fail("lr_final_fraction", fraction, "None or a number in (0, 1]")
    _check_int("total_steps", c.total_steps, 1)
    _check_int("batch_size", c.batch_size, 1)
    _check_int("buffer_size", c.buffer_size, 1)
    if c.batch_size > c.buffer_size:
        _fail("batch_size", c.batch_size,
              f"at most buffer_size = {c.buffer_size}")
    _check_int("policy_delay", c.policy_delay, 1)
    _check_int("update_every", c.update_every, 1)
    per_actor = c.policy_delay * c.update_every  # env steps per actor update
    _check_int("log_interval", c.log_interval, per_actor)
    if c.log_interval % per_actor:
        _fail("log_interval", c.log_interval,
              f"a multiple of policy_delay x update_every = {per_actor}")
    if c.total_steps % c.log_interval:
        _fail("total_steps", c.total_steps,
              f"a multiple of log_interval = {c.log_interval}")
    if c.learning_starts is not None:
        _check_int("learning_starts", c.learning_starts, 0, c.total_steps)
    _check_history(c)
    if c.matmul_dtype not in ("float32", "bfloat16"):
        _fail("matmul_dtype", c.matmul_dtype, "'float32' or 'bfloat16'")
    if c.critic not in CRITICS:
        _fail("critic", c.critic, " or ".join(map(repr, CRITICS)))
    for name in ("actor_hidden", "critic_hidden"):
        sizes = getattr(c, name)
        if not isinstance(sizes, tuple) or not all(
            isinstance(s, int) and s >= 1 for s in sizes
        ):
            _fail(name, sizes, "a tuple of positive integers")


def _check_history(c: TD3Config) -> None:
    """history_frames in [0, MAX_FRAMES] and its window within the replay's
    capacity, history_last_action a bool, final_capacity None or >= 1."""
    _check_int("history_frames", c.history_frames, 0, MAX_FRAMES)
    if c.history_frames + 1 > c.replay_capacity:
        _fail("history_frames", c.history_frames,
              f"at most {c.replay_capacity - 1}: its window of "
              f"{c.history_frames + 1} steps must fit the replay's capacity "
              f"min(buffer_size, total_steps) = {c.replay_capacity}")
    if not isinstance(c.history_last_action, bool):
        _fail("history_last_action", c.history_last_action, "True or False")
    if c.final_capacity is not None:
        _check_int("final_capacity", c.final_capacity, 1)


def space_dim(space: Any, what: str) -> int:
    """The size of a one-dimensional space (TD3's and SHAC's checks)."""
    shape = tuple(space.shape)
    if len(shape) != 1:
        raise ValueError(f"env {what} shape {shape} must be one-dimensional")
    return int(shape[0])


def checked_params(config: Any, kind: type, checks, env: Env | None,
                   env_params: Any) -> Any:
    """The checks every learner config passes: its type, then ``checks`` (each
    ``check(config)``), then with an env its obs and action dims; returns the
    env params checked against (None without an env)."""
    if not isinstance(config, kind):
        raise TypeError(f"expected a {kind.__name__}, got {type(config).__name__}")
    for check in checks:
        check(config)
    if env is None:
        return None
    params = env.default_params if env_params is None else env_params
    check_env_dims(config, env, params)
    return params


def check_env_dims(config: Any, env: Env, params: Any) -> None:
    """A learner config's obs_dim / action_dim (None: the env's) against the
    env's spaces; ValueError naming the field, its value and what is allowed."""
    obs_dim = space_dim(env.observation_space(params), "observation_space")
    act_dim = space_dim(env.action_space(params), "action_space")
    owner = type(config).__name__
    if config.obs_dim is not None and config.obs_dim != obs_dim:
        _fail("obs_dim", config.obs_dim,
              f"{obs_dim} (env.observation_space shape ({obs_dim},)) or None", owner)
    if config.action_dim is not None and config.action_dim != act_dim:
        _fail("action_dim", config.action_dim,
              f"{act_dim} (env.action_space shape ({act_dim},)) or None", owner)


def validate_config(config: TD3Config, env: Env | None = None,
                    env_params: Any = None) -> None:
    """Raise ValueError naming the field, its value and the allowed range.

    Numeric leaves are checked when concrete (arrays are checked elementwise);
    traced leaves (inside a user's vmap) are skipped. With an env, obs_dim and
    action_dim are checked against env.observation_space / env.action_space,
    and critic="privileged" needs the env's critic observation (a 1-D Box).
    """
    params = checked_params(config, TD3Config, (_check_numeric, _check_static), env,
                            env_params)
    if env is None:
        return
    if config.privileged_critic:
        if not has_critic_observation(env):
            _fail("critic", config.critic,
                  f"'symmetric' for {type(env).__name__}, which has no "
                  "critic_observation / critic_observation_space; 'privileged' "
                  "needs an env with both (agents/contract.py PrivilegedEnv)")
        space_dim(env.critic_observation_space(params), "critic_observation_space")


def validate_chunk_steps(config: TD3Config, chunk_steps: int) -> None:
    """chunk_steps must be a multiple of log_interval that divides total_steps."""
    if (
        not isinstance(chunk_steps, int | np.integer)
        or chunk_steps < config.log_interval
        or chunk_steps % config.log_interval
        or config.total_steps % chunk_steps
    ):
        raise ValueError(
            f"chunk_steps = {chunk_steps!r} is invalid; allowed: a multiple of "
            f"log_interval = {config.log_interval} that divides total_steps = "
            f"{config.total_steps}"
        )
