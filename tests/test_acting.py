"""agents.acting, the one rollout primitive: its episode semantics, and every pilot
that flies through it (the classical pilot, the optimum's open loop) against a
plain Python loop of env.step_env written here."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from test_td3_helpers import CountEnv, CountParams

from agents import acting
from glider_jax import SoaringEnv, make_env_params
from pilots import optimum
from pilots.thermalling import ThermallingPilot, fly_pilot


def _counting_pilot(pilot_state, obs, env_state, key):
    """Action 0; counts its own calls; records the observation's first entry."""
    return jnp.zeros(2), pilot_state + 1, {"seen": obs[0]}


def test_unroll_stops_at_termination_and_freezes():
    """CountEnv terminates on step 5 (reward 1 each): R = 5 with the terminated
    step counted; later steps are invalid, add nothing and leave state, obs and
    the pilot state as they were at the end."""
    env, params = CountEnv(), CountParams(n=jnp.asarray(5))
    flight = acting.start(env, params, jax.random.PRNGKey(0), jnp.zeros((), jnp.int32))
    final, rec = jax.jit(lambda f: acting.unroll(
        env, params, _counting_pilot, f, jax.random.PRNGKey(1), 8))(flight)
    assert float(final.ret) == 5.0
    assert not bool(final.alive)
    np.testing.assert_array_equal(rec["valid"], [1, 1, 1, 1, 1, 0, 0, 0])
    np.testing.assert_array_equal(rec["terminated"], [0, 0, 0, 0, 1, 0, 0, 0])
    assert int(final.env_state.t) == 5 and int(final.pilot_state) == 5
    np.testing.assert_array_equal(rec["extras"]["seen"], [0, 1, 2, 3, 4, 5, 5, 5])


def test_unroll_until_done_equals_fixed_length_return():
    env, params = CountEnv(), CountParams(n=jnp.asarray(7))
    flight = acting.start(env, params, jax.random.PRNGKey(0), jnp.zeros((), jnp.int32))
    done = acting.unroll_until_done(env, params, _counting_pilot, flight,
                                    jax.random.PRNGKey(2))
    capped = acting.unroll_until_done(env, params, _counting_pilot, flight,
                                      jax.random.PRNGKey(2), max_steps=3)
    assert float(done.ret) == 7.0 and not bool(done.alive)
    assert float(capped.ret) == 3.0 and bool(capped.alive)


def _python_loop_return(env, params, act, state, steps) -> tuple[float, int]:
    """R (J/kg, the terminated step included) and steps flown, by a plain loop."""
    step = jax.jit(env.step_env)
    total = 0.0
    for i in range(steps):
        _, state, reward, term, trunc, _ = step(jax.random.PRNGKey(i), state,
                                                act(i, state), params)
        total += float(reward)
        if bool(term | trunc):
            return total, i + 1
    return total, steps


@pytest.mark.slow  # default suite under 10 min on 2 cores
def test_classical_pilot_flight_equals_a_python_loop():
    """fly_pilot (acting.unroll) against a loop of pilot.act + step_env."""
    env = SoaringEnv()
    params = make_env_params(start_x=-40.0, start_y=30.0, episode_steps=25)
    pilot = ThermallingPilot()
    key = jax.random.PRNGKey(4)
    ret, traj = jax.jit(lambda k: fly_pilot(pilot, env, params, k))(key)
    k_reset, k_loop = jax.random.split(key)
    _, state = env.reset(k_reset, params)
    keys = jax.random.split(k_loop, params.episode_steps)
    act_jit = jax.jit(lambda ps, s, k: pilot.act(ps, s, params, k))
    ps, total = pilot.init(state, params), 0.0
    step = jax.jit(env.step_env)
    for k in keys:
        action, ps = act_jit(ps, state, k)
        _, state, reward, term, trunc, _ = step(k, state, action, params)
        total += float(reward)
        if bool(term | trunc):
            break
    np.testing.assert_allclose(float(ret), total, rtol=1e-5, atol=1e-3)
    assert int(np.asarray(traj["valid"]).sum()) == params.episode_steps


def test_optimum_rollout_equals_a_python_loop_through_termination():
    """The optimum's exact scoring (an open-loop pilot on acting.unroll) sums the
    rewards up to the terminated step, as a loop does; 97 m floor: it sinks out."""
    env = SoaringEnv()
    params = make_env_params(start_x=-300.0, start_y=10.0, episode_steps=12,
                             min_altitude=97.0)
    actions = jnp.tile(jnp.array([0.8, 0.0]), (12, 1))
    R, traj = jax.jit(lambda a: optimum.rollout(params, a))(actions)
    _, state = env.reset(jax.random.PRNGKey(0), params)
    total, flown = _python_loop_return(env, params, lambda i, s: actions[i], state,
                                       12)
    assert flown < 12  # the break condition fired
    assert int(np.asarray(traj.counted).sum()) == flown
    np.testing.assert_allclose(float(R), total, rtol=1e-5, atol=1e-3)
