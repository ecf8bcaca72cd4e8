"""glider_jax: a pure-JAX 6-DOF glider, its attitude controller, updrafts and the
soaring environment of Zheng et al. ("Efficient sensorimotor cues for training a
glider to soar autonomously"). Pure functions: jit, vmap and grad apply throughout.
"""

from glider_jax.airframe import Airframe
from glider_jax.allen import AllenUpdraft
from glider_jax.condition_env import ConditionEnv
from glider_jax.cues import CUE_NAMES, CUE_UNITS, NUM_CUES
from glider_jax.env import (
    CRITIC_EXTRAS,
    Box,
    EnvState,
    SoaringEnv,
    cue_mask_from_names,
)
from glider_jax.env_params import EnvParams, make_env_params
from glider_jax.flight import simulate_open_loop
from glider_jax.memory import CueMemory
from glider_jax.shear import ShearedWind
from glider_jax.state import FlightState
from glider_jax.thermals import GedeonUpdraft, ThermalField, WithWind
from glider_jax.trim import trim_glide
from glider_jax.turbulence import VonKarmanTurbulence, von_karman_turbulence
from glider_jax.updraft import GaussianUpdraft, StillAir, UniformWind

__all__ = [
    "CRITIC_EXTRAS",
    "CUE_NAMES",
    "CUE_UNITS",
    "NUM_CUES",
    "Airframe",
    "AllenUpdraft",
    "Box",
    "ConditionEnv",
    "CueMemory",
    "EnvParams",
    "EnvState",
    "FlightState",
    "GaussianUpdraft",
    "GedeonUpdraft",
    "SoaringEnv",
    "StillAir",
    "ThermalField",
    "UniformWind",
    "VonKarmanTurbulence",
    "ShearedWind",
    "WithWind",
    "cue_mask_from_names",
    "simulate_open_loop",
    "make_env_params",
    "trim_glide",
    "von_karman_turbulence",
]
