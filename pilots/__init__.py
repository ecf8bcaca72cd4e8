"""Pilots that fly the simulator without learning: the study's yardsticks.

- ``pilots.optimum`` (B2): the reachable bound, open-loop setpoints optimised by
  gradient ascent through the simulator.
- ``pilots.thermalling`` (B3): a classical thermalling pilot (ArduPilot's 4-state
  EKF and circling) behind a pure ``init`` / ``act`` interface.

Both fly through agents.acting, the one rollout primitive; they read the simulator
(glider_jax) and nothing of the learner.
"""

from pilots.optimum import OptimumResult, optimise_episode, optimise_starts
from pilots.thermalling import ThermallingPilot, fly_pilot

__all__ = [
    "OptimumResult",
    "ThermallingPilot",
    "fly_pilot",
    "optimise_episode",
    "optimise_starts",
]
