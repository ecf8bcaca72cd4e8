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

For an asymmetric actor-critic (agents' ``TD3Config(critic="privileged")``) the env
also gives a critic observation, used only in training: ``critic_observation(
params, state)`` holds the 12 cues unmasked (observation units) and the extras
chosen by ``SoaringEnv(critic_extras=...)`` (``CRITIC_EXTRAS``), with
``critic_observation_space(params)``; ``step`` puts the one of the pre-reset state
in ``info["final_critic_observation"]``. The actor's observation is untouched.
"""

from __future__ import annotations

from typing import Any

import chex
import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from glider_jax.closed_loop import hold_setpoints, zero_integral
from glider_jax.controller import integral_limits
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
    """Flight state, controller integrals (2,) in rad s, the agent step count,
    the sensor noise on the 12 cues and the sensors' lagged reading of the 12 cues
    (SI units; zeros without noise; the live cues without lag)."""

    flight: FlightState
    integral: jax.Array
    step: jax.Array
    cue_noise: jax.Array = struct.field(
        default_factory=lambda: np.zeros(NUM_CUES, np.float32))
    cue_sensed: jax.Array = struct.field(
        default_factory=lambda: np.zeros(NUM_CUES, np.float32))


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


def _centre_ahead(params: EnvParams, state: EnvState) -> jax.Array:
    """The updraft centre seen from the glider (2,), m: (ahead, to the right)
    along the heading; zeros for a field without a centre (x_c, y_c)."""
    field, f = params.updraft, state.flight
    dtype = f.pos_ned.dtype
    if not (hasattr(field, "x_c") and hasattr(field, "y_c")):
        return jnp.zeros(2, dtype)
    dx = jnp.asarray(field.x_c, dtype) - f.pos_ned[0]
    dy = jnp.asarray(field.y_c, dtype) - f.pos_ned[1]
    c, s = jnp.cos(f.euler[2]), jnp.sin(f.euler[2])
    return jnp.stack([c * dx + s * dy, c * dy - s * dx])


def _centre_reach(params: EnvParams) -> jax.Array:
    """m: the bound of _centre_ahead for normalisation: 4 sqrt(spread), where a
    Gaussian updraft has fallen below 1e-6 of w0 (1 m without a centre); farther
    gliders exceed it."""
    spread = getattr(params.updraft, "spread", None)
    return jnp.asarray(1.0 if spread is None else 4.0 * jnp.sqrt(spread))


def _altitude_bounds(params: EnvParams) -> tuple[jax.Array, jax.Array]:
    """m: from the break altitude to the start's energy height plus what the
    strongest updraft can add in one episode (g w_max per second)."""
    w_max, _ = params.updraft.updraft_bounds()
    g = params.airframe.gravity
    top = (params.start_altitude + params.start_airspeed ** 2 / (2 * g)
           + w_max * params.episode_steps * params.agent_step_s)
    return jnp.asarray(params.min_altitude), jnp.asarray(top)


#: What the critic observation may hold beyond the 12 unmasked cues, in this
#: order: name -> (size, value(params, state), bounds(params) -> (low, high)).
#: altitude (m); time_left, the fraction of the episode still to fly (1 - step /
#: episode_steps; episodes truncate, so a state's value depends on it);
#: centre, the updraft centre ahead / right of the glider (m, _centre_ahead);
#: integral, the controller's (pitch, roll) integrals (rad s, within their
#: anti-windup limits).
CRITIC_EXTRAS: dict[str, tuple[int, Any, Any]] = {
    "altitude": (1, lambda p, s: s.flight.altitude[None], _altitude_bounds),
    "time_left": (1, lambda p, s: ((p.episode_steps - s.step)
                                   / p.episode_steps)[None],
                  lambda p: (jnp.zeros(()), jnp.ones(()))),
    "centre": (2, _centre_ahead,
               lambda p: (-_centre_reach(p), _centre_reach(p))),
    "integral": (2, lambda p, s: s.integral,
                 lambda p: (-jnp.stack(integral_limits(p.airframe)),
                            jnp.stack(integral_limits(p.airframe)))),
}
#: The extras SoaringEnv gives the critic by default. Measured on tau + V_w agents
#: (docs/learners.md, "The privileged critic"): no extra gave a
#: significant gain over the 12 cues alone; altitude, the one state the cues do
#: not show at all and on which the break at 20 m depends, left no seed below
#: 5,000 J/kg at 40k steps (16 of 16, against 14 of 16 without it).
DEFAULT_CRITIC_EXTRAS: tuple[str, ...] = ("altitude",)


#: fold_in index of the reset key's stream for the first sensor noise draw.
NOISE_STREAM = 1


def next_cue_noise(params: EnvParams, noise: jax.Array, key: jax.Array
                   ) -> jax.Array:
    """The sensor noise (12,) one agent step later (SI units): the Gauss-Markov
    update n' = a n + sqrt(1 - a^2) std xi, a = exp(-dt / T) (0 for T = 0), xi
    standard normal from ``key``; stationary std is cue_noise_std. ``key`` None
    (a raw step_env called without a key, as for gradients of a noiseless task):
    no new draw, the noise only decays."""
    dtype = noise.dtype
    corr = jnp.asarray(params.cue_noise_corr_time_s, dtype)
    a = jnp.where(corr > 0.0, jnp.exp(-params.agent_step_s / jnp.where(
        corr > 0.0, corr, 1.0)), 0.0)
    if key is None:
        return a * noise
    xi = jax.random.normal(key, (NUM_CUES,), dtype)
    std = jnp.asarray(params.cue_noise_std, dtype)
    return a * noise + jnp.sqrt(1.0 - a * a) * std * xi


def sensed_cues(params: EnvParams, sensed: jax.Array, before: jax.Array,
                after: jax.Array) -> jax.Array:
    """The sensors' reading (12,) at the end of an agent step, SI units.

    Each cue through a first-order lag dy/dt = (x - y) / T, T = cue_lag_s (s),
    solved exactly for a cue x that goes linearly from ``before`` to ``after``
    over the step: y' = after + a (y - before) - T (after - before) / dt (1 - a),
    a = exp(-dt / T). Where T = 0 the reading is ``after`` itself, bit for bit.
    """
    dtype = after.dtype
    lag = jnp.asarray(params.cue_lag_s, dtype)
    on = lag > 0.0
    safe = jnp.where(on, lag, 1.0)  # no 0 / 0 in the branch not taken (grads)
    dt = params.agent_step_s
    a = jnp.exp(-dt / safe)
    lagged = after + a * (sensed - before) - safe * (after - before) / dt * (1 - a)
    return jnp.where(on, lagged, after)


class SoaringEnv:
    """The paper's soaring task; see the module docstring for the contract.

    critic_extras: names from CRITIC_EXTRAS the critic observation holds after
    the 12 unmasked cues (in CRITIC_EXTRAS' order, whatever the order given).
    """

    num_actions = 2

    def __init__(self, critic_extras: tuple[str, ...] = DEFAULT_CRITIC_EXTRAS):
        unknown = [n for n in critic_extras if n not in CRITIC_EXTRAS]
        if unknown or isinstance(critic_extras, str):
            raise ValueError(
                f"SoaringEnv critic_extras = {critic_extras!r} is invalid; allowed: "
                f"a tuple of names from {', '.join(CRITIC_EXTRAS)}")
        self.critic_extras = tuple(n for n in CRITIC_EXTRAS if n in critic_extras)

    # Stateless beyond critic_extras: instances with the same extras are the same
    # environment, so caches keyed on it (compiled rollouts, lru_cache) are shared
    # between them.
    def __eq__(self, other: object) -> bool:
        return (type(other) is type(self)
                and other.critic_extras == self.critic_extras)

    def __hash__(self) -> int:
        return hash((type(self), self.critic_extras))

    def __repr__(self) -> str:
        return f"{type(self).__name__}(critic_extras={self.critic_extras!r})"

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

    def critic_observation_space(self, params: EnvParams) -> Box:
        """Bounds of critic_observation: the cues' observation bounds, then the
        extras' (finite, for the critic's normalisation)."""
        low, high = cue_bounds(params.airframe, params.updraft, params.max_airspeed)
        lows, highs = [low], [high]
        for name in self.critic_extras:
            size, _, bounds = CRITIC_EXTRAS[name]
            lo, hi = bounds(params)
            lows.append(jnp.broadcast_to(lo, (size,)).astype(low.dtype))
            highs.append(jnp.broadcast_to(hi, (size,)).astype(low.dtype))
        low, high = jnp.concatenate(lows), jnp.concatenate(highs)
        return Box(low=low, high=high, shape=low.shape, dtype=low.dtype)

    def critic_observation(self, params: EnvParams | None, state: EnvState
                           ) -> jax.Array:
        """What a privileged critic sees of ``state``: the 12 live cues whatever
        cue_mask says (observation units), then critic_extras."""
        params = self.default_params if params is None else params
        return self._critic_obs(params, state, self.cues(params, state))

    def _critic_obs(self, params: EnvParams, state: EnvState, cues: jax.Array
                    ) -> jax.Array:
        live = scale_cues(cues)
        parts = [live] + [CRITIC_EXTRAS[name][1](params, state).astype(live.dtype)
                          for name in self.critic_extras]
        return jnp.concatenate(parts)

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
        dtype = flight.pos_ned.dtype
        # a stream of its own, so the heading's draw is as without noise
        noise = params.cue_noise_std * jax.random.normal(
            jax.random.fold_in(key, NOISE_STREAM), (NUM_CUES,), dtype)
        state = EnvState(flight=flight, integral=zero_integral(flight.pos_ned),
                         step=jnp.zeros((), jnp.int32),
                         cue_noise=jnp.asarray(noise, dtype))
        cues = self.cues(params, state)  # the sensors start settled
        state = state.replace(cue_sensed=cues)
        return self.observe(params, cues + state.cue_noise), state

    def step_env(self, key, state: EnvState, action, params: EnvParams | None = None):
        """One agent step without auto-reset: (obs, state, r, term, trunc, info).

        The raw step that serves gradients: it always integrates the flight, so
        after a step that returned ``terminated`` or ``truncated`` the caller
        decides (``step`` resets; agents.acting stops counting the episode's
        rewards). Stepping on past an ended episode keeps flying it (the state
        is not frozen), and its rewards mean nothing for the episode's R.
        """
        params = self.default_params if params is None else params.validate()
        dtype = state.flight.pos_ned.dtype
        action = jnp.asarray(action, dtype)
        # one (pitch, roll) pair: a scalar would broadcast to both setpoints
        chex.assert_shape(action, (self.num_actions,))
        action = jnp.clip(action, -1.0, 1.0)
        setpoints = action * jnp.stack([params.pitch_limit, params.roll_limit]
                                       ).astype(dtype)
        cues_before = self.cues(params, state)
        t0 = jnp.asarray(state.step * params.agent_step_s, dtype)
        flight, integral = hold_setpoints(
            params.airframe, params.updraft, state.flight, state.integral, t0,
            setpoints, dt=params.agent_step_s / params.substeps,
            substeps=params.substeps, remat=params.remat,
            sampled_air=params.sampled_air,
        )
        new_state = EnvState(flight=flight, integral=integral, step=state.step + 1,
                             cue_noise=next_cue_noise(params, state.cue_noise, key))
        cues = self.cues(params, new_state)
        new_state = new_state.replace(cue_sensed=sensed_cues(
            params, state.cue_sensed, cues_before, cues))
        reward = (specific_energy(params, flight.altitude, cues[CUE.V_a])
                  - specific_energy(params, state.flight.altitude,
                                    cues_before[CUE.V_a]))
        terminated = self.is_terminal(params, cues, flight) | ~jnp.isfinite(reward)
        truncated = (new_state.step >= params.episode_steps) & ~terminated
        reward = jnp.where(jnp.isfinite(reward), reward, 0.0)
        info = self._info(params, cues, flight, setpoints, new_state)
        return (self.observe(params, new_state.cue_sensed + new_state.cue_noise),
                new_state, reward, terminated, truncated, info)

    def step(self, key, state: EnvState, action, params: EnvParams | None = None):
        """One agent step; resets when the episode ends (gymnax auto-reset)."""
        params = self.default_params if params is None else params
        return auto_reset_step(self, key, state, action, params)

    def final_critic_observation(self, params: EnvParams, state: EnvState,
                                 info: dict) -> jax.Array:
        """critic_observation of the state a step reached, from the cues the
        step already computed (info["cues_si"])."""
        return self._critic_obs(params, state, info["cues_si"])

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


def auto_reset_step(env, key: jax.Array, state, action, params, reset=None):
    """gymnax's auto-resetting ``step``, the one every env here uses, from
    ``env.step_env`` and a reset: at the episode's end the reset's observation
    and state, with the pre-reset observation in info["final_observation"]
    and, for an env with a privileged critic, its critic observation in
    info["final_critic_observation"] (``env.final_critic_observation(params,
    state, info)`` where the env has it, else ``env.critic_observation(params,
    state)``). ``reset(key, state_reached) -> (obs, state)`` defaults to
    ``env.reset(key, params)``; an env whose reset depends on the state it
    leaves (RealAirEnv's difficulty counter) passes its own."""
    key_step, key_reset = jax.random.split(key)
    obs, new_state, reward, terminated, truncated, info = env.step_env(
        key_step, state, action, params)
    if reset is None:
        obs_reset, state_reset = env.reset(key_reset, params)
    else:
        obs_reset, state_reset = reset(key_reset, new_state)
    done = terminated | truncated
    info = dict(info, final_observation=obs, terminated=terminated,
                truncated=truncated)
    if hasattr(env, "final_critic_observation"):
        info["final_critic_observation"] = env.final_critic_observation(
            params, new_state, info)
    elif hasattr(env, "critic_observation"):
        info["final_critic_observation"] = env.critic_observation(params, new_state)
    state_out = jax.tree.map(lambda r, s: jnp.where(done, r, s), state_reset,
                             new_state)
    return (jnp.where(done, obs_reset, obs), state_out, reward, terminated,
            truncated, info)


def cue_mask_from_names(names) -> np.ndarray:
    """A (12,) 0/1 mask with the named cues live."""
    mask = np.zeros(NUM_CUES)
    for name in names:
        mask[cue_index(name)] = 1.0
    return mask
