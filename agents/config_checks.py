"""What every learner's config shares (TD3Config, SHACConfig): the fields both
have (BaseLearnerConfig), how a field declares what it allows, the plain-JSON form,
and the one-line checks that refuse a bad value before anything compiles, naming
the config's field, its value and what is allowed.

A field says what it allows where it is declared: ``leaf(default, range)`` for a
vmappable number, ``static(default, at_least=..., fraction=...)`` for a static
one; a bool default makes a flag and a tuple default a list of widths.
``check_declared`` checks them all; a learner's own checks add only what ties its
fields together. Nothing here knows a learner.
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


def leaf(default: float, allowed: Range) -> Any:
    """A numeric config leaf (vmappable) and the range it allows."""
    return struct.field(default=default, metadata={"allowed": allowed})


def static(default: Any, *, at_least: int | None = None,
           fraction: bool = False) -> Any:
    """A static config field: part of the compiled program, not a vmappable leaf.

    at_least: an integer of at least this; fraction: None or a number in (0, 1].
    """
    meta: dict[str, Any] = {}
    if at_least is not None:
        meta["at_least"] = at_least
    if fraction:
        meta["fraction"] = True
    return struct.field(pytree_node=False, default=default, metadata=meta)


@struct.dataclass(kw_only=True)
class BaseLearnerConfig:
    """The fields every learner's config has (each learner's docstring says what
    they mean to it): gamma (discount per env step), reward_scale (rewards times
    it in the losses; reported returns unscaled), total_steps (env steps per
    agent), actor_hidden / critic_hidden (MLP widths), normalize_obs, obs_dim /
    action_dim (None: the env's), log_interval (env steps per metrics row),
    critic (CRITICS), lr_final_fraction (None or the fraction the step sizes
    fall to)."""

    gamma: float = leaf(0.99, (0.0, 1.0, True, True))
    reward_scale: float = leaf(1.0, POSITIVE)
    total_steps: int = static(20_000, at_least=1)
    actor_hidden: tuple[int, ...] = static((64, 64))
    critic_hidden: tuple[int, ...] = static((64, 64))
    normalize_obs: bool = static(True)
    obs_dim: int | None = static(None)
    action_dim: int | None = static(None)
    log_interval: int = static(1000, at_least=1)
    critic: str = static("symmetric")
    lr_final_fraction: float | None = static(None, fraction=True)

    @property
    def privileged_critic(self) -> bool:
        """Whether the critics see the env's critic observation."""
        return self.critic == "privileged"

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form (traced leaves as "<traced>", arrays as lists); every
        field is written, a reader of older configs fills in the newer ones
        (sweeps.storage.schema.migrate_config for a run folder)."""
        return config_to_dict(self)

    def fingerprint(self) -> str:
        """A canonical JSON string identifying this configuration."""
        return fingerprint(self)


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


def check_declared(config: Any) -> None:
    """Every field against what its declaration allows: leaves in their range
    (check_ranges), integers at their least, fractions None or in (0, 1], flags
    True or False, widths tuples of positive integers; ``critic`` in CRITICS."""
    fields = dataclasses.fields(config)
    check_ranges(config, {f.name: f.metadata["allowed"] for f in fields
                          if "allowed" in f.metadata})
    for f in fields:
        value = getattr(config, f.name)
        if "at_least" in f.metadata:
            check_int(config, f.name, f.metadata["at_least"])
        elif f.metadata.get("fraction") and value is not None and (
                isinstance(value, bool) or not isinstance(value, int | float)
                or not 0.0 < value <= 1.0):
            fail(config, f.name, value, "None or a number in (0, 1]")
        elif isinstance(f.default, bool) and not isinstance(value, bool):
            fail(config, f.name, value, "True or False")
        elif isinstance(f.default, tuple) and (not isinstance(value, tuple) or not all(
                isinstance(s, int) and s >= 1 for s in value)):
            fail(config, f.name, value, "a tuple of positive integers")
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
    ``check(config)``), total_steps a multiple of log_interval, then with an env
    its obs and action dims and its critic's observation; returns the env
    params checked against (None without an env)."""
    if not isinstance(config, kind):
        raise TypeError(f"expected a {kind.__name__}, got {type(config).__name__}")
    for check in checks:
        check(config)
    if config.total_steps % config.log_interval:
        fail(config, "total_steps", config.total_steps,
             f"a multiple of log_interval = {config.log_interval}")
    if env is None:
        return None
    params = env.default_params if env_params is None else env_params
    check_env_dims(config, env, params)
    check_privileged(config, env, params)
    return params
