"""agents.from_gymnax: a gymnax 1.x environment under agents' Env contract.

The references are gymnax's own: its ``step`` (which the adapter's must equal),
its ``step_env`` (done and info["discount"]) and the physics of its envs (a
CartPole episode ends because the pole or cart left its bounds).
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import agents

gymnax = pytest.importorskip("gymnax")


@pytest.fixture(scope="module")
def pendulum():
    genv, params = gymnax.make("Pendulum-v1")
    return genv, params, agents.from_gymnax(genv, params)


def test_importing_agents_leaves_gymnax_unimported():
    """gymnax is an optional extra: agents (the adapter included) runs without it."""
    code = ("import sys, agents, agents.gymnax_adapter; "
            "assert 'gymnax' not in sys.modules, 'gymnax imported'")
    subprocess.run([sys.executable, "-c", code], check=True,
                   cwd=Path(__file__).resolve().parents[1])


def test_adapted_env_meets_the_contract_and_the_td3_checks(pendulum):
    genv, params, env = pendulum
    assert isinstance(env, agents.Env)
    assert env.default_params is params
    assert agents.from_gymnax(genv).default_params == genv.default_params
    assert env.observation_space(params).shape == (3,)
    space = env.action_space(params)
    assert space.shape == (1,) and (space.low, space.high) == (-2.0, 2.0)
    agents.validate_config(agents.TD3Config(), env, params)  # raises if unfit


def test_step_is_gymnax_step_across_the_time_limit(pendulum):
    """201 steps (the 200-step limit once): obs, reward, flags and final obs
    equal gymnax's own step bit for bit; at the limit truncated (not
    terminated: discount 1), the returned obs the reset's and
    final_observation the obs before it, which step_env returns alone."""
    genv, params, env = pendulum
    step, own = jax.jit(env.step), jax.jit(genv.step)
    step_env = jax.jit(env.step_env)
    obs, state = env.reset(jax.random.PRNGKey(0), params)
    g_state = state
    for t in range(201):
        key, a = jax.random.PRNGKey(100 + t), jnp.array([np.sin(t / 9.0)])
        raw = step_env(key, state, a, params)
        out = step(key, state, a, params)
        ref = own(key, g_state, a, params)
        chex.assert_trees_all_equal(out, ref)  # obs, state, reward, flags, info
        np.testing.assert_array_equal(out[5]["final_observation"], raw[0])
        assert bool(out[4]) == (t == 199) and not bool(out[3])
        assert float(raw[5]["discount"]) == 1.0
        if t == 199:
            k_reset = jax.random.split(key)[1]
            np.testing.assert_array_equal(out[0], genv.reset_env(k_reset,
                                                                 params)[0])
            assert int(out[1].time) == 0 and int(raw[1].time) == 200
            assert not np.allclose(out[0], raw[0])
        state, g_state = out[1], ref[1]


def test_cartpole_fall_is_terminated_with_the_final_obs():
    """Pushing right until the episode ends: the end is terminated (gymnax's
    done with discount 0), not truncated; the final observation is beyond the
    bounds (|x| > 2.4 m or |theta| > 12 deg) and the returned one a fresh start
    (every entry within [-0.05, 0.05])."""
    genv, params = gymnax.make("CartPole-v1")
    env = agents.from_gymnax(genv, params)
    step = jax.jit(env.step)
    obs, state = env.reset(jax.random.PRNGKey(1), params)
    for t in range(params.max_steps_in_episode):
        obs, state, r, term, trunc, info = step(jax.random.PRNGKey(t), state, 1,
                                                params)
        assert float(r) == 1.0
        if bool(term | trunc):
            break
    assert 0 < t < 100 and bool(term) and not bool(trunc)
    assert float(info["discount"]) == 0.0
    final = np.asarray(info["final_observation"])
    assert abs(final[0]) > params.x_threshold or (
        abs(final[2]) > params.theta_threshold_radians)
    assert np.all(np.abs(np.asarray(obs)) <= 0.05) and int(state.time) == 0


class _FoldedLimit(gymnax.environments.classic_control.Pendulum):
    """An older-style env: its step_env ends the episode after 5 steps itself,
    with discount 1 (a time limit inside done)."""

    def step_env(self, key, state, action, params):
        obs, state, reward, _, info = super().step_env(key, state, action, params)
        return obs, state, reward, state.time >= 5, {**info, "discount": 1.0}


def test_done_with_discount_one_is_truncated():
    genv = _FoldedLimit()
    env = agents.from_gymnax(genv)
    step = jax.jit(env.step)
    obs, state = env.reset(jax.random.PRNGKey(0), None)
    flags = []
    for t in range(6):
        obs, state, _, term, trunc, info = step(jax.random.PRNGKey(t), state,
                                                jnp.zeros(1), None)
        flags.append((bool(term), bool(trunc)))
    assert flags == [(False, False)] * 4 + [(False, True), (False, False)]


def test_wrappers_and_other_objects_are_refused():
    from gymnax.wrappers import LogWrapper

    genv, _ = gymnax.make("Pendulum-v1")
    with pytest.raises(TypeError, match="bare gymnax environment, not the "
                                        "wrapper LogWrapper"):
        agents.from_gymnax(LogWrapper(genv))
    with pytest.raises(TypeError, match="lacks step_env"):
        agents.from_gymnax(object())


@pytest.mark.slow  # about 1.5-3 min on 2 CPU cores
def test_td3_learns_gymnax_pendulum_within_20k_steps(pendulum):
    """TD3 with its defaults (64-64 nets, 1,000 warm-up steps) through the
    adapter, two seeds: each one's deterministic policy averages above -250
    over 10 episodes (CleanRL / SB3 reach about -150 to -200)."""
    genv, params, env = pendulum
    cfg = agents.TD3Config(total_steps=20_000)
    t0 = time.perf_counter()
    keys = jax.random.split(jax.random.PRNGKey(0), 2)
    state, metrics = jax.jit(jax.vmap(agents.make_train(cfg, env, params)))(keys)
    jax.block_until_ready(state)
    returns = agents.evaluate(state, env, params, jax.random.PRNGKey(99),
                              episodes=10)
    per_seed = np.asarray(returns).mean(axis=1)
    print(f"gymnax Pendulum-v1, 20k steps: eval return per seed "
          f"{per_seed.round(1)}; {time.perf_counter() - t0:.0f} s")
    assert returns.shape == (2, 10)
    assert np.all(per_seed > -250), per_seed
    train_ret = np.asarray(metrics["mean_return"])
    assert np.all(train_ret[:, -5:].mean(axis=1) > train_ret[:, 0])
