"""B2, pilots.optimum: the open-loop optimum through the simulator.

- The surrogate's hard R equals SoaringEnv.step_env's R (same physics step), with
  and without a break condition firing.
- The gradient the optimiser climbs matches central finite differences (float64,
  a 3 s horizon).
- Given only a poor initialisation (wings level past the updraft), a few Adam
  steps beat it by a stated margin: a wrong-signed or inert gradient step leaves
  the result at the initialisation.
- run_optimum refuses to overwrite optimum.csv.
- slow: the result is never worse than an initialisation it is given (100 s
  episodes); from the updraft centre it reaches 95 % of docs/airframe.md's
  steady-circling estimate (7.2 kJ/kg -> 6840 J/kg); run_optimum writes its files.
"""

from __future__ import annotations

import csv
import json
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from glider_jax import make_env_params
from pilots import optimum as op

DEG = math.pi / 180.0
KEY = jax.random.PRNGKey(0)


def constant_actions(params, pitch_deg, roll_deg, steps=None):
    """(T, 2) actions holding one (pitch, roll) setpoint pair, degrees in."""
    t = params.episode_steps if steps is None else steps
    a = jnp.array([pitch_deg * DEG / params.pitch_limit,
                   roll_deg * DEG / params.roll_limit])
    return jnp.broadcast_to(a, (t, 2))


@pytest.mark.parametrize(("start_x", "min_altitude"), [(-20.0, 20.0), (-300.0, 97.0)])
def test_surrogate_hard_return_is_step_env_return(start_x, min_altitude):
    """Hard R of the surrogate at the env's physics step = step_env's R (J/kg); far
    from the updraft with min_altitude 97 m the glider sinks out before 12 s."""
    params = make_env_params(start_x=start_x, start_y=10.0, episode_steps=12,
                             min_altitude=min_altitude)
    rng = np.random.default_rng(3)
    acts = jnp.stack([constant_actions(params, 8.0, 42.0),
                      jnp.asarray(rng.uniform(-0.9, 0.9, (12, 2)))])
    exact = jax.jit(jax.vmap(lambda a: op.rollout(params, a)))(acts)
    hard = jax.jit(jax.vmap(lambda a: op.surrogate_returns(
        params, op.to_free(a), 0.1, params.substeps)[1]))(acts)
    steps = np.asarray(exact[1].counted.sum(axis=1))
    if min_altitude > 90.0:
        assert steps.min() < 12  # the break condition fired
    np.testing.assert_allclose(np.asarray(hard), np.asarray(exact[0]), rtol=1e-5,
                               atol=1e-3)
    np.testing.assert_allclose(np.asarray(exact[0]),
                               np.asarray(exact[1].reward.sum(axis=1)), atol=1e-3)


@pytest.mark.slow  # default suite under 10 min on 2 cores
def test_gradient_matches_central_differences(x64):
    """d(soft R)/dz by reverse mode vs central differences, float64, 3 steps."""
    params = make_env_params(start_x=-30.0, start_y=-30.0, episode_steps=3,
                             physics_step_s=0.05)
    rng = np.random.default_rng(0)
    z = jnp.asarray(rng.normal(0.0, 0.5, (3, 2)))
    settings = op.OptimiseSettings()

    def soft(zz):
        return op.surrogate_returns(params, zz, 0.2, 20, settings)[0]

    grad = np.asarray(jax.jit(jax.grad(soft))(z))
    f = jax.jit(soft)
    eps = 1e-5
    fd = np.zeros_like(grad)
    for idx in np.ndindex(z.shape):
        dz = jnp.zeros_like(z).at[idx].set(eps)
        fd[idx] = (float(f(z + dz)) - float(f(z - dz))) / (2 * eps)
    assert np.abs(grad).max() > 1.0  # the check is not vacuous
    np.testing.assert_allclose(grad, fd, rtol=1e-5, atol=1e-4 * np.abs(fd).max())


#: The stated margin (J/kg) by which 10 coarse Adam steps must beat the poor
#: initialisation below (measured: 273 -> 503 J/kg).
POOR_INIT_MARGIN = 100.0


