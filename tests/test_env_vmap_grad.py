"""vmap over EnvParams and jax.grad through episodes (float64).

- 1024 different EnvParams (start position and heading, cue mask and fixed
  values, updraft w0 and centre) stepped together give what stepping a sample of
  them one at a time gives.
- jax.grad of an episode's return R with respect to its actions matches central
  finite differences.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from glider_jax import EnvParams, SoaringEnv

pytestmark = pytest.mark.usefixtures("x64_module")

N_BATCH = 1024
N_CHECK = 8
N_STEPS = 2
KEY = jax.random.PRNGKey(42)


def batched_params(n: int, rng: np.random.Generator) -> EnvParams:
    """n different EnvParams as one pytree with a leading axis on every leaf."""
    base = EnvParams()
    stacked = jax.tree.map(
        lambda x: np.broadcast_to(np.asarray(x, np.float64),
                                  (n, *np.shape(x))).copy(), base)
    updraft = stacked.updraft.replace(
        w0=rng.uniform(2.0, 10.0, n), x_c=rng.uniform(-20.0, 20.0, n))
    return stacked.replace(
        start_x=rng.uniform(-80.0, 80.0, n),
        start_y=rng.uniform(-80.0, 80.0, n),
        start_heading=rng.uniform(-np.pi, np.pi, n),
        start_altitude=rng.uniform(60.0, 300.0, n),
        cue_mask=(rng.uniform(size=(n, 12)) < 0.5).astype(np.float64),
        cue_fixed=rng.normal(size=(n, 12)),
        updraft=updraft,
    )


def rollout(env: SoaringEnv, key, params, actions):
    """reset, then one step_env per action (a scan, so it compiles one step).

    Returns (observations (T + 1, 12), rewards (T,), done flags (T,), final state).
    """
    obs0, state = env.reset(key, params)

    def body(state, action):
        obs, state, reward, term, trunc, _ = env.step_env(key, state, action, params)
        return state, (obs, reward, term | trunc)

    state, (obs, rewards, dones) = jax.lax.scan(body, state, actions)
    return jnp.concatenate([obs0[None], obs]), rewards, dones, state


@pytest.fixture(scope="module")
def batch(x64_module):
    """The batched rollout and its inputs."""
    env = SoaringEnv()
    rng = np.random.default_rng(0)
    params = batched_params(N_BATCH, rng)
    params.validate()  # batched leaves validate too
    keys = jax.random.split(KEY, N_BATCH)
    actions = rng.uniform(-1.0, 1.0, (N_BATCH, N_STEPS, 2))
    run = jax.jit(jax.vmap(lambda k, p, a: rollout(env, k, p, a)))
    return env, keys, params, actions, run(keys, params, jnp.asarray(actions))


def test_vmapped_params_match_individual_steps(batch):
    env, keys, params, actions, (obs, rewards, dones, state) = batch
    assert obs.shape == (N_BATCH, N_STEPS + 1, 12)
    assert np.all(np.isfinite(np.asarray(obs)))
    single = jax.jit(lambda k, p, a: rollout(env, k, p, a))
    idx = np.random.default_rng(1).choice(N_BATCH, N_CHECK, replace=False)
    for i in idx:
        p_i = jax.tree.map(lambda x, i=i: x[i], params)
        o, r, d, s = single(keys[i], p_i, jnp.asarray(actions[i]))
        np.testing.assert_allclose(np.asarray(o), np.asarray(obs[i]),
                                   rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(np.asarray(r), np.asarray(rewards[i]),
                                   rtol=1e-10, atol=1e-10)
        np.testing.assert_array_equal(np.asarray(d), np.asarray(dones[i]))
        np.testing.assert_allclose(np.asarray(s.flight.pos_ned),
                                   np.asarray(state.flight.pos_ned[i]), rtol=1e-12)


def test_batch_members_differ(batch):
    """The parameters really reach the dynamics and the observation."""
    _, _, params, _, (obs, rewards, _, state) = batch
    pos = np.asarray(state.flight.pos_ned)
    assert np.unique(np.round(pos[:, 0], 6)).size == N_BATCH
    assert np.unique(np.round(np.asarray(rewards[:, -1]), 6)).size > N_BATCH // 2
    # Where a cue is masked the observation shows the fixed value.
    mask = np.asarray(params.cue_mask)[:, None, :]
    fixed = np.broadcast_to(np.asarray(params.cue_fixed)[:, None, :], obs.shape)
    np.testing.assert_array_equal(np.asarray(obs)[np.broadcast_to(mask, obs.shape)
                                                  == 0],
                                  fixed[np.broadcast_to(mask, obs.shape) == 0])


GRAD_STEPS = 6
FD_EPS = 1e-6


@pytest.fixture(scope="module")
def episode_return(x64_module):
    """R(actions) of a GRAD_STEPS-step episode from the default start, jitted."""
    env = SoaringEnv()
    params = EnvParams()

    def ret(actions):
        _, rewards, _, _ = rollout(env, KEY, params, actions)
        return jnp.sum(rewards)

    return ret


def test_grad_of_return_matches_finite_differences(episode_return):
    """jax.grad of R w.r.t. the 6 x 2 actions vs central differences, float64.

    The differences reuse the compiled value_and_grad (its value output), so
    only one function is compiled.
    """
    actions = jnp.asarray(np.random.default_rng(3).uniform(
        -0.8, 0.8, (GRAD_STEPS, 2)))
    value_and_grad = jax.jit(jax.value_and_grad(episode_return))
    value, grad = value_and_grad(actions)
    fd = np.zeros(actions.shape)
    for idx in np.ndindex(*actions.shape):
        up = value_and_grad(actions.at[idx].add(FD_EPS))[0]
        down = value_and_grad(actions.at[idx].add(-FD_EPS))[0]
        fd[idx] = (float(up) - float(down)) / (2 * FD_EPS)
    grad = np.asarray(grad)
    print(f"R = {float(value):.4f} J/kg; dR/da {np.round(grad.ravel(), 4)}")
    print(f"max |grad - fd| {np.max(np.abs(grad - fd)):.2e}")
    assert np.all(np.abs(grad) > 0.0)
    np.testing.assert_allclose(grad, fd, rtol=1e-5, atol=1e-6 * np.max(np.abs(fd)))
