"""Parameters of the soaring task (paper sections 2.2-2.3, docs/conventions.md).

Everything one may vmap over is a pytree leaf; the time steps and the episode
length fix array shapes and loop counts, so they are static fields.
"""

from __future__ import annotations

import math

import jax
import numpy as np
from flax import struct

from glider_jax.airframe import DEG, Airframe
from glider_jax.cues import NUM_CUES
from glider_jax.updraft import GaussianUpdraft
from glider_jax.validation import check_range, check_shape

#: Bounds of the paper's action space (section 2.3.1), rad.
PAPER_PITCH_LIMIT = 10.0 * DEG
PAPER_ROLL_LIMIT = 60.0 * DEG

#: The RK4 step inside each 1 s agent step. 0.02 s keeps the closed loop's
#: 100 s episode return within 0.01 J/kg (7e-3 measured, 1e-6 of R) and the
#: position within 1 mm (0.7 mm) of a 0.002 s reference; the error falls only to
#: first order in the step because of surface saturation and the integrator clamp
#: (tests/test_integration_accuracy.py, docs/controller.md).
DEFAULT_PHYSICS_STEP = 0.02


@struct.dataclass
class EnvParams:
    """The soaring task. SI units and radians; the start heads along ``start_heading``.

    cue_mask (12,): 1 where the observation shows the live cue, 0 where it shows
    cue_fixed (12,), in observation units (a_w and tau scaled by K = 100).
    cue_noise_std (12,): sensor noise added to each live cue before it is
    observed, in the cue's SI unit (rad/s, m/s, rad; a_w in m/s^2, tau in m/s),
    a first-order Gauss-Markov process with correlation time
    cue_noise_corr_time_s (s; 0 = white, independent each agent step), drawn
    from the step key (its stationary value from the reset key). Zero by
    default: the paper's noiseless cues. The privileged critic's observation
    and info["cues_si"] stay clean.
    cue_lag_s (12,): the sensors' dynamics, a first-order lag per cue with this
    time constant in s (a variometer's is about 1-2 s), applied to the live cue
    before the noise; 0 (the default) is the paper's ideal sensor, bit for bit.
    The lag state is carried in EnvState.cue_sensed.
    remat (static): checkpoint each RK4 step of step_env (jax.checkpoint), so
    gradients through a flight keep one state per RK4 step instead of every
    intermediate; the values are the same either way (closed_loop's
    hold_setpoints). For learners that differentiate the env (SHAC).
    sampled_air (static): read the air once per RK4 step and take it linear in
    time between the samples (closed_loop's hold_setpoints) instead of at every
    RK4 stage: about 4 times fewer evaluations of the field, second order in the
    RK4 step for the air's part. For training in air whose evaluation dominates
    a step (turbulence); False (the default) is the paper's integration.
    """

    airframe: Airframe = Airframe()
    updraft: object = GaussianUpdraft()
    start_x: float = -50.0  # m north, S0 training start (paper section 2.3.4)
    start_y: float = -50.0  # m east
    start_altitude: float = 100.0  # m, paper section 2.3.4
    start_airspeed: float = 8.0  # m/s, paper section 2.3.4
    start_heading: float = 0.0  # rad, along +x (north)
    #: rad, half-width of a uniform draw around start_heading made by reset from
    #: its key; 0 = the paper's fixed start (beyond the paper, see docs).
    start_heading_spread: float = 0.0
    cue_mask: np.ndarray = struct.field(default_factory=lambda: np.ones(NUM_CUES))
    cue_fixed: np.ndarray = struct.field(default_factory=lambda: np.zeros(NUM_CUES))
    cue_noise_std: np.ndarray = struct.field(
        default_factory=lambda: np.zeros(NUM_CUES))
    cue_noise_corr_time_s: float = 0.0
    cue_lag_s: np.ndarray = struct.field(default_factory=lambda: np.zeros(NUM_CUES))
    pitch_limit: float = PAPER_PITCH_LIMIT  # rad, setpoint for action +-1
    roll_limit: float = PAPER_ROLL_LIMIT  # rad
    min_altitude: float = 20.0  # m, paper section 2.3.3
    min_airspeed: float = 6.0  # m/s
    max_airspeed: float = 30.0  # m/s
    max_alpha: float = 14.0 * DEG  # rad, paper eq. 3
    agent_step_s: float = struct.field(pytree_node=False, default=1.0)
    physics_step_s: float = struct.field(pytree_node=False,
                                         default=DEFAULT_PHYSICS_STEP)
    episode_steps: int = struct.field(pytree_node=False, default=100)
    remat: bool = struct.field(pytree_node=False, default=False)
    sampled_air: bool = struct.field(pytree_node=False, default=False)

    @property
    def substeps(self) -> int:
        """RK4 steps per agent step."""
        return int(round(self.agent_step_s / self.physics_step_s))

    def validate(self) -> EnvParams:
        """Raise ValueError naming the first bad field, its value and the range."""
        self.airframe.validate()
        _validate_field(self.updraft)
        check_range("EnvParams.pitch_limit", self.pitch_limit, low=0.0,
                    high=PAPER_PITCH_LIMIT * (1 + 1e-9), low_open=True)
        check_range("EnvParams.roll_limit", self.roll_limit, low=0.0,
                    high=PAPER_ROLL_LIMIT * (1 + 1e-9), low_open=True)
        check_shape("EnvParams.cue_mask", self.cue_mask, (NUM_CUES,))
        check_shape("EnvParams.cue_fixed", self.cue_fixed, (NUM_CUES,))
        check_mask_values("EnvParams.cue_mask", self.cue_mask)
        check_range("EnvParams.cue_fixed", self.cue_fixed, low=-1e6, high=1e6)
        check_shape("EnvParams.cue_noise_std", self.cue_noise_std, (NUM_CUES,))
        check_range("EnvParams.cue_noise_std", self.cue_noise_std, low=0.0,
                    high=100.0)
        check_range("EnvParams.cue_noise_corr_time_s", self.cue_noise_corr_time_s,
                    low=0.0, high=1e4)
        check_shape("EnvParams.cue_lag_s", self.cue_lag_s, (NUM_CUES,))
        check_range("EnvParams.cue_lag_s", self.cue_lag_s, low=0.0, high=100.0)
        self._validate_envelope()
        self._validate_timing()
        for name in ("remat", "sampled_air"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"EnvParams.{name} = {getattr(self, name)!r} is "
                                 "invalid; allowed: True or False")
        return self

    def _validate_envelope(self) -> None:
        check_range("EnvParams.min_altitude", self.min_altitude, low=0.0)
        check_range("EnvParams.min_airspeed", self.min_airspeed, low=0.0,
                    low_open=True)
        check_range("EnvParams.max_airspeed", self.max_airspeed, low=self._lo(
            self.min_airspeed), high=60.0, low_open=True)
        check_range("EnvParams.max_alpha", self.max_alpha, low=0.0,
                    high=20.0 * DEG, low_open=True)
        check_range("EnvParams.start_altitude", self.start_altitude,
                    low=self._lo(self.min_altitude), high=1e4, low_open=True)
        check_range("EnvParams.start_airspeed", self.start_airspeed,
                    low=self._lo(self.min_airspeed),
                    high=self._lo(self.max_airspeed, high=True))
        check_range("EnvParams.start_x", self.start_x, low=-1e5, high=1e5)
        check_range("EnvParams.start_y", self.start_y, low=-1e5, high=1e5)
        check_range("EnvParams.start_heading", self.start_heading,
                    low=-2 * math.pi, high=2 * math.pi)
        check_range("EnvParams.start_heading_spread", self.start_heading_spread,
                    low=0.0, high=math.pi * (1 + 1e-9))

    @staticmethod
    def _lo(value, high: bool = False) -> float | None:
        try:
            arr = np.asarray(value, dtype=np.float64)
        except TypeError:
            return None
        return float(arr.min() if high else arr.max())

    def _validate_timing(self) -> None:
        check_range("EnvParams.agent_step_s", self.agent_step_s, low=0.0, high=10.0,
                    low_open=True)
        check_range("EnvParams.physics_step_s", self.physics_step_s, low=0.0,
                    high=0.05, low_open=True)
        ratio = self.agent_step_s / self.physics_step_s
        if abs(ratio - round(ratio)) > 1e-6 * ratio:
            raise ValueError(
                f"EnvParams.physics_step_s = {self.physics_step_s:g} does not divide "
                f"agent_step_s = {self.agent_step_s:g}: the allowed values are "
                f"agent_step_s / n for a whole number n >= 1"
            )
        check_range("EnvParams.episode_steps", self.episode_steps, low=1, high=1e5)


