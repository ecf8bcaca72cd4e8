"""RK4 sub-step accuracy of the closed-loop 100 s episode (float64).

A fixed, representative action sequence from the training start (-50, -50):
pitch setpoint 7 deg throughout; roll 30 deg for 2 s (turning towards the core),
wings level for 4 s (the dash), then circling at 42 deg. It climbs ~6.2 kJ/kg.
The return R and the final position at physics_step_s in {0.005, 0.01, 0.02,
0.025, 0.05} are compared with a 0.002 s reference. The default step must be
within 0.1 J/kg of R and 1 cm of position; the full table (slow) is printed and
copied into docs/controller.md, section "RK4 step".
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from glider_jax import EnvParams, SoaringEnv
from glider_jax.env_params import DEFAULT_PHYSICS_STEP

pytestmark = pytest.mark.usefixtures("x64_module")

REFERENCE_STEP = 0.002
STEPS_TABLE = (0.005, 0.01, 0.02, 0.025, 0.05)
R_TOLERANCE = 0.1  # J/kg
POS_TOLERANCE = 0.01  # m
KEY = jax.random.PRNGKey(0)


def representative_actions() -> np.ndarray:
    """(100, 2) actions: turn to the core, dash, circle; pitch 7 deg."""
    actions = np.zeros((100, 2))
    actions[:, 0] = 0.7
    actions[:2, 1] = 0.5
    actions[6:, 1] = 0.7
    return actions


def episode(physics_step_s: float) -> tuple[float, np.ndarray, bool]:
    """(R in J/kg, final position (3,) in m, any termination) of the episode."""
    env = SoaringEnv()
    params = EnvParams(physics_step_s=physics_step_s)

    def run(actions):
        _, state = env.reset(KEY, params)

        def body(s, a):
            _, s, reward, terminated, _, _ = env.step_env(KEY, s, a, params)
            return s, (reward, terminated)

        state, (rewards, terminated) = jax.lax.scan(body, state, actions)
        return jnp.sum(rewards), state.flight.pos_ned, jnp.any(terminated)

    r, pos, term = jax.jit(run)(jnp.asarray(representative_actions()))
    return float(r), np.asarray(pos), bool(term)


@pytest.fixture(scope="module")
def reference(x64_module):
    return episode(REFERENCE_STEP)


def errors(result, reference) -> tuple[float, float]:
    """(|R - R_ref| in J/kg, |pos - pos_ref| in m)."""
    return (abs(result[0] - reference[0]),
            float(np.linalg.norm(result[1] - reference[1])))


def test_reference_episode_is_representative(reference):
    """It climbs (the circling finds the core) and is never terminated."""
    r, pos, terminated = reference
    print(f"reference: R = {r:.4f} J/kg, final position {np.round(pos, 3)} m")
    assert not terminated
    assert r > 5000.0
    assert np.hypot(pos[0], pos[1]) < 30.0


def test_default_step_is_accurate(reference):
    """The default 0.02 s step: within 0.1 J/kg of R and 1 cm of position."""
    result = episode(DEFAULT_PHYSICS_STEP)
    err_r, err_pos = errors(result, reference)
    print(f"physics_step_s {DEFAULT_PHYSICS_STEP}: |dR| {err_r:.2e} J/kg, "
          f"|dpos| {err_pos:.2e} m")
    assert not result[2]
    assert err_r < R_TOLERANCE
    assert err_pos < POS_TOLERANCE


@pytest.mark.slow
def test_error_table(reference):
    """Errors at every step size; they shrink with the step."""
    rows = []
    for dt in STEPS_TABLE:
        result = episode(dt)
        assert not result[2], dt
        rows.append((dt, *errors(result, reference), result[0]))
    print(f"\n| physics_step_s (s) | RK4 steps / s | abs R error (J/kg) | "
          f"position error (m) | R (J/kg) |  [reference {REFERENCE_STEP} s: "
          f"R = {reference[0]:.4f}]")
    for dt, err_r, err_pos, r in rows:
        print(f"| {dt} | {round(1 / dt)} | {err_r:.2e} | {err_pos:.2e} | {r:.4f} |")
    err = {dt: (er, ep) for dt, er, ep, _ in rows}
    assert err[0.005][0] < err[0.02][0] < err[0.05][0] + 1e-12
    assert err[0.005][1] < err[0.02][1] < err[0.05][1]
    for dt in (0.005, 0.01, 0.02, 0.025):
        assert err[dt][0] < R_TOLERANCE and err[dt][1] < POS_TOLERANCE, dt
