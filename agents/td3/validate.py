"""Checks a TD3Config (and its fit to an environment) before anything compiles
(the checks every learner shares: agents/config_checks.py)."""

from __future__ import annotations

from typing import Any

from agents.config_checks import (
    CRITICS,
    check_chunk_steps,
    check_declared,
    check_int,
    checked_params,
    fail,
)
from agents.contract import Env
from agents.td3.config import TD3Config
from agents.td3.replay import MAX_FRAMES

__all__ = ["CRITICS", "validate_chunk_steps", "validate_config"]

#: TD3Config.actor's choices: frame stacking (an MLP of the window) or a GRU.
ACTORS = ("mlp", "gru")


def _check_combined(c: TD3Config) -> None:
    """What ties the fields together (each field's own range is checked where
    it is declared): sizes, intervals, warm-up, history, matmul type, actor."""
    if c.batch_size > c.buffer_size:
        fail(c, "batch_size", c.batch_size, f"at most buffer_size = {c.buffer_size}")
    per_actor = c.policy_delay * c.update_every  # env steps per actor update
    check_int(c, "log_interval", per_actor)
    if c.log_interval % per_actor:
        fail(c, "log_interval", c.log_interval,
             f"a multiple of policy_delay x update_every = {per_actor}")
    if c.learning_starts is not None:
        check_int(c, "learning_starts", 0, c.total_steps)
    _check_history(c)
    if c.matmul_dtype not in ("float32", "bfloat16"):
        fail(c, "matmul_dtype", c.matmul_dtype, "'float32' or 'bfloat16'")
    if c.actor not in ACTORS:
        fail(c, "actor", c.actor, " or ".join(repr(a) for a in ACTORS))


def _check_history(c: TD3Config) -> None:
    """history_frames in [0, MAX_FRAMES] and its window within the replay's
    capacity, final_capacity None or >= 1."""
    check_int(c, "history_frames", 0, MAX_FRAMES)
    if c.history_frames + 1 > c.replay_capacity:
        fail(c, "history_frames", c.history_frames,
             f"at most {c.replay_capacity - 1}: its window of "
             f"{c.history_frames + 1} steps must fit the replay's capacity "
             f"min(buffer_size, total_steps) = {c.replay_capacity}")
    if c.final_capacity is not None:
        check_int(c, "final_capacity", 1)


def validate_config(config: TD3Config, env: Env | None = None,
                    env_params: Any = None) -> None:
    """Raise ValueError naming the field, its value and the allowed range.

    Numeric leaves are checked when concrete (arrays are checked elementwise);
    traced leaves (inside a user's vmap) are skipped. With an env, obs_dim and
    action_dim are checked against env.observation_space / env.action_space,
    and critic="privileged" needs the env's critic observation (a 1-D Box).
    """
    checked_params(config, TD3Config, (check_declared, _check_combined), env,
                   env_params)


def validate_chunk_steps(config: TD3Config, chunk_steps: int) -> None:
    """chunk_steps must be a multiple of log_interval that divides total_steps."""
    check_chunk_steps(config, chunk_steps)
