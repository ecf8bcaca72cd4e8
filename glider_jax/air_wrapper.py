"""What every env that flies an inner env in air held in its state shares
(VariedAirEnv, RealAirEnv, ConditionEnv): equality by a key of its settings (a
static argument of jit), the inner env's spaces at the wrapper's bounds, the
critic observation and the raw step in the episode's params, and gymnax's
auto-resetting step (glider_jax.env.auto_reset_step)."""

from __future__ import annotations

import jax

from glider_jax.env import auto_reset_step
from glider_jax.env_params import EnvParams


class AirWrapper:
    """A base: a subclass sets ``inner``, gives ``_key()`` (its settings) and
    ``_episode(params, state)`` (the EnvParams of the state's episode), and a
    ``reset``; its state has the inner env's state as ``env``."""

    inner: object

    def _key(self) -> tuple:
        raise NotImplementedError

    def __eq__(self, other: object) -> bool:
        return type(other) is type(self) and other._key() == self._key()

    def __hash__(self) -> int:
        return hash(self._key())

    @property
    def num_actions(self) -> int:
        return getattr(self.inner, "num_actions", 2)

    @property
    def default_params(self) -> EnvParams:
        return self.inner.default_params

    def _bounds_params(self, params: EnvParams) -> EnvParams:
        """The params whose air bounds the observations (the given ones)."""
        return params

    def _episode(self, params: EnvParams, state) -> EnvParams:
        raise NotImplementedError

    def observation_space(self, params: EnvParams):
        return self.inner.observation_space(self._bounds_params(params))

    def action_space(self, params: EnvParams):
        return self.inner.action_space(params)

    def critic_observation_space(self, params: EnvParams):
        return self.inner.critic_observation_space(self._bounds_params(params))

    def critic_observation(self, params: EnvParams | None, state):
        params = self.default_params if params is None else params
        return self.inner.critic_observation(self._episode(params, state),
                                             state.env)

    def step_env(self, key: jax.Array, state, action, params=None):
        """One agent step in the episode's air, without auto-reset."""
        params = self.default_params if params is None else params
        obs, env_state, reward, terminated, truncated, info = self.inner.step_env(
            key, state.env, action, self._episode(params, state))
        return (obs, state.replace(env=env_state), reward, terminated, truncated,
                info)

    def step(self, key: jax.Array, state, action, params=None):
        """One agent step; at the episode's end a reset into new air (gymnax)."""
        params = self.default_params if params is None else params
        return auto_reset_step(self, key, state, action, params)


__all__ = ["AirWrapper"]
