"""What every learner's per-agent state holds (TD3's TrainState, SHAC's
SHACState): a pytree of arrays, each learner adding its own fields."""

from __future__ import annotations

from typing import Any

import jax
from flax import struct

from agents.spaces import Scaling


@struct.dataclass(kw_only=True)
class LearnerState:
    """One agent's actor, critic and target critic params, their Adam states,
    the env state(s) and current observation(s), the rng key (raw uint32 (2,)),
    env steps done, the running unscaled return of the current episode(s), and
    the Scaling of observations / actions (critic_scaling for a privileged
    critic's observation, None for a symmetric one)."""

    actor: Any
    critic: Any
    critic_target: Any
    actor_opt: Any
    critic_opt: Any
    env_state: Any
    obs: jax.Array
    key: jax.Array
    step: jax.Array
    episode_return: jax.Array
    scaling: Scaling
    critic_scaling: Scaling | None = None
