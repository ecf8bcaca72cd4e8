"""Evaluation: returns equal manual rollouts; batching, trajectories, termination."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from test_td3_helpers import ENV, PARAMS, CountEnv, CountParams, tiny_config

import agents


@pytest.fixture(scope="module")
def states():
    """Two freshly initialised agents (random actors are enough to fly)."""
    init, _, _ = agents.make_train_chunks(tiny_config(), ENV, PARAMS, 100)
    return jax.jit(jax.vmap(init))(jax.random.split(jax.random.PRNGKey(0), 2))


def _manual_return(policy, key) -> float:
    k_reset, _ = jax.random.split(key)
    obs, s = ENV.reset(k_reset, PARAMS)
    total, step = 0.0, jax.jit(ENV.step_env)
    act = jax.jit(agents.act)
    for _ in range(PARAMS.max_steps_in_episode):
        obs, s, r, term, trunc, _ = step(key, s, act(policy, obs), PARAMS)
        total += float(r)
        if bool(term | trunc):
            break
    assert bool(trunc)
    return total


def test_evaluate_equals_manual_rollout_sum(states):
    key = jax.random.PRNGKey(5)
    returns = agents.evaluate(states, ENV, PARAMS, key, episodes=2)
    assert returns.shape == (2, 2)
    keys = jax.random.split(key, 4).reshape(2, 2, 2)
    for i in range(2):
        policy = agents.policy_of(jax.tree.map(lambda x, i=i: x[i], states))
        for j in range(2):
            want = _manual_return(policy, keys[i, j])
            np.testing.assert_allclose(returns[i, j], want, rtol=1e-5)
    assert np.all(np.asarray(returns) < 0)


def test_batch_broadcast_and_trajectories(states):
    params = PARAMS.replace(g=jnp.array([[9.0, 10.0, 11.0]]))  # (1, 3)
    pol = jax.tree.map(lambda x: x[:, None], agents.policy_of(states))  # (2, 1)
    out = agents.evaluate_batch(pol, ENV, params, jax.random.PRNGKey(1),
                                episodes=1, max_steps=210, trajectories=True)
    ret, traj = out["returns"], out["trajectory"]
    assert ret.shape == (2, 3, 1)
    assert traj["obs"].shape == (2, 3, 1, 210, 3)
    assert traj["action"].shape == (2, 3, 1, 210, 1)
    valid = np.asarray(traj["valid"])
    assert np.all(valid.sum(-1) == 200) and np.all(traj["truncated"].sum(-1) == 1)
    np.testing.assert_allclose((traj["reward"] * valid).sum(-1), ret, rtol=1e-5)
    assert np.all(np.abs(np.asarray(traj["action"])) <= 2.0)
    assert len({float(x) for x in np.asarray(ret).ravel()}) == 6


def test_trajectories_need_max_steps(states):
    with pytest.raises(ValueError, match="max_steps"):
        agents.evaluate_batch(states, ENV, PARAMS, jax.random.PRNGKey(0),
                              trajectories=True)


def test_termination_ends_the_episode():
    env = CountEnv()
    cfg = tiny_config()
    init, _, _ = agents.make_train_chunks(cfg, env, env.default_params, 100)
    state = jax.jit(init)(jax.random.PRNGKey(0))
    params = CountParams(n=jnp.array([3, 5, 7]))
    returns = agents.evaluate(state, env, params, jax.random.PRNGKey(0), episodes=2)
    assert returns.shape == (3, 2)
    np.testing.assert_allclose(returns, [[3, 3], [5, 5], [7, 7]])


def test_repeated_evaluation_compiles_once(states, monkeypatch):
    """New keys and new parameter values reuse the compiled rollouts: the
    flyer's episode function traces once (chex.assert_max_traces raises at a
    second trace) and one compiled program is cached."""
    import importlib

    import chex
    from pendulum_env import PendulumEnv

    from agents.evaluate import batched_rollouts

    # the module (agents.evaluate, the attribute, is the function evaluate)
    evaluation = importlib.import_module("agents.evaluate")

    monkeypatch.setattr(evaluation, "rollout_one",
                        chex.assert_max_traces(evaluation.rollout_one, n=1))
    env = PendulumEnv()  # its own cache entry, whatever other tests compiled
    params = env.default_params
    for seed in range(3):
        params = params.replace(max_speed=params.max_speed + 0.5 * seed)
        agents.evaluate(states, env, params, jax.random.PRNGKey(seed), episodes=2)
    assert batched_rollouts(env, None, False)._cache_size() == 1


@pytest.fixture(scope="module")
def three_paper_agents():
    """Three of docs/paper-run's saved agents and the env they fly in."""
    from sweeps.saved import agent_env, load_agents

    policy, table = load_agents("docs/paper-run")
    return (jax.tree.map(lambda x: x[:3], policy), table[:3],
            agent_env("docs/paper-run"))


