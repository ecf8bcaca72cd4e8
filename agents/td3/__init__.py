"""TD3 (Fujimoto et al. 2018) for batches of agents, one room of agents:

- config.py: TD3Config, a frozen pytree (vmappable leaves, static shapes);
- validate.py: its checks, before anything compiles (agents/config_checks.py);
- replay.py: the replay that stores each step once and rebuilds the policy's
  window at sampling;
- update.py: the networks' state and the update maths (eqs. 7-11);
- loop.py: make_train / make_train_chunks, the whole loop under lax.scan.
"""

from agents.td3.config import TD3Config, stack_configs
from agents.td3.loop import make_train, make_train_chunks
from agents.td3.replay import Replay, Transition, replay_nbytes
from agents.td3.update import TrainState
from agents.td3.validate import validate_chunk_steps, validate_config

__all__ = ["Replay", "TD3Config", "TrainState", "Transition", "make_train",
           "make_train_chunks", "replay_nbytes", "stack_configs",
           "validate_chunk_steps", "validate_config"]
