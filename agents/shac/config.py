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

from typing import Any

from flax import struct

from agents.config_checks import (
    NON_NEGATIVE,
    POSITIVE,
    BaseLearnerConfig,
    check_chunk_steps,
    check_declared,
    checked_params,
    fail,
    leaf,
)
from agents.config_checks import static as _static
from agents.contract import Env


@struct.dataclass(kw_only=True)
class SHACConfig(BaseLearnerConfig):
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

    actor_lr: float = leaf(2e-3, POSITIVE)
    critic_lr: float = leaf(2e-3, POSITIVE)
    lam: float = leaf(0.95, (0.0, 1.0, True, False))
    target_alpha: float = leaf(0.2, (0.0, 1.0, True, False))
    grad_clip: float = leaf(1.0, POSITIVE)
    action_noise: float = leaf(0.0, NON_NEGATIVE)
    survival_scale: float = leaf(1.0, POSITIVE)
    total_steps: int = _static(65_536, at_least=1)
    num_envs: int = _static(32, at_least=1)
    horizon: int = _static(32, at_least=1)
    critic_epochs: int = _static(16, at_least=1)
    critic_minibatches: int = _static(4, at_least=1)
    log_interval: int = _static(8192, at_least=1)
    stagger_steps: int = _static(0, at_least=0)
    remat: bool = _static(True)

    @property
    def window_steps(self) -> int:
        """Env steps of one window over all envs: num_envs x horizon."""
        return self.num_envs * self.horizon

    @property
    def windows(self) -> int:
        """Windows (actor updates) of a whole run."""
        return self.total_steps // self.window_steps


def _check_combined(c: SHACConfig) -> None:
    """What ties the fields together (each field's own range is checked where
    it is declared): the windows tile a metrics row and the rows the run."""
    if c.window_steps % c.critic_minibatches:
        fail(c, "critic_minibatches", c.critic_minibatches,
             f"a divisor of num_envs x horizon = {c.window_steps}")
    if c.log_interval % c.window_steps:
        fail(c, "log_interval", c.log_interval,
             f"a multiple of num_envs x horizon = {c.window_steps}")


def validate_shac_config(config: SHACConfig, env: Env | None = None,
                         env_params: Any = None) -> None:
    """Raise ValueError naming the field, its value and the allowed range.

    Traced numeric leaves (inside a user's vmap) are skipped. With an env:
    obs_dim / action_dim against its spaces, a differentiable ``step_env`` is
    assumed (the contract), and critic="privileged" needs its critic
    observation.
    """
    checked_params(config, SHACConfig, (check_declared, _check_combined), env,
                   env_params)


def validate_shac_chunk_steps(config: SHACConfig, chunk_steps: int) -> None:
    """chunk_steps must be a multiple of log_interval that divides total_steps."""
    check_chunk_steps(config, chunk_steps)
