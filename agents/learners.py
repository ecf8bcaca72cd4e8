"""One entry point for both learners: TD3 (agents/td3/) for a TD3Config, SHAC
(agents/shac/) for a SHACConfig; the config's type picks the learner."""

from __future__ import annotations

from typing import Any

from agents import shac, td3
from agents.contract import Env
from agents.shac import SHACConfig, validate_shac_config
from agents.td3 import TD3Config
from agents.td3 import validate_config as validate_td3_config

LearnerConfig = TD3Config | SHACConfig
#: Learner names (as the study's spec and manifest record them) -> config type.
LEARNERS: dict[str, type] = {"td3": TD3Config, "shac": SHACConfig}


def learner_name(config: LearnerConfig) -> str:
    """'td3' or 'shac'; TypeError for any other object."""
    for name, kind in LEARNERS.items():
        if isinstance(config, kind):
            return name
    raise TypeError(f"expected a TD3Config or SHACConfig, got "
                    f"{type(config).__name__}")


def _module(config: LearnerConfig):
    return shac if learner_name(config) == "shac" else td3


def validate_config(config: LearnerConfig, env: Env | None = None,
                    env_params: Any = None) -> None:
    """The learner's checks: ValueError naming the field, its value and the
    allowed range, before anything compiles."""
    if learner_name(config) == "shac":
        validate_shac_config(config, env, env_params)
    else:
        validate_td3_config(config, env, env_params)


def make_train(config: LearnerConfig, env: Env, env_params: Any):
    """train(key) -> (state, metrics) of the config's learner."""
    return _module(config).make_train(config, env, env_params)


def make_train_chunks(config: LearnerConfig, env: Env, env_params: Any,
                      chunk_steps: int):
    """(init, run_chunk, n_chunks) of the config's learner."""
    return _module(config).make_train_chunks(config, env, env_params, chunk_steps)
