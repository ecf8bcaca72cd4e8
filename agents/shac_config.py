"""SHAC configuration: a frozen pytree (numeric leaves vmappable, shapes static)
and its checks, which refuse a bad value with one line before anything compiles.

Defaults follow Xu et al. 2022 ("Accelerated Policy Learning with Parallel
Differentiable Simulation", ICLR; the NVlabs DiffRL configs): horizon 32, actor
and critic Adam step 2e-3 with Adam betas (0.7, 0.95), gradient-norm clip 1.0,
TD(lambda) with lambda 0.95 and gamma 0.99, 16 critic epochs of 4 minibatches
per window, the target critic keeping 0.2 of its old weights per window. Brax's
APG (brax/training/agents/apg) uses the same horizon, clip and Adam betas.
"""

from __future__ import annotations

import json
import math
from typing import Any

import jax
import numpy as np
from flax import struct

from agents.config import config_to_dict
from agents.contract import Env, has_critic_observation
from agents.validate import checked_params


def _static(default: Any) -> Any:
    return struct.field(pytree_node=False, default=default)


@struct.dataclass
class SHACConfig:
    """Short-horizon actor-critic hyper-parameters.

    Numeric leaves (vmappable): actor_lr, critic_lr (Adam step sizes), gamma
    (discount per env step), lam (TD(lambda)), target_alpha (share of the old
    target critic kept at each window's update: target <- alpha target + (1 -
    alpha) critic), grad_clip (the actor gradient's global L2 norm is clipped to
    it), reward_scale (rewards times it in the losses; reported returns are
    unscaled), action_noise (std of Gaussian noise added to the actor's action
    in training, in normalised action units, reparameterised so gradients pass),
    survival_scale (multiplier of the softness of the break conditions, for an
    env with ``break_margins``: each step's survival weight is the product of
    sigmoid(margin / survival_scale) over its margins).

    Static: total_steps (env steps per agent, all its envs together), num_envs
    (envs per agent, vmapped), horizon (env steps per window of backprop),
    critic_epochs and critic_minibatches (critic passes over each window's
    num_envs x horizon states), actor_hidden / critic_hidden (MLP widths; the
    actor is agents.networks.Actor, as TD3's), normalize_obs, obs_dim /
    action_dim (None = from the env), log_interval (env steps per metrics row,
    a multiple of num_envs x horizon), critic ("symmetric" or "privileged", as
    in TD3Config), lr_final_fraction (None: constant step sizes; a number in
    (0, 1]: both fall linearly over the windows to this fraction), stagger_steps
    (before training, env i takes a uniform draw in [0, stagger_steps) of
    forward-only steps so the envs' episodes are out of phase; not counted in
    total_steps), remat (jax.checkpoint each env step: the backward pass keeps
    one env state per step instead of every intermediate).
    """

    actor_lr: float = 2e-3
    critic_lr: float = 2e-3
    gamma: float = 0.99
    lam: float = 0.95
    target_alpha: float = 0.2
    grad_clip: float = 1.0
    reward_scale: float = 1.0
    action_noise: float = 0.0
    survival_scale: float = 1.0
    total_steps: int = _static(65_536)
    num_envs: int = _static(32)
    horizon: int = _static(32)
    critic_epochs: int = _static(16)
    critic_minibatches: int = _static(4)
    actor_hidden: tuple[int, ...] = _static((64, 64))
    critic_hidden: tuple[int, ...] = _static((64, 64))
    normalize_obs: bool = _static(True)
    obs_dim: int | None = _static(None)
    action_dim: int | None = _static(None)
    log_interval: int = _static(8192)
    critic: str = _static("symmetric")
    lr_final_fraction: float | None = _static(None)
    stagger_steps: int = _static(0)
    remat: bool = _static(True)

    @property
    def window_steps(self) -> int:
        """Env steps of one window over all envs: num_envs x horizon."""
        return self.num_envs * self.horizon

    @property
    def windows(self) -> int:
        """Windows (actor updates) of a whole run."""
        return self.total_steps // self.window_steps

    @property
    def privileged_critic(self) -> bool:
        return self.critic == "privileged"

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form (traced leaves as "<traced>", arrays as lists)."""
        return config_to_dict(self)

    def fingerprint(self) -> str:
        return json.dumps(self.to_dict(), sort_keys=True)


CRITICS = ("symmetric", "privileged")
# field -> (low, high, low_inclusive, high_inclusive)
_RANGES: dict[str, tuple[float, float, bool, bool]] = {
    "actor_lr": (0.0, math.inf, False, False),
    "critic_lr": (0.0, math.inf, False, False),
    "gamma": (0.0, 1.0, True, True),
    "lam": (0.0, 1.0, True, False),
    "target_alpha": (0.0, 1.0, True, False),
    "grad_clip": (0.0, math.inf, False, False),
    "reward_scale": (0.0, math.inf, False, False),
    "action_noise": (0.0, math.inf, True, False),
    "survival_scale": (0.0, math.inf, False, False),
}


def _fail(name: str, value: Any, allowed: str) -> None:
    raise ValueError(f"SHACConfig.{name} = {value!r} is invalid; allowed: {allowed}")


def _check_numeric(config: SHACConfig) -> None:
    """Every concrete numeric leaf (elementwise for arrays) within _RANGES."""
    for name, (lo, hi, lo_in, hi_in) in _RANGES.items():
        value = getattr(config, name)
        if isinstance(value, jax.core.Tracer):
            continue  # mapped hyper-parameters: the caller checks them unbatched
        v = np.asarray(value, dtype=np.float64)
        ok = ~np.isnan(v) & ((v >= lo) if lo_in else (v > lo))
        ok &= (v <= hi) if hi_in else (v < hi)
        if not np.all(ok):
            _fail(name, value, f"{'[' if lo_in else '('}{lo:g}, {hi:g}"
                               f"{']' if hi_in else ')'}")


def _check_int(name: str, value: Any, lo: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        _fail(name, value, "an integer")
    if value < lo:
        _fail(name, value, f"integers >= {lo}")


def _check_sizes(c: SHACConfig) -> None:
    """Counts are positive integers and the windows tile rows, rows the run."""
    for name in ("num_envs", "horizon", "critic_epochs", "critic_minibatches",
                 "total_steps", "log_interval"):
        _check_int(name, getattr(c, name), 1)
    _check_int("stagger_steps", c.stagger_steps, 0)
    if c.window_steps % c.critic_minibatches:
        _fail("critic_minibatches", c.critic_minibatches,
              f"a divisor of num_envs x horizon = {c.window_steps}")
    if c.log_interval % c.window_steps:
        _fail("log_interval", c.log_interval,
              f"a multiple of num_envs x horizon = {c.window_steps}")
    if c.total_steps % c.log_interval:
        _fail("total_steps", c.total_steps,
              f"a multiple of log_interval = {c.log_interval}")


def _check_static(c: SHACConfig) -> None:
    """The static fields: sizes, schedule, critic kind, flags, widths."""
    _check_sizes(c)
    fraction = c.lr_final_fraction
    if fraction is not None and (isinstance(fraction, bool) or not isinstance(
            fraction, int | float) or not 0.0 < fraction <= 1.0):
        _fail("lr_final_fraction", fraction, "None or a number in (0, 1]")
    if c.critic not in CRITICS:
        _fail("critic", c.critic, " or ".join(map(repr, CRITICS)))
    for name in ("normalize_obs", "remat"):
        if not isinstance(getattr(c, name), bool):
            _fail(name, getattr(c, name), "True or False")
    for name in ("actor_hidden", "critic_hidden"):
        sizes = getattr(c, name)
        if not isinstance(sizes, tuple) or not all(
                isinstance(s, int) and s >= 1 for s in sizes):
            _fail(name, sizes, "a tuple of positive integers")


def validate_shac_config(config: SHACConfig, env: Env | None = None,
                         env_params: Any = None) -> None:
    """Raise ValueError naming the field, its value and the allowed range.

    Traced numeric leaves (inside a user's vmap) are skipped. With an env:
    obs_dim / action_dim against its spaces, a differentiable ``step_env`` is
    assumed (the contract), and critic="privileged" needs its critic
    observation.
    """
    checked_params(config, SHACConfig, (_check_numeric, _check_static), env,
                   env_params)
    if env is not None and config.privileged_critic and not has_critic_observation(
            env):
        _fail("critic", config.critic,
              f"'symmetric' for {type(env).__name__}, which has no "
              "critic_observation (agents/contract.py PrivilegedEnv)")


def validate_shac_chunk_steps(config: SHACConfig, chunk_steps: int) -> None:
    """chunk_steps must be a multiple of log_interval that divides total_steps."""
    if (not isinstance(chunk_steps, int | np.integer)
            or chunk_steps < config.log_interval
            or chunk_steps % config.log_interval
            or config.total_steps % chunk_steps):
        raise ValueError(
            f"chunk_steps = {chunk_steps!r} is invalid; allowed: a multiple of "
            f"log_interval = {config.log_interval} that divides total_steps = "
            f"{config.total_steps}")
