"""A small smooth differentiable env for the SHAC tests (the env contract, with
the optional critic observation and break margins).

A cart on a line: position x (m), speed v (m/s); action (1,) a force per unit
mass in [-1, 1] m/s^2; dt = 0.1 s; v' = v + dt (a - 0.1 v), x' = x + dt v';
reward -(x' - 1)^2 (m^2) per step. Terminated when |x| > 3 m, truncated after 20
steps. Observation (2,) = (x, v); critic observation (3,) = (x, v, fraction of
the episode left); break margin (1,) = (9 m^2 - x^2) / 1 m^2.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp
from flax import struct


@struct.dataclass
class CartParams:
    dt: float = 0.1
    drag: float = 0.1
    limit: float = 3.0
    episode_steps: int = struct.field(pytree_node=False, default=20)


@struct.dataclass
class CartState:
    x: jax.Array
    v: jax.Array
    t: jax.Array


@dataclass(frozen=True)
class Box:
    low: jax.Array | float
    high: jax.Array | float
    shape: tuple[int, ...]
    dtype: jnp.dtype = jnp.float32


class CartEnv:
    """The cart (module docstring)."""

    num_actions = 1

    def __eq__(self, other: object) -> bool:
        return type(other) is type(self)

    def __hash__(self) -> int:
        return hash(type(self))

    @property
    def default_params(self) -> CartParams:
        return CartParams()

    def observation_space(self, params: CartParams) -> Box:
        return Box(-jnp.array([4.0, 4.0]), jnp.array([4.0, 4.0]), (2,))

    def action_space(self, params: CartParams) -> Box:
        return Box(-1.0, 1.0, (1,))

    def critic_observation_space(self, params: CartParams) -> Box:
        return Box(-jnp.array([4.0, 4.0, 0.0]), jnp.array([4.0, 4.0, 1.0]), (3,))

    def critic_observation(self, params: CartParams, s: CartState) -> jax.Array:
        left = 1.0 - s.t / params.episode_steps
        return jnp.stack([s.x, s.v, jnp.asarray(left, s.x.dtype)])

    @staticmethod
    def break_margins(params: CartParams, info: dict) -> jax.Array:
        return (params.limit ** 2 - info["x"] ** 2)[None]

    def reset(self, key: jax.Array, params: CartParams):
        k1, k2 = jax.random.split(key)
        dtype = jnp.result_type(float)
        s = CartState(jax.random.uniform(k1, (), dtype, -1.0, 1.0),
                      jax.random.uniform(k2, (), dtype, -0.5, 0.5),
                      jnp.zeros((), jnp.int32))
        return jnp.stack([s.x, s.v]), s

    def step_env(self, key, s: CartState, action: jax.Array, params: CartParams):
        a = jnp.clip(jnp.reshape(action, ()), -1.0, 1.0)
        v = s.v + params.dt * (a - params.drag * s.v)
        x = s.x + params.dt * v
        new = CartState(x, v, s.t + 1)
        obs = jnp.stack([x, v])
        reward = -((x - 1.0) ** 2)
        term = jnp.abs(x) > params.limit
        trunc = (new.t >= params.episode_steps) & ~term
        return obs, new, reward, term, trunc, {"x": x}

    def step(self, key, s: CartState, action: jax.Array, params: CartParams):
        k_step, k_reset = jax.random.split(key)
        obs, new, reward, term, trunc, info = self.step_env(k_step, s, action,
                                                            params)
        obs_r, s_r = self.reset(k_reset, params)
        done = term | trunc
        info = dict(info, final_observation=obs,
                    final_critic_observation=self.critic_observation(params, new))
        out = jax.tree.map(lambda r, n: jnp.where(done, r, n), s_r, new)
        return jnp.where(done, obs_r, obs), out, reward, term, trunc, info
