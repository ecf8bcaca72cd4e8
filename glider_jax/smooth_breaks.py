"""The break conditions as margins, for learners that differentiate through them.

SoaringEnv ends an episode when h < min_altitude, V_a leaves [min_airspeed,
max_airspeed] or alpha > max_alpha (env.envelope_exceeded): a hard stop whose
gradient is zero, however close a flight comes to it. ``break_margins`` gives
the signed distance to each condition of the state a step reached, in units of
a softness scale (positive inside the envelope), read from that step's info;
``SmoothBreaks(env)`` is ``env`` with that method (agents.contract.
SmoothBreaksEnv), so agents.shac weights each reward by the smooth survival
prod sigmoid(margin) of the steps before it, as the optimum (pilots.optimum,
B2) does with the same scales at its start: 5 m, 1 m/s and 1 deg.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp

from glider_jax.cues import CUE
from glider_jax.env_params import EnvParams

#: Softness scales of the margins: altitude m, airspeed m/s, alpha rad (the
#: optimum's at kappa = 1, pilots.optimum.OptimiseSettings).
SCALE_ALTITUDE = 5.0
SCALE_AIRSPEED = 1.0
SCALE_ALPHA = 1.0 * math.pi / 180.0


def break_margins(params: EnvParams, info: dict) -> jax.Array:
    """(4,) margins of a step's end state: (h - h_min) / 5 m, (V_a - V_min) / 1
    m/s, (V_max - V_a) / 1 m/s, (alpha_max - alpha) / 1 deg; info is the step's
    (SoaringEnv's: altitude m, airspeed m/s, cues_si with alpha rad)."""
    alt, vel = info["altitude"], info["airspeed"]
    alpha = info["cues_si"][..., CUE.alpha]
    return jnp.stack([(alt - params.min_altitude) / SCALE_ALTITUDE,
                      (vel - params.min_airspeed) / SCALE_AIRSPEED,
                      (params.max_airspeed - vel) / SCALE_AIRSPEED,
                      (params.max_alpha - alpha) / SCALE_ALPHA], axis=-1)


class SmoothBreaks:
    """``inner`` (SoaringEnv, CueMemory of one, VariedAirEnv, ...) with
    ``break_margins``; everything else is the inner env's own."""

    def __init__(self, inner):
        self.inner = inner

    def __getattr__(self, name: str):
        if name == "inner":  # not yet set (copy / unpickle): no recursion
            raise AttributeError(name)
        return getattr(self.inner, name)

    def __eq__(self, other: object) -> bool:
        return type(other) is type(self) and other.inner == self.inner

    def __hash__(self) -> int:
        return hash((type(self), self.inner))

    def __repr__(self) -> str:
        return f"SmoothBreaks({self.inner!r})"

    @staticmethod
    def break_margins(params: EnvParams, info: dict) -> jax.Array:
        return break_margins(params, info)