def _validate_field(field) -> None:
    """The updraft field protocol: ``wind_ned(pos_ned, t)`` and ``updraft_bounds()``
    are required, ``validate()`` is optional (called when the field has one)."""
    for method in ("wind_ned", "updraft_bounds"):
        if not callable(getattr(field, method, None)):
            raise ValueError(
                f"EnvParams.updraft = {type(field).__name__} has no {method}(): an "
                "updraft field needs wind_ned(pos_ned, t) and updraft_bounds()")
    if callable(getattr(field, "validate", None)):
        field.validate()


#: The fields make_env_params takes in degrees (``<name>_deg``), with their
#: allowed ranges in degrees (low, high, low excluded), so a bad value is named
#: in the unit it was given in.
DEGREE_RANGES = {
    "pitch_limit": (0.0, 10.0, True),
    "roll_limit": (0.0, 60.0, True),
    "max_alpha": (0.0, 20.0, True),
    "start_heading": (-360.0, 360.0, False),
    "start_heading_spread": (0.0, 180.0, False),
}


def check_mask_values(name: str, value) -> None:
    """Raise ValueError unless every element of ``value`` is exactly 0 or 1.

    A fractional mask would blend the live cue with the fixed value, which no
    stage of the study means; the message names the field, the offending value
    and the allowed values. Tracers (inside a jit) are let through.
    """
    if isinstance(value, jax.core.Tracer):
        return
    arr = np.asarray(value, dtype=np.float64)
    bad = (arr != 0.0) & (arr != 1.0)  # NaN is bad too
    if np.any(bad):
        shown = arr[bad].flat[0]
        raise ValueError(
            f"{name} = {shown:g} is not allowed; allowed values: 0 (show "
            "cue_fixed) or 1 (show the live cue)"
        )


def make_env_params(**overrides) -> EnvParams:
    """EnvParams with the paper's defaults and ``overrides``, validated.

    Degrees are accepted at this edge as ``pitch_limit_deg``, ``roll_limit_deg``,
    ``max_alpha_deg``, ``start_heading_deg`` and ``start_heading_spread_deg``.
    """
    for name, (low, high, low_open) in DEGREE_RANGES.items():
        if f"{name}_deg" in overrides:
            value = overrides.pop(f"{name}_deg")
            check_range(f"EnvParams.{name}_deg", value, low=low, high=high,
                        low_open=low_open)
            overrides[name] = value * DEG
    return EnvParams(**overrides).validate()
