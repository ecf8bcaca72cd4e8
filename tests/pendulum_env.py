"""Pendulum swing-up (gymnasium Pendulum-v1 dynamics) on the gymnax-1.0 contract.

Test-only environment for the TD3 agent. Units: angle rad, angular speed rad/s,
torque N m, time step 0.05 s. Observation (3,) = (cos th, sin th, thdot); action (1,)
= torque in [-2, 2]; reward = -(th_norm^2 + 0.1 thdot^2 + 0.001 u^2) per step;
episodes are truncated after 200 steps and never terminate.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp
from flax import struct


@struct.dataclass
class PendulumParams:
    """Physical constants (SI units) and the episode length in steps."""

    max_speed: float = 8.0
    max_torque: float = 2.0
    dt: float = 0.05
    g: float = 10.0
    m: float = 1.0
    l: float = 1.0
    max_steps_in_episode: int = struct.field(pytree_node=False, default=200)


@struct.dataclass
class PendulumState:
    """Angle th (rad), angular speed thdot (rad/s), step count t in the episode."""

    th: jax.Array
    thdot: jax.Array
    t: jax.Array


@dataclass(frozen=True)
class Box:
    """A box space: `low <= x <= high` elementwise, of `shape` and `dtype`."""

    low: jax.Array | float
    high: jax.Array | float
    shape: tuple[int, ...]
    dtype: jnp.dtype = jnp.float32


def _angle_normalize(x: jax.Array) -> jax.Array:
    return ((x + jnp.pi) % (2 * jnp.pi)) - jnp.pi


class PendulumEnv:
    """Pendulum-v1 with auto-reset `step` and raw `step_env`."""

    @property
    def default_params(self) -> PendulumParams:
        return PendulumParams()

    def observation_space(self, params: PendulumParams) -> Box:
        high = jnp.array([1.0, 1.0, params.max_speed], jnp.float32)
        return Box(-high, high, (3,))

    def action_space(self, params: PendulumParams) -> Box:
        return Box(-params.max_torque, params.max_torque, (1,))

    def _obs(self, s: PendulumState) -> jax.Array:
        return jnp.stack([jnp.cos(s.th), jnp.sin(s.th), s.thdot]).astype(jnp.float32)

    def reset(self, key: jax.Array, params: PendulumParams):
        """Start th ~ U[-pi, pi] rad, thdot ~ U[-1, 1] rad/s; returns (obs, state)."""
        k1, k2 = jax.random.split(key)
        th = jax.random.uniform(k1, (), jnp.float32, -jnp.pi, jnp.pi)
        thdot = jax.random.uniform(k2, (), jnp.float32, -1.0, 1.0)
        s = PendulumState(th, thdot, jnp.zeros((), jnp.int32))
        return self._obs(s), s

    def step_env(self, key, state: PendulumState, action: jax.Array, params):
        """One 0.05 s step without auto-reset; `action` (1,) torque in N m."""
        del key
        u = jnp.clip(jnp.reshape(action, ()), -params.max_torque, params.max_torque)
        cost = (
            _angle_normalize(state.th) ** 2 + 0.1 * state.thdot**2 + 0.001 * u**2
        )
        acc = 3 * params.g / (2 * params.l) * jnp.sin(state.th)
        acc = acc + 3.0 / (params.m * params.l**2) * u
        thdot = jnp.clip(state.thdot + acc * params.dt, -params.max_speed,
                         params.max_speed)
        th = state.th + thdot * params.dt
        s = PendulumState(th, thdot, state.t + 1)
        obs = self._obs(s)
        terminated = jnp.zeros((), bool)
        truncated = s.t >= params.max_steps_in_episode
        reward = (-cost).astype(jnp.float32)
        return obs, s, reward, terminated, truncated, {"final_observation": obs}

    def step(self, key, state: PendulumState, action: jax.Array, params):
        """`step_env`, then a reset when the episode ended (gymnax 1.x info)."""
        k_step, k_reset = jax.random.split(key)
        obs, s, reward, term, trunc, info = self.step_env(k_step, state, action,
                                                          params)
        obs_r, s_r = self.reset(k_reset, params)
        done = term | trunc
        s = jax.tree.map(lambda a, b: jnp.where(done, a, b), s_r, s)
        obs_new = jnp.where(done, obs_r, obs)
        return obs_new, s, reward, term, trunc, {"final_observation": obs}


class PrivilegedPendulumEnv(PendulumEnv):
    """PendulumEnv whose critic may see the true state (agents' PrivilegedEnv).

    critic_observation (3,) = (th wrapped to [-pi, pi) rad, thdot rad/s, fraction
    of the episode left); ``step`` adds info["final_critic_observation"]. The
    actor's observation is PendulumEnv's.
    """

    def critic_observation_space(self, params: PendulumParams) -> Box:
        high = jnp.array([jnp.pi, params.max_speed, 1.0], jnp.float32)
        return Box(-high.at[2].set(0.0), high, (3,))

    def critic_observation(self, params: PendulumParams, state: PendulumState):
        left = 1.0 - state.t / params.max_steps_in_episode
        return jnp.stack([_angle_normalize(state.th), state.thdot, left]
                         ).astype(jnp.float32)

    def step(self, key, state: PendulumState, action: jax.Array, params):
        """PendulumEnv.step plus the critic observation before the reset."""
        k_step, k_reset = jax.random.split(key)
        obs, s, reward, term, trunc, _ = self.step_env(k_step, state, action, params)
        obs_r, s_r = self.reset(k_reset, params)
        done = term | trunc
        s_out = jax.tree.map(lambda a, b: jnp.where(done, a, b), s_r, s)
        info = {"final_observation": obs,
                "final_critic_observation": self.critic_observation(params, s)}
        return jnp.where(done, obs_r, obs), s_out, reward, term, trunc, info
