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


def test_repeated_evaluation_compiles_once(states):
    """New keys and new parameter values reuse the compiled rollouts."""
    from pendulum_env import PendulumEnv

    from agents.evaluate import batched_rollouts

    env = PendulumEnv()  # its own cache entry, whatever other tests compiled
    params = env.default_params
    for seed in range(3):
        params = params.replace(max_speed=params.max_speed + 0.5 * seed)
        agents.evaluate(states, env, params, jax.random.PRNGKey(seed), episodes=2)
    assert batched_rollouts(env, None, False)._cache_size() == 1
