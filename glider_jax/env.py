"""SoaringEnv: the paper's soaring task with the gymnax 1.x contract.

``reset(key, params) -> (obs, state)``;
``step(key, state, action, params) -> (obs, state, reward, terminated, truncated,
info)`` auto-resets; as in gymnax 1.x, ``info["final_observation"]`` keeps the
observation reached before the reset and ``info["terminated"]`` /
``info["truncated"]`` repeat the flags. ``step_env`` is the same step without the
reset, for gradients.

Action in [-1, 1]^2 -> (pitch, roll) setpoints times (pitch_limit, roll_limit), held
for one agent step (1 s) by the PI-feedforward controller. Reward (eq. 12): specific
energy gain g (h_t - h_{t-1}) + (V_t^2 - V_{t-1}^2) / 2 in J/kg, V the airspeed.
Terminated: h < 20 m, V < 6 m/s, V > 30 m/s or alpha > 14 deg (or a non-finite
state); truncated at 100 s.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from glider_jax.closed_loop import hold_setpoints, zero_integral
from glider_jax.cues import (
    CUE,
    NUM_CUES,
    cue_bounds,
    cue_index,
    cues_si,
    scale_cues,
)
from glider_jax.env_params import EnvParams
from glider_jax.state import FlightState, ned_to_body_vector


@struct.dataclass
class EnvState:
    """Flight state, controller integrals (2,) in rad s, and the agent step count."""

    flight: FlightState
    integral: jax.Array
    step: jax.Array


@struct.dataclass
class Box:
    """A box-shaped space: ``low <= x <= high`` elementwise, of ``shape``."""

    low: jax.Array
    high: jax.Array
    shape: tuple[int, ...] = struct.field(pytree_node=False)
    dtype: Any = struct.field(pytree_node=False, default=jnp.float32)

    def contains(self, x: jax.Array) -> jax.Array:
        return jnp.all((x >= self.low) & (x <= self.high))

    def sample(self, key: jax.Array) -> jax.Array:
        return jax.random.uniform(key, self.shape, self.dtype, self.low, self.high)


def start_state(params: EnvParams) -> FlightState:
    """Wings level, theta = 0, air-relative velocity start_airspeed along body x."""
    dtype = jnp.result_type(float)
    zero = jnp.zeros((), dtype)
    pos = jnp.stack([params.start_x + zero, params.start_y + zero,
                     -params.start_altitude + zero])
    euler = jnp.stack([zero, zero, params.start_heading + zero])
    wind_body = ned_to_body_vector(euler, params.updraft.wind_ned(pos, zero))
    vel_air = jnp.stack([params.start_airspeed + zero, zero, zero])
    return FlightState(pos_ned=pos, vel_body=vel_air + wind_body, euler=euler,
                       rates=jnp.zeros(3, dtype))


def specific_energy(params: EnvParams, altitude: jax.Array, airspeed: jax.Array):
    """g h + V_a^2 / 2 in J/kg (eq. 12; the paper's reward uses the airspeed V_a).

    altitude m, airspeed m/s; the one definition the env's reward and the optimum
    both use."""
    return params.airframe.gravity * altitude + 0.5 * airspeed ** 2


def envelope_exceeded(params: EnvParams, altitude: jax.Array, airspeed: jax.Array,
                      alpha: jax.Array) -> jax.Array:
    """The paper's break conditions (section 2.3.3, eq. 3): h < min_altitude m,
    V_a outside [min_airspeed, max_airspeed] m/s or alpha > max_alpha rad."""
    return ((altitude < params.min_altitude)
            | (airspeed < params.min_airspeed)
            | (airspeed > params.max_airspeed)
            | (alpha > params.max_alpha))


class SoaringEnv:
    """The paper's soaring task; see the module docstring for the contract."""

    num_actions = 2

    # Stateless: every instance is the same environment, so caches keyed on it
    # (compiled rollouts, lru_cache) are shared between instances.
    def __eq__(self, other: object) -> bool:
        return type(other) is type(self)

    def __hash__(self) -> int:
        return hash(type(self))

    @property
    def default_params(self) -> EnvParams:
        return EnvParams().validate()

    def observation_space(self, params: EnvParams) -> Box:
        low, high = cue_bounds(params.airframe, params.updraft, params.max_airspeed)
        return Box(low=low, high=high, shape=(NUM_CUES,), dtype=low.dtype)

    def action_space(self, params: EnvParams) -> Box:
        dtype = jnp.result_type(float)
        return Box(low=-jnp.ones(2, dtype), high=jnp.ones(2, dtype), shape=(2,),
                   dtype=dtype)

    def observe(self, params: EnvParams, cues: jax.Array) -> jax.Array:
        """Live cue where cue_mask is set, cue_fixed elsewhere (obs units)."""
        live = scale_cues(cues)
        mask = jnp.asarray(params.cue_mask, live.dtype)
        return mask * live + (1.0 - mask) * jnp.asarray(params.cue_fixed, live.dtype)

    def cues(self, params: EnvParams, state: EnvState) -> jax.Array:
        """The 12 live cues (12,) in SI units for one glider."""
        t = state.step * params.agent_step_s
        return cues_si(params.airframe, params.updraft, state.flight,
                       jnp.asarray(t, state.flight.pos_ned.dtype))

    def reset(self, key: jax.Array, params: EnvParams | None = None):
        """Start state; the heading is drawn within +-start_heading_spread (rad)."""
        params = self.default_params if params is None else params.validate()
        offset = jax.random.uniform(key, (), jnp.result_type(float), -1.0, 1.0)
        params = params.replace(start_heading=params.start_heading
                                + offset * params.start_heading_spread)
        flight = start_state(params)
        state = EnvState(flight=flight, integral=zero_integral(flight.pos_ned),
                         step=jnp.zeros((), jnp.int32))
        return self.observe(params, self.cues(params, state)), state

    def step_env(self, key, state: EnvState, action, params: EnvParams | None = None):
        """One agent step without auto-reset: (obs, state, r, term, trunc, info)."""
        params = self.default_params if params is None else params.validate()
        dtype = state.flight.pos_ned.dtype
        action = jnp.clip(jnp.asarray(action, dtype), -1.0, 1.0)
        setpoints = action * jnp.stack([params.pitch_limit, params.roll_limit]
                                       ).astype(dtype)
        cues_before = self.cues(params, state)
        t0 = jnp.asarray(state.step * params.agent_step_s, dtype)
        flight, integral = hold_setpoints(
            params.airframe, params.updraft, state.flight, state.integral, t0,
            setpoints, dt=params.agent_step_s / params.substeps,
            substeps=params.substeps,
        )
        new_state = EnvState(flight=flight, integral=integral, step=state.step + 1)
        cues = self.cues(params, new_state)
        reward = (specific_energy(params, flight.altitude, cues[CUE.V_a])
                  - specific_energy(params, state.flight.altitude,
                                    cues_before[CUE.V_a]))
        terminated = self.is_terminal(params, cues, flight) | ~jnp.isfinite(reward)
        truncated = (new_state.step >= params.episode_steps) & ~terminated
        reward = jnp.where(jnp.isfinite(reward), reward, 0.0)
        info = self._info(params, cues, flight, setpoints, new_state)
        return (self.observe(params, cues), new_state, reward, terminated, truncated,
                info)

    def step(self, key, state: EnvState, action, params: EnvParams | None = None):
        """One agent step; resets when the episode ends (gymnax auto-reset)."""
        params = self.default_params if params is None else params
        key_step, key_reset = jax.random.split(key)
        obs, new_state, reward, terminated, truncated, info = self.step_env(
            key_step, state, action, params
        )
        obs_reset, state_reset = self.reset(key_reset, params)
        done = terminated | truncated
        info = dict(info, final_observation=obs, terminated=terminated,
                    truncated=truncated)
        state_out = jax.tree.map(lambda r, s: jnp.where(done, r, s), state_reset,
                                 new_state)
        obs_out = jnp.where(done, obs_reset, obs)
        return obs_out, state_out, reward, terminated, truncated, info

    @staticmethod
    def is_terminal(params: EnvParams, cues: jax.Array, flight: FlightState):
        """Break conditions (envelope_exceeded) on SI cues (12,), or a non-finite
        cue."""
        return (envelope_exceeded(params, flight.altitude, cues[CUE.V_a],
                                  cues[CUE.alpha])
                | ~jnp.all(jnp.isfinite(cues)))

    @staticmethod
    def _info(params, cues, flight, setpoints, state) -> dict[str, jax.Array]:
        return {
            "cues": scale_cues(cues),
            "cues_si": cues,
            "altitude": flight.altitude,
            "airspeed": cues[CUE.V_a],
            "pos_ned": flight.pos_ned,
            "euler": flight.euler,
            "setpoints": setpoints,
            "time": state.step * params.agent_step_s,
        }


def cue_mask_from_names(names) -> np.ndarray:
    """A (12,) 0/1 mask with the named cues live."""
    mask = np.zeros(NUM_CUES)
    for name in names:
        mask[cue_index(name)] = 1.0
    return mask
