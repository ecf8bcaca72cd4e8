"""SoaringEnv for gymnasium (optional extra ``glider-jax[gym]``).

- ``GliderSoaringEnv``: one glider as a ``gymnasium.Env`` (NumPy in and out; no
  auto-reset: call ``reset`` after an episode ends, as gymnasium expects).
- ``GliderSoaringVectorEnv``: ``num_envs`` gliders as a ``gymnasium.vector.VectorEnv``
  over the jitted, vmapped SoaringEnv.step (one compiled call per step for the
  whole batch), auto-resetting in gymnasium's SAME_STEP mode: the reset
  observation is returned at once and the finished episode's last one is in
  ``info["final_obs"]`` (mask ``info["_final_obs"]``).

Importing this module registers ``GliderSoaring-v0`` (single) with gymnasium, so
``gymnasium.make("GliderSoaring-v0", start_x=50.0, cue_names=["tau", "V_w"])``
works; keyword arguments go to ``make_env_params`` (and ``cue_names`` to the cue
mask). Random numbers come from gymnasium's seeding, turned into JAX keys.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import jax
import jax.numpy as jnp
import numpy as np
from gymnasium.vector import AutoresetMode

from glider_jax.env import SoaringEnv, cue_mask_from_names
from glider_jax.env_params import EnvParams, make_env_params

ENV_ID = "GliderSoaring-v0"
_INFO_KEYS = ("altitude", "airspeed", "time")
_CORE = SoaringEnv()


def _params(params: EnvParams | None, cue_names, overrides: dict) -> EnvParams:
    if params is not None and (overrides or cue_names is not None):
        raise ValueError("give either params or keyword overrides, not both")
    if params is None:
        if cue_names is not None:
            overrides["cue_mask"] = cue_mask_from_names(cue_names)
        params = make_env_params(**overrides)
    return params.validate()


def _box(space, batch: int | None = None) -> gymnasium.spaces.Box:
    low = np.asarray(space.low, np.float32)
    high = np.asarray(space.high, np.float32)
    if batch is not None:
        low, high = np.broadcast_to(low, (batch, *low.shape)), np.broadcast_to(
            high, (batch, *high.shape))
    return gymnasium.spaces.Box(low, high, dtype=np.float32)


def _jax_key(rng: np.random.Generator) -> jax.Array:
    return jax.random.PRNGKey(int(rng.integers(0, 2**31 - 1)))


def _numpy_info(info: dict) -> dict[str, Any]:
    return {k: np.asarray(info[k]) for k in _INFO_KEYS}


_reset = jax.jit(_CORE.reset)
_step_env = jax.jit(_CORE.step_env)
_reset_batch = jax.jit(jax.vmap(_CORE.reset, in_axes=(0, None)))
_step_batch = jax.jit(jax.vmap(_CORE.step, in_axes=(0, 0, 0, None)))


class GliderSoaringEnv(gymnasium.Env):
    """One glider: observation (12,) float32 cues, action (2,) in [-1, 1]."""

    metadata = {"render_modes": []}

    def __init__(self, params: EnvParams | None = None, cue_names=None, **overrides):
        self.params = _params(params, cue_names, overrides)
        self.observation_space = _box(_CORE.observation_space(self.params))
        self.action_space = _box(_CORE.action_space(self.params))
        self._state = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        obs, self._state = _reset(_jax_key(self.np_random), self.params)
        return np.asarray(obs, np.float32), {}

    def step(self, action):
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        action = jnp.asarray(np.asarray(action, np.float32))
        obs, self._state, reward, term, trunc, info = _step_env(
            _jax_key(self.np_random), self._state, action, self.params)
        return (np.asarray(obs, np.float32), float(reward), bool(term), bool(trunc),
                _numpy_info(info))


class GliderSoaringVectorEnv(gymnasium.vector.VectorEnv):
    """``num_envs`` gliders in one jitted, vmapped step (SAME_STEP auto-reset)."""

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(self, num_envs: int, params: EnvParams | None = None,
                 cue_names=None, **overrides):
        if int(num_envs) < 1:
            raise ValueError(f"num_envs = {num_envs!r}: allowed: whole numbers >= 1")
        self.num_envs = int(num_envs)
        self.params = _params(params, cue_names, overrides)
        self.single_observation_space = _box(_CORE.observation_space(self.params))
        self.single_action_space = _box(_CORE.action_space(self.params))
        self.observation_space = _box(_CORE.observation_space(self.params),
                                      self.num_envs)
        self.action_space = _box(_CORE.action_space(self.params), self.num_envs)
        self._state = None

    def _keys(self) -> jax.Array:
        return jax.random.split(_jax_key(self.np_random), self.num_envs)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self._np_random, self._np_random_seed = gymnasium.utils.seeding.np_random(
                seed)
        obs, self._state = _reset_batch(self._keys(), self.params)
        return np.asarray(obs, np.float32), {}

    def step(self, actions):
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        actions = jnp.asarray(np.asarray(actions, np.float32))
        obs, self._state, reward, term, trunc, info = _step_batch(
            self._keys(), self._state, actions, self.params)
        done = np.asarray(term | trunc)
        out = _numpy_info(info)
        out["final_obs"] = np.asarray(info["final_observation"], np.float32)
        out["_final_obs"] = done
        return (np.asarray(obs, np.float32), np.asarray(reward, np.float64),
                np.asarray(term), np.asarray(trunc), out)


if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point=GliderSoaringEnv,
                       vector_entry_point=GliderSoaringVectorEnv,
                       max_episode_steps=None)
