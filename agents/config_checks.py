"""What every learner's config shares (TD3Config, SHACConfig): static fields, the
plain-JSON form, and the one-line checks that refuse a bad value before anything
compiles, naming the config's field, its value and what is allowed.

A learner's config module lists its numeric ranges and calls these checks on its
static fields; nothing here knows a learner.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable, Iterable
from typing import Any

import jax
import numpy as np
from flax import struct

from agents.contract import Env, has_critic_observation

#: The critics a learner may train (a config's ``critic``).
CRITICS = ("symmetric", "privileged")
#: A numeric leaf's allowed range: (low, high, low inclusive, high inclusive).
Range = tuple[float, float, bool, bool]
#: Positive, unbounded (a step size, a scale).
POSITIVE: Range = (0.0, math.inf, False, False)
#: Zero or more, unbounded (a noise std).
NON_NEGATIVE: Range = (0.0, math.inf, True, False)


def static(default: Any) -> Any:
    """A static config field: part of the compiled program, not a vmappable leaf."""
    return struct.field(pytree_node=False, default=default)


def config_to_dict(config: Any) -> dict[str, Any]:
    """A learner config dataclass as plain JSON: every field, tuples as lists,
    array leaves as nested lists, traced leaves (inside a vmap) as "<traced>"."""
    out = {}
    for f in dataclasses.fields(config):
        v = getattr(config, f.name)
        if isinstance(v, jax.core.Tracer):
            v = "<traced>"
        elif isinstance(v, tuple):
            v = list(v)
        elif not isinstance(v, bool | int | float | type(None) | str):
            v = np.asarray(v).tolist()
        out[f.name] = v
    return out


def fingerprint(config: Any) -> str:
    """A canonical JSON string identifying a config."""
    return json.dumps(config_to_dict(config), sort_keys=True)


def fail(config: Any, name: str, value: Any, allowed: str) -> None:
    """Raise the one-line ValueError: 'TD3Config.x = 3 is invalid; allowed: ...'."""
    owner = config if isinstance(config, str) else type(config).__name__
    raise ValueError(f"{owner}.{name} = {value!r} is invalid; allowed: {allowed}")


def range_text(lo: float, hi: float, lo_in: bool, hi_in: bool) -> str:
    return f"{'[' if lo_in else '('}{lo:g}, {hi:g}{']' if hi_in else ')'}"


def check_ranges(config: Any, ranges: dict[str, Range]) -> None:
    """Every concrete numeric leaf named in ``ranges`` (elementwise for arrays)
    within its range; traced leaves (a user's vmap) are the caller's to check."""
    for name, (lo, hi, lo_in, hi_in) in ranges.items():
        value = getattr(config, name)
        if isinstance(value, jax.core.Tracer):
            continue
        v = np.asarray(value, dtype=np.float64)
        ok = ~np.isnan(v) & ((v >= lo) if lo_in else (v > lo))
        ok &= (v <= hi) if hi_in else (v < hi)
        if not np.all(ok):
            fail(config, name, value, range_text(lo, hi, lo_in, hi_in))


def check_int(config: Any, name: str, lo: int, hi: float | None = None) -> None:
    """config.<name> an integer in [lo, hi] (hi None: unbounded)."""
    value = getattr(config, name)
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        fail(config, name, value, "an integer")
    if value < lo or (hi is not None and value > hi):
        fail(config, name, value, f"integers >= {lo}" if hi is None
             else f"integers in [{lo}, {hi}]")


def check_static(config: Any, *, ints: dict[str, int] | None = None,
                 flags: Iterable[str] = (), widths: Iterable[str] = (),
                 fractions: Iterable[str] = ()) -> None:
    """The static fields every learner has: ``ints`` (name -> lowest value),
    ``flags`` (True or False), ``widths`` (tuples of positive integers),
    ``fractions`` (None or a number in (0, 1]) and ``critic`` (CRITICS)."""
    for name, lo in (ints or {}).items():
        check_int(config, name, lo)
    for name in flags:
        if not isinstance(getattr(config, name), bool):
            fail(config, name, getattr(config, name), "True or False")
    for name in widths:
        sizes = getattr(config, name)
        if not isinstance(sizes, tuple) or not all(
                isinstance(s, int) and s >= 1 for s in sizes):
            fail(config, name, sizes, "a tuple of positive integers")
    for name in fractions:
        f = getattr(config, name)
        if f is not None and (isinstance(f, bool) or not isinstance(
                f, int | float) or not 0.0 < f <= 1.0):
            fail(config, name, f, "None or a number in (0, 1]")
    if config.critic not in CRITICS:
        fail(config, "critic", config.critic, " or ".join(map(repr, CRITICS)))


def check_chunk_steps(config: Any, chunk_steps: int) -> None:
    """chunk_steps must be a multiple of log_interval that divides total_steps."""
    if (not isinstance(chunk_steps, int | np.integer)
            or chunk_steps < config.log_interval
            or chunk_steps % config.log_interval
            or config.total_steps % chunk_steps):
        raise ValueError(
            f"chunk_steps = {chunk_steps!r} is invalid; allowed: a multiple of "
            f"log_interval = {config.log_interval} that divides total_steps = "
            f"{config.total_steps}")


def space_dim(space: Any, what: str) -> int:
    """The size of a one-dimensional space."""
    shape = tuple(space.shape)
    if len(shape) != 1:
        raise ValueError(f"env {what} shape {shape} must be one-dimensional")
    return int(shape[0])


def check_env_dims(config: Any, env: Env, params: Any) -> None:
    """A learner config's obs_dim / action_dim (None: the env's) against the
    env's spaces."""
    obs_dim = space_dim(env.observation_space(params), "observation_space")
    act_dim = space_dim(env.action_space(params), "action_space")
    if config.obs_dim is not None and config.obs_dim != obs_dim:
        fail(config, "obs_dim", config.obs_dim,
             f"{obs_dim} (env.observation_space shape ({obs_dim},)) or None")
    if config.action_dim is not None and config.action_dim != act_dim:
        fail(config, "action_dim", config.action_dim,
             f"{act_dim} (env.action_space shape ({act_dim},)) or None")


def check_privileged(config: Any, env: Env, params: Any) -> None:
    """critic="privileged" needs the env's critic observation, a 1-D space."""
    if not config.privileged_critic:
        return
    if not has_critic_observation(env):
        fail(config, "critic", config.critic,
             f"'symmetric' for {type(env).__name__}, which has no "
             "critic_observation / critic_observation_space; 'privileged' "
             "needs an env with both (agents/contract.py PrivilegedEnv)")
    space_dim(env.critic_observation_space(params), "critic_observation_space")


def checked_params(config: Any, kind: type,
                   checks: Iterable[Callable[[Any], None]], env: Env | None,
                   env_params: Any) -> Any:
    """The checks every learner config passes: its type, then ``checks`` (each
    ``check(config)``), then with an env its obs and action dims and its
    critic's observation; returns the env params checked against (None
    without an env)."""
    if not isinstance(config, kind):
        raise TypeError(f"expected a {kind.__name__}, got {type(config).__name__}")
    for check in checks:
        check(config)
    if env is None:
        return None
    params = env.default_params if env_params is None else env_params
    check_env_dims(config, env, params)
    check_privileged(config, env, params)
    return params
