"""Hand-written TD3 (Fujimoto et al. 2018) in Flax for batches of agents.

Generic over environments with the gymnax 1.x contract (reset, step with
auto-reset and info["final_observation"], step_env, default_params, Box spaces);
an env may also give the critics an observation of their own (PrivilegedEnv).
"""

from agents.buffer import ReplayBuffer, buffer_nbytes
from agents.checkpoint import (
    CheckpointError,
    read_meta,
    restore_checkpoint,
    save_checkpoint,
)
from agents.config import TD3Config, stack_configs
from agents.contract import Env, PrivilegedEnv, has_critic_observation
from agents.evaluate import Policy, act, evaluate, evaluate_batch, policy_of
from agents.td3 import TrainState
from agents.train import make_train, make_train_chunks
from agents.validate import validate_config

__all__ = [
    "CheckpointError",
    "Env",
    "ReplayBuffer",
    "Policy",
    "PrivilegedEnv",
    "TD3Config",
    "act",
    "evaluate",
    "evaluate_batch",
    "has_critic_observation",
    "policy_of",
    "read_meta",
    "restore_checkpoint",
    "save_checkpoint",
    "stack_configs",
    "TrainState",
    "buffer_nbytes",
    "make_train",
    "make_train_chunks",
    "validate_config",
]
