"""SHAC (Xu et al. 2022), learning through the simulator's gradients, one room
of agents:

- config.py: SHACConfig and its checks (agents/config_checks.py);
- loop.py: make_train / make_train_chunks, the windows of backprop under
  lax.scan.
"""

from agents.shac.config import (
           SHACConfig,
           validate_shac_chunk_steps,
           validate_shac_config,
)
from agents.shac.loop import SHACState, make_train, make_train_chunks

__all__ = ["SHACConfig", "SHACState", "make_train", "make_train_chunks",
           "validate_shac_chunk_steps", "validate_shac_config"]