@pytest.mark.slow  # 20 s; keeps the default suite under 10 min
def test_optimum_beats_a_poor_initialisation():
    """From 20 m east of the updraft's axis, heading north, wings level at zero
    pitch for 20 s: the only initialisation (restarts = 1, so no generated
    circling start can carry the result); 10 coarse Adam steps must gain
    POOR_INIT_MARGIN J/kg over it. Both Rs are exact (step_env) scores: R is the
    sum of the returned trajectory's rewards, and init_R the initialisation's."""
    params = make_env_params(start_x=-40.0, start_y=20.0, physics_step_s=0.05,
                             episode_steps=20)
    poor = constant_actions(params, 0.0, 0.0)
    res = op.optimise_episode(params, KEY, restarts=1, iterations=10,
                              fine_iterations=0, keep=1, init_actions=poor[None],
                              coarse_step_s=0.1)
    poor_r, best_r = float(res.init_R), float(res.R)
    np.testing.assert_allclose(np.asarray(res.init_all_R), [poor_r])
    assert best_r == pytest.approx(float(res.trajectory.reward.sum()), rel=1e-6)
    assert best_r >= poor_r + POOR_INIT_MARGIN, (poor_r, best_r)
    assert float(np.abs(np.asarray(res.actions) - np.asarray(poor)).max()) > 0.05
    np.testing.assert_allclose(np.asarray(res.setpoints_rad),
                               np.asarray(res.actions) * [10 * DEG, 60 * DEG],
                               rtol=1e-6)
    assert res.trajectory.altitude.shape == (params.episode_steps + 1,)
    assert int(res.steps) == params.episode_steps


@pytest.mark.slow
def test_never_worse_than_given_initialisation():
    """R >= the exact R of a fixed policy given as a start; R is its own re-score."""
    params = make_env_params(start_x=0.0, start_y=0.0, physics_step_s=0.05)
    given = jnp.stack([constant_actions(params, 8.0, 42.0),
                       constant_actions(params, 5.0, -30.0)])
    given_r = np.asarray(jax.jit(jax.vmap(lambda a: op.episode_return(params, a)))(
        given))
    res = op.optimise_episode(params, KEY, restarts=4, iterations=2,
                              fine_iterations=1, keep=2, init_actions=given,
                              coarse_step_s=0.1)
    # Exact in its own scoring; float32 batch rounding (~1e-6 relative) outside it.
    assert float(res.R) >= float(res.init_R) >= float(res.init_all_R.max())
    np.testing.assert_allclose(np.asarray(res.init_all_R[:2]), given_r, rtol=1e-5)
    assert float(res.R) >= given_r.max() * (1 - 1e-5)
    rescored = float(jax.jit(op.episode_return)(params, res.actions))
    assert rescored == pytest.approx(float(res.R), rel=1e-5)
    np.testing.assert_allclose(np.asarray(res.setpoints_rad),
                               np.asarray(res.actions) * [10 * DEG, 60 * DEG],
                               rtol=1e-6)
    assert res.trajectory.altitude.shape == (params.episode_steps + 1,)
    assert int(res.steps) == params.episode_steps  # circling never breaks off


def test_initial_actions_are_in_range_and_structured():
    params = make_env_params(start_x=50.0, start_y=-50.0)
    settings = op.make_settings(restarts=12)
    acts = np.asarray(jax.jit(lambda k: op.initial_actions(params, k, settings))(KEY))
    assert acts.shape == (12, params.episode_steps, 2)
    assert np.all(np.abs(acts) <= 1.0)
    roll_deg = acts[:8, 0, 1] * 60.0
    assert np.any(roll_deg > 30) and np.any(roll_deg < -30)  # both directions
    assert np.all(np.ptp(acts[:8], axis=1) == 0)  # the constant ones are constant


def test_run_optimum_refuses_to_overwrite(tmp_path):
    from sweeps.stages.optimum import run_optimum

    (tmp_path / "optimum.csv").write_text("start_x,start_y,R\n")
    with pytest.raises(FileExistsError, match="optimum.csv"):
        run_optimum(tmp_path)


@pytest.mark.slow
def test_run_optimum_writes_rows_and_trajectories(tmp_path):
    from sweeps.stages.optimum import run_optimum

    starts = ((-50.0, -50.0), (70.7, 0.0))
    rows = run_optimum(tmp_path, restarts=2, iterations=1, fine_iterations=1,
                       keep=1, starts=starts, coarse_step_s=0.1)
    with (tmp_path / "optimum.csv").open() as f:
        read = list(csv.DictReader(f))
    assert [(float(r["start_x"]), float(r["start_y"])) for r in read] == list(starts)
    for row, disk in zip(rows, read, strict=True):
        assert float(disk["R"]) == pytest.approx(row["R"])
        assert len(json.loads(disk["roll_deg"])) == 100
        assert max(abs(v) for v in json.loads(disk["pitch_deg"])) <= 10.0 + 1e-9
    npz = np.load(tmp_path / "optimum_trajectories.npz")
    assert npz["altitude"].shape == (2, 101)
    np.testing.assert_allclose(npz["R"], [r["R"] for r in rows], rtol=1e-6)


@pytest.mark.slow
def test_centre_reaches_95_percent_of_the_circling_estimate():
    """docs/airframe.md: about 7.2 kJ/kg from the centre; 95 % of it is 6840 J/kg."""
    params = make_env_params(start_x=0.0, start_y=0.0)
    res = op.optimise_episode(params, KEY, restarts=16, keep=4)
    assert float(res.R) >= 6840.0
    assert float(res.R) >= float(res.init_R)
