"""TD3 configuration: a frozen pytree whose numeric hyper-parameters are leaves.

Shapes, sizes and counts are static (``pytree_node=False``) so the compiled program
depends on them; the float hyper-parameters are leaves, so ``jax.vmap`` can map over
a batch of them (call ``make_train`` inside the mapped function).
"""

from __future__ import annotations

import dataclasses

import jax
import numpy as np
from flax import struct

from agents.config_checks import NON_NEGATIVE, POSITIVE, BaseLearnerConfig, leaf
from agents.config_checks import static as _static


@struct.dataclass(kw_only=True)
class TD3Config(BaseLearnerConfig):
    """TD3 hyper-parameters (defaults: TD3 paper / CleanRL / sbx).

    Numeric leaves (vmappable): learning_rate (actor and critic Adam step size),
    gamma (discount per env step), tau (Polyak rate of eq. 11), policy_noise and
    noise_clip (target smoothing noise std and clip, eq. 7, in normalised action
    units, i.e. fractions of the half action range), exploration_noise (Gaussian
    std in the same units), reward_scale (rewards are multiplied by it before they
    are stored; returns reported are unscaled).

    Static: total_steps (environment steps per agent), buffer_size (transitions
    per agent), batch_size, learning_starts (uniform-random warm-up steps without
    updates; None = total_steps / 20 clipped to [1000, 5000] and to at most a
    quarter of total_steps), policy_delay (critic updates per actor/target
    update), actor_hidden / critic_hidden (MLP widths), normalize_obs (scale
    observations by the observation space's finite bounds), obs_dim / action_dim
    (None = take from the env; set, they must match it), log_interval (env steps
    per metrics row), matmul_dtype ("float32" or "bfloat16": the operand type of
    the networks' matmuls; params, Adam states, accumulation and everything
    else stay float32), critic ("symmetric": the critics see the actor's
    observation; "privileged": they see the env's critic observation, an
    asymmetric actor-critic after Pinto et al. 2018, see agents/contract.py;
    the actor, and so the flying policy, still sees only its observation),
    lr_final_fraction (None: a constant learning rate; a number in (0, 1]: the
    rate falls linearly over the updates from learning_rate to this fraction of
    it, optax.linear_schedule), update_every (environment steps per critic
    update: 1 updates after every 1 s step; 2 is the paper's "update interval
    ... is 2 s", section 2.3.4, and halves the update cost per env step),
    actor ("mlp": an MLP of the window, frame stacking; "gru": a GRU of
    actor_gru_width units over the window's frames, oldest first, then the
    MLP; agents.networks.RecurrentActor).
    """

    learning_rate: float = leaf(3e-4, POSITIVE)
    tau: float = leaf(0.005, (0.0, 1.0, False, True))
    policy_noise: float = leaf(0.2, NON_NEGATIVE)
    noise_clip: float = leaf(0.5, NON_NEGATIVE)
    exploration_noise: float = leaf(0.1, NON_NEGATIVE)
    buffer_size: int = _static(100_000, at_least=1)
    batch_size: int = _static(256, at_least=1)
    learning_starts: int | None = _static(None)
    policy_delay: int = _static(2, at_least=1)
    matmul_dtype: str = _static("float32")
    update_every: int = _static(1, at_least=1)
    history_frames: int = _static(0)
    history_last_action: bool = _static(False)
    final_capacity: int | None = _static(None)
    actor: str = _static("mlp")
    actor_gru_width: int = _static(64, at_least=1)

    @property
    def warmup_steps(self) -> int:
        """The resolved number of uniform-random warm-up steps."""
        if self.learning_starts is not None:
            return int(self.learning_starts)
        auto = min(max(self.total_steps // 20, 1000), 5000)
        return min(auto, self.total_steps // 4)

    @property
    def replay_capacity(self) -> int:
        """Steps the replay holds: min(buffer_size, total_steps)."""
        return min(self.buffer_size, self.total_steps)


def stack_configs(configs: list[TD3Config]) -> TD3Config:
    """One config whose numeric leaves are stacked along a new leading axis.

    All configs must share their static fields; vmap over the result (calling
    make_train inside the mapped function) trains one agent per entry.
    """
    statics = {c.replace(**_zero_leaves()) for c in configs}
    if len(statics) != 1:
        raise ValueError("stack_configs: the configs differ in static fields")
    return jax.tree.map(lambda *x: np.stack([np.asarray(v, np.float32) for v in x]),
                        *configs)


def _zero_leaves() -> dict[str, float]:
    names = [f.name for f in dataclasses.fields(TD3Config)
             if f.metadata.get("pytree_node", True)]
    return dict.fromkeys(names, 0.0)
