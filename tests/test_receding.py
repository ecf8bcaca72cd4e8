"""B2 refined in receding windows (pilots.receding).

- From a poor sequence (constant circling far from the core) in light
  turbulence, the windows raise the exact R by a stated margin: a wrong-signed
  or inert window gradient leaves every candidate rejected and R where it was.
- The R returned is the exact R (SoaringEnv.step_env) of the sequence returned,
  never below the given sequence's, and the sequence stays in [-1, 1].
- Bad settings are refused naming the field, before anything compiles.

The first is slow (a minute or more of compiling on 2 cores).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import pytest

from glider_jax import GaussianUpdraft, make_env_params
from glider_jax.turbulence import von_karman_turbulence
from pilots import optimum as op
from pilots.receding import WindowSettings, refine_in_windows, refine_starts

DEG = math.pi / 180.0
STEPS = 12
SETTINGS = WindowSettings(steps=4, stride=4, lookahead=4, iterations=6, lr=0.05)


def _turbulent_start():
    params = make_env_params(start_x=-40.0, start_y=10.0, episode_steps=STEPS)
    field = von_karman_turbulence(jax.random.PRNGKey(1), GaussianUpdraft(), "light",
                                  n_modes=8)
    return params.replace(updraft=field)


@pytest.mark.slow
def test_windows_raise_a_poor_sequence_and_report_its_exact_return():
    params = _turbulent_start()
    poor = jnp.broadcast_to(jnp.array([6 * DEG / params.pitch_limit,
                                       35 * DEG / params.roll_limit]), (STEPS, 2))
    r0 = float(op.episode_return(params, poor))
    actions, r = jax.jit(refine_in_windows, static_argnames="ws")(
        params, poor, ws=SETTINGS)
    assert float(jnp.max(jnp.abs(actions))) <= 1.0
    assert float(r) == pytest.approx(float(op.episode_return(params, actions)),
                                     rel=1e-4)
    # 12 s of circling 40 m from the core: a better window gains tens of J/kg
    assert float(r) > r0 + 10.0


@pytest.mark.parametrize(("field", "value"), [("steps", 0), ("stride", 0),
                                              ("iterations", 0), ("lookahead", -1)])
def test_bad_window_settings_are_refused_naming_the_field(field, value):
    params = _turbulent_start()
    ws = WindowSettings(**{field: value})
    with pytest.raises(ValueError, match=f"WindowSettings.{field} = {value}"):
        refine_starts([params], jnp.zeros((1, STEPS, 2)), ws)


def test_refine_starts_wants_one_sequence_per_start():
    params = _turbulent_start()
    with pytest.raises(ValueError, match=r"allowed: \(2, T, 2\)"):
        refine_starts([params, params], jnp.zeros((3, STEPS, 2)), SETTINGS)
