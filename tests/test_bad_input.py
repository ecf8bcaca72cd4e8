"""Bad input is refused with a ValueError naming the field, its value and the
allowed range, before anything is compiled.

Each case is tried through make_env_params / EnvParams.validate() and through
SoaringEnv().reset(key, params); a listener on JAX's backend-compile event
checks that nothing was compiled on the way to the error.
"""

from __future__ import annotations

import math

import jax
import numpy as np
import pytest

import glider_jax
from glider_jax import Airframe, EnvParams, GaussianUpdraft, SoaringEnv

DEG = math.pi / 180.0
KEY = jax.random.PRNGKey(0)
COMPILE_EVENT = "/jax/core/compile/backend_compile_duration"


def _g(x: float) -> str:
    return f"{x:g}"


#: name -> (EnvParams keyword arguments, strings the message must contain).
CASES = {
    "mass=0": ({"airframe": Airframe(mass=0.0)}, ["Airframe.mass", "= 0 "]),
    "mass<0": ({"airframe": Airframe(mass=-5.5)}, ["Airframe.mass", "-5.5"]),
    "spread=0": ({"updraft": GaussianUpdraft(spread=0.0)},
                 ["GaussianUpdraft.spread", "= 0 "]),
    "spread<0": ({"updraft": GaussianUpdraft(spread=-2500.0)},
                 ["GaussianUpdraft.spread", "-2500"]),
    "pitch>10deg": ({"pitch_limit": 12.0 * DEG},
                    ["EnvParams.pitch_limit", _g(12.0 * DEG), _g(10.0 * DEG)]),
    "roll>60deg": ({"roll_limit": 70.0 * DEG},
                   ["EnvParams.roll_limit", _g(70.0 * DEG), _g(60.0 * DEG)]),
    "pitch<=0": ({"pitch_limit": 0.0}, ["EnvParams.pitch_limit", "= 0 "]),
    "cue_mask(11)": ({"cue_mask": np.ones(11)}, ["EnvParams.cue_mask", "(11,)",
                                                 "(12,)"]),
    "cue_mask(13)": ({"cue_mask": np.ones(13)}, ["EnvParams.cue_mask", "(13,)"]),
    "cue_fixed(3)": ({"cue_fixed": np.zeros(3)}, ["EnvParams.cue_fixed", "(3,)"]),
    "dt=0.03": ({"physics_step_s": 0.03}, ["EnvParams.physics_step_s", "0.03",
                                           "agent_step_s"]),
    "dt=0.007": ({"physics_step_s": 0.007}, ["EnvParams.physics_step_s", "0.007"]),
    "dt>0.05": ({"physics_step_s": 0.1}, ["EnvParams.physics_step_s", "0.1"]),
}


class CompileCounter:
    """Counts XLA backend compiles while active (a context manager)."""

    def __init__(self):
        self.count = 0

    def _listener(self, event, duration, **kwargs):
        if event == COMPILE_EVENT:
            self.count += 1

    def __enter__(self):
        jax.monitoring.register_event_duration_secs_listener(self._listener)
        return self

    def __exit__(self, *exc):
        jax.monitoring.unregister_event_duration_listener(self._listener)


def test_compile_counter_sees_compiles():
    """Control: the listener does see a fresh compile."""
    with CompileCounter() as counter:
        jax.jit(lambda x: x * 3.0 + 1.25)(np.arange(7.0)).block_until_ready()
    assert counter.count >= 1


def _check(exc: pytest.ExceptionInfo, expected: list[str]) -> None:
    message = str(exc.value)
    for text in expected:
        assert text in message, (text, message)
    assert "allowed" in message or "must be" in message, message


@pytest.mark.parametrize("case", list(CASES))
def test_validate_names_field_value_and_range(case):
    kwargs, expected = CASES[case]
    with CompileCounter() as counter, pytest.raises(ValueError) as exc:
        EnvParams(**kwargs).validate()
    _check(exc, expected)
    assert counter.count == 0


@pytest.mark.parametrize("case", list(CASES))
def test_reset_refuses_before_compiling(case):
    kwargs, expected = CASES[case]
    env = SoaringEnv()
    with CompileCounter() as counter, pytest.raises(ValueError) as exc:
        env.reset(KEY, EnvParams(**kwargs))
    _check(exc, expected)
    assert counter.count == 0


@pytest.mark.parametrize(
    ("kwargs", "expected"),
    [
        ({"pitch_limit_deg": 10.5}, ["EnvParams.pitch_limit_deg = 10.5", "(0, 10]"]),
        ({"roll_limit_deg": 61.0}, ["EnvParams.roll_limit_deg = 61", "(0, 60]"]),
        ({"airframe": Airframe(mass=0.0)}, ["Airframe.mass"]),
        ({"cue_mask": np.ones(5)}, ["EnvParams.cue_mask", "(5,)"]),
        ({"physics_step_s": 0.03}, ["EnvParams.physics_step_s", "0.03"]),
    ],
)
def test_make_env_params_refuses(kwargs, expected):
    with CompileCounter() as counter, pytest.raises(ValueError) as exc:
        glider_jax.make_env_params(**kwargs)
    _check(exc, expected)
    assert counter.count == 0


def test_the_paper_bounds_themselves_are_accepted():
    """Exactly 10 deg pitch, 60 deg roll and a 0.025 s step are valid."""
    params = glider_jax.make_env_params(pitch_limit_deg=10.0, roll_limit_deg=60.0,
                                        physics_step_s=0.025)
    assert params.substeps == 40


@pytest.mark.parametrize("action", [np.float32(0.5), np.zeros(3, np.float32),
                                    np.zeros((1, 2), np.float32)])
def test_step_refuses_an_action_that_is_not_one_setpoint_pair(action):
    """An action must be (pitch, roll): a scalar would broadcast to both
    setpoints and fly, so the step refuses it (chex) while tracing."""
    env = SoaringEnv()
    _, state = env.reset(KEY)
    with pytest.raises(AssertionError, match="shape"):
        env.step_env(KEY, state, action)
    env.step_env(KEY, state, np.zeros(2, np.float32))  # the pair flies
