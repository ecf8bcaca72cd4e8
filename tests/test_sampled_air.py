"""EnvParams.sampled_air (closed_loop.hold_setpoints): the air read once per RK4
step and taken linear in time between the samples converges to the same flight
at second order in the RK4 step, its error at the default step is millimetres
over a turning flight in light turbulence, and it evaluates the field
substeps + 1 times an agent step instead of 4 x substeps."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from glider_jax import (
    GaussianUpdraft,
    SoaringEnv,
    make_env_params,
    von_karman_turbulence,
)
from glider_jax.env_params import DEFAULT_PHYSICS_STEP

ENV = SoaringEnv()
#: A steady turn in light turbulence of 32 modes (real air's training count).
SETPOINTS = jnp.array([0.2, 0.5])


def _flights(keys, sampled: bool, physics_step: float = DEFAULT_PHYSICS_STEP,
             seconds: int = 10, turbulent: bool = True):
    """(final NED positions (n, 3) m, R (n,) J/kg) of one turning flight per key,
    each in its own light-turbulence field (else the paper's air), in the dtype
    the test runs in (float64 under ``x64``)."""

    def one(key):
        params = make_env_params().replace(sampled_air=sampled,
                                           physics_step_s=physics_step)
        if turbulent:
            params = params.replace(updraft=von_karman_turbulence(
                key, GaussianUpdraft(), n_modes=32))
        _, state = ENV.reset(key, params)

        def body(s, _):
            _, s, r, *_ = ENV.step_env(None, s, SETPOINTS, params)
            return s, r

        state, rewards = jax.lax.scan(body, state, None, length=seconds)
        return state.flight.pos_ned, rewards.sum()

    return jax.jit(jax.vmap(one))(keys)


def _errors(got, ref) -> tuple[float, float]:
    """Median over the flights of |position error| (m) and |R error| (J/kg)."""
    pos = np.linalg.norm(np.asarray(got[0]) - np.asarray(ref[0]), axis=-1)
    return float(np.median(pos)), float(np.median(np.abs(got[1] - ref[1])))


@pytest.mark.slow  # four float64 programs of 4 flights: about a minute
def test_sampled_air_converges_at_second_order_to_the_exact_flight(x64):
    keys = jax.random.split(jax.random.PRNGKey(3), 4)
    dt = DEFAULT_PHYSICS_STEP
    ref = _flights(keys, False, dt / 4, 10)  # every stage read, a quarter step
    at_dt = _errors(_flights(keys, True, dt, 10), ref)
    at_half = _errors(_flights(keys, True, dt / 2, 10), ref)
    for coarse, fine in zip(at_dt, at_half, strict=True):
        assert 3.0 < coarse / fine < 5.5  # halving the step: about a quarter
    assert at_dt[0] < 0.01  # m after 10 s of turning in turbulence
    assert at_dt[1] < 0.05  # J/kg of R


def test_sampled_air_reads_the_field_once_per_rk4_step_and_at_the_start():
    """Counted by tracing: fori_loop traces its body once, so each read of the
    field in the loop appears once: 4 reads (one per RK4 stage) for every-stage
    air, 2 (the first sample before the loop, one in its body) for sampled."""
    reads = []

    class Counting(GaussianUpdraft):
        def wind_ned(self, pos_ned, t):
            reads.append(1)
            return super().wind_ned(pos_ned, t)

    traced = {}
    for sampled in (False, True):
        params = make_env_params().replace(updraft=Counting(), sampled_air=sampled)
        _, state = ENV.reset(jax.random.PRNGKey(0), params)
        reads.clear()
        jax.make_jaxpr(lambda s, p=params: ENV.step_env(None, s, SETPOINTS, p))(
            state)
        traced[sampled] = len(reads)
    # each read: the CG's wind and both wingtips' updrafts (3 calls); the cues
    # before and after the step read the field alike in both
    assert traced[False] - traced[True] == 3 * (4 - 2)


def test_sampled_air_flies_the_papers_air_as_every_stage_does():
    keys = jax.random.split(jax.random.PRNGKey(5), 4)

    def fly(sampled):
        return np.asarray(_flights(keys, sampled, seconds=30, turbulent=False)[1])

    exact, sampled = fly(False), fly(True)
    # a 50 m Gaussian changes little over a 0.2 m step: within 0.1 J/kg of R
    np.testing.assert_allclose(sampled, exact, atol=0.1)
    assert np.all(exact > 100.0)  # the turn climbs: R is not trivially equal


def test_only_real_air_training_reads_the_air_once_per_rk4_step():
    from sweeps import recipe
    from sweeps.spec import preset

    for name, sampled in (("real-air", True), ("paper", False), ("quick", False)):
        spec = preset(name)
        agent = spec.agents()[0]
        assert recipe.train_params(spec, agent).sampled_air is sampled, name
        # validation and evaluation read every stage
        assert recipe.eval_params(agent.train_start, agent.cues).sampled_air is False
