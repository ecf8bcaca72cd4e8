"""Hand-written TD3 (Fujimoto et al. 2018) in Flax for batches of agents, and
SHAC (Xu et al. 2022), which learns through a differentiable env's gradients;
``make_train`` / ``make_train_chunks`` / ``validate_config`` pick the learner by
the config's type (TD3Config or SHACConfig).

Generic over environments with agents' contract (agents/contract.py:
gymnasium's terminated / truncated in gymnax's functional style: reset, step
with auto-reset and info["final_observation"], step_env, default_params, Box
spaces);
an env may also give the critics an observation of their own (PrivilegedEnv).
``from_gymnax`` adapts a gymnax 1.x environment to that contract.
"""

from agents.checkpoint import (
    CheckpointError,
    read_meta,
    restore_checkpoint,
    save_checkpoint,
)
from agents.contract import (
    Env,
    PrivilegedEnv,
    SmoothBreaksEnv,
    has_break_margins,
    has_critic_observation,
)
from agents.evaluate import Policy, act, evaluate, evaluate_batch, policy_of
from agents.gymnax_adapter import GymnaxEnv, from_gymnax
from agents.learners import (
    LEARNERS,
    learner_name,
    make_train,
    make_train_chunks,
    validate_config,
)
from agents.shac.config import SHACConfig
from agents.shac.loop import SHACState
from agents.td3.config import TD3Config, stack_configs
from agents.td3.replay import Replay, replay_nbytes
from agents.td3.update import TrainState

__all__ = [
    "CheckpointError",
    "Env",
    "GymnaxEnv",
    "LEARNERS",
    "Replay",
    "Policy",
    "PrivilegedEnv",
    "SHACConfig",
    "SHACState",
    "SmoothBreaksEnv",
    "TD3Config",
    "act",
    "evaluate",
    "evaluate_batch",
    "from_gymnax",
    "has_break_margins",
    "has_critic_observation",
    "learner_name",
    "policy_of",
    "read_meta",
    "restore_checkpoint",
    "save_checkpoint",
    "stack_configs",
    "TrainState",
    "replay_nbytes",
    "make_train",
    "make_train_chunks",
    "validate_config",
]
