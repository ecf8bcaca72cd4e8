"""SoaringEnv as a gymnax ``Environment`` (optional extra ``glider-jax[gymnax]``).

``GymnaxSoaringEnv`` subclasses gymnax 1.x's base class and returns gymnax's spaces,
so gymnax's wrappers (``LogWrapper``, ``FlattenObservationWrapper``,
``GymnaxToGymWrapper``...) and gymnax-based trainers (PureJaxRL and the like) run it
unchanged. gymnax's own ``step`` does the auto-reset over our ``step_env``; the
physics, observation and reward are SoaringEnv's. One difference in the flags:
gymnax reports ``truncated`` at the time limit even when the same step also
terminates; SoaringEnv reports only ``terminated`` then.
"""

from __future__ import annotations

import jax
from gymnax.environments import environment, spaces

from glider_jax.env import EnvState, SoaringEnv
from glider_jax.env_params import EnvParams


class GymnaxSoaringEnv(environment.Environment[EnvState, EnvParams]):
    """The paper's soaring task under gymnax's base class (params: EnvParams)."""

    _core = SoaringEnv()

    # Stateless, like SoaringEnv: instances compare equal, so gymnax's
    # jit(static self) compiles once for all of them.
    def __eq__(self, other: object) -> bool:
        return type(other) is type(self)

    def __hash__(self) -> int:
        return hash(type(self))

    @property
    def name(self) -> str:
        return "GliderSoaring-v0"

    @property
    def num_actions(self) -> int:
        return SoaringEnv.num_actions

    @property
    def default_params(self) -> EnvParams:
        return self._core.default_params

    def step_env(self, key: jax.Array, state: EnvState, action: jax.Array,
                 params: EnvParams):
        """gymnax's raw transition: (obs, state, reward, terminated, info)."""
        obs, state, reward, terminated, _, info = self._core.step_env(
            key, state, action, params)
        return obs, state, reward, terminated, info

    def reset_env(self, key: jax.Array, params: EnvParams):
        return self._core.reset(key, params)

    def is_truncated(self, state: EnvState, params: EnvParams) -> jax.Array:
        """The time limit: params.episode_steps agent steps."""
        return state.step >= params.episode_steps

    def is_terminated(self, state: EnvState, params: EnvParams) -> jax.Array:
        """The break conditions on the state's live cues."""
        cues = self._core.cues(params, state)
        return SoaringEnv.is_terminal(params, cues, state.flight)

    def observation_space(self, params: EnvParams) -> spaces.Box:
        box = self._core.observation_space(params)
        return spaces.Box(box.low, box.high, box.shape, box.dtype)

    def action_space(self, params: EnvParams) -> spaces.Box:
        box = self._core.action_space(params)
        return spaces.Box(box.low, box.high, box.shape, box.dtype)