def _thermals(n: int):
    from glider_jax import ThermalField

    return ThermalField(x_c=np.linspace(0.0, 120.0, n), y_c=np.zeros(n),
                        w0=np.linspace(8.0, 5.0, n), radius=np.full(n, 50.0))


# each field size compiles its own flights (about 28 s of the default suite)
@pytest.mark.slow
@pytest.mark.parametrize("n_thermals", [1, 2, 4])
def test_any_thermal_field_flies_stacked_over_agents(three_paper_agents, n_thermals):
    """sweeps.flight_params(table, updraft=ThermalField(...)) through
    agents.evaluate: one R per agent, each equal to that agent flown alone; the
    field shared (not stacked; 3 thermals for 3 agents) flies the same."""
    from sweeps.saved import flight_params

    policy, table, env = three_paper_agents
    field = _thermals(n_thermals)
    params = flight_params(table, updraft=field)
    R = np.asarray(agents.evaluate(policy, env, params, jax.random.PRNGKey(0),
                                   episodes=1, max_steps=40))
    assert R.shape == (3, 1) and np.isfinite(R).all()
    one = jax.tree.map(lambda x: x[1], params)
    alone = agents.evaluate(jax.tree.map(lambda x: x[1], policy), env, one,
                            jax.random.PRNGKey(0), episodes=1, max_steps=40)
    # float32 rounding scales with the specific energies R is a difference of
    np.testing.assert_allclose(np.asarray(alone).ravel(), R[1], atol=0.1)
    if n_thermals == 1:
        shared = flight_params(table).replace(updraft=_thermals(3))  # one field
        stacked = flight_params(table, updraft=_thermals(3))
        np.testing.assert_allclose(
            agents.evaluate(policy, env, shared, jax.random.PRNGKey(0), episodes=1,
                            max_steps=40),
            agents.evaluate(policy, env, stacked, jax.random.PRNGKey(0), episodes=1,
                            max_steps=40), atol=1e-3)


@pytest.mark.slow
def test_turbulence_drawn_per_agent_flies_stacked(three_paper_agents):
    """Three different von Karman fields, one per agent, stacked by vmap: each
    flies as it does alone. 20 steps: a turbulent flight is chaotic, and the
    last bits of a batch of 3 against a batch of 1 grow to 0.015 J/kg by then
    and to 37 J/kg by 40 steps for docs/paper-run's third agent."""
    from glider_jax import GaussianUpdraft, von_karman_turbulence
    from sweeps.saved import flight_params

    policy, table, env = three_paper_agents
    fields = jax.vmap(lambda k: von_karman_turbulence(k, GaussianUpdraft(),
                                                      n_modes=8))(
        jax.random.split(jax.random.PRNGKey(3), 3))
    params = flight_params(table).replace(updraft=fields)
    R = np.asarray(agents.evaluate(policy, env, params, jax.random.PRNGKey(0),
                                   episodes=1, max_steps=20))
    alone = agents.evaluate(jax.tree.map(lambda x: x[2], policy), env,
                            jax.tree.map(lambda x: x[2], params),
                            jax.random.PRNGKey(0), episodes=1, max_steps=20)
    assert R.shape == (3, 1) and len(set(R.ravel().tolist())) == 3
    np.testing.assert_allclose(np.asarray(alone).ravel(), R[2], atol=0.1)
