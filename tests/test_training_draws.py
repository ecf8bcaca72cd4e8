"""Every random draw of TD3's iteration has the distribution the loop's
docstring says (agents/td3/loop.py, _iteration_draws): warm-up actions
uniform on [-1, 1], exploration and target-smoothing noise standard normal,
replay indices uniform over the steps each transition may sample, and the
exploration noise enters the action at its configured scale. (The start
heading's draw: tests/test_start_heading.py; the air's:
tests/test_real_air_mixture.py; target smoothing's clip:
tests/test_td3_update_maths.py.)"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from test_td3_helpers import ENV, PARAMS, tiny_config

import agents
from agents.td3.loop import _act, _iteration_draws
from agents.td3.update import Nets

N = 4000  # iterations drawn: each statistic below has a few % of sampling error


@pytest.fixture(scope="module")
def drawn():
    config = tiny_config(policy_delay=2, update_every=2, batch_size=32)
    init, _, _ = agents.make_train_chunks(config, ENV, PARAMS, 100)
    state = jax.jit(init)(jax.random.PRNGKey(0))
    state = state.replace(buffer=state.buffer.replace(count=jnp.asarray(37)))

    def one(key):
        return _iteration_draws(config, state.replace(key=key))[1]

    keys = jax.random.split(jax.random.PRNGKey(1), N)
    return config, state, jax.device_get(jax.jit(jax.vmap(one))(keys))


def test_warmup_actions_are_uniform_on_the_action_box(drawn):
    _, _, d = drawn
    u = d.action.uniform.ravel()
    assert u.min() >= -1.0 and u.max() <= 1.0
    assert abs(u.mean()) < 0.01 and abs(u.var() - 1.0 / 3.0) < 0.01
    counts = np.histogram(u, bins=10, range=(-1.0, 1.0))[0]
    expected = u.size / 10
    assert ((counts - expected) ** 2 / expected).sum() < 30.0  # chi2(9): p ~ 4e-4


@pytest.mark.parametrize("field", ["explore", "target"])
def test_exploration_and_smoothing_noise_are_standard_normal(drawn, field):
    _, _, d = drawn
    x = (d.action.explore if field == "explore" else d.target).ravel()
    assert abs(x.mean()) < 0.02 and abs(x.std() - 1.0) < 0.02
    # the tails of a normal, not of a uniform or a clipped draw
    assert abs(np.mean(np.abs(x) > 1.96) - 0.05) < 0.005
    assert x.max() > 3.0 and x.min() < -3.0


def test_replay_indices_are_uniform_over_what_each_transition_may_sample(drawn):
    """With 37 steps held and 2 env steps per transition, transition j samples
    uniformly from the 37 + 2 (j + 1) steps held after its own adds."""
    config, _, d = drawn
    idx = np.asarray(d.idx)  # (N, policy_delay, batch)
    for j in range(config.policy_delay):
        size = 37 + config.update_every * (j + 1)
        got = idx[:, j].ravel()
        assert got.min() == 0 and got.max() == size - 1
        counts = np.bincount(got, minlength=size)
        expected = got.size / size
        chi2 = ((counts - expected) ** 2 / expected).sum()
        assert chi2 < size + 5 * np.sqrt(2 * size), (j, chi2)  # ~5 sd of chi2


def test_exploration_noise_enters_at_its_scale_after_the_warmup(drawn):
    config, state, d = drawn
    nets = Nets(config, ENV.action_space(PARAMS).shape[0])
    state = state.replace(step=jnp.asarray(config.warmup_steps + 1))
    noise = jnp.asarray(d.action.explore[:, 0, 0])  # (N, action_dim)
    acts = jax.vmap(lambda n: _act(config, nets, state, jnp.zeros_like(n), n))(noise)
    mean = _act(config, nets, state, jnp.zeros_like(noise[0]), jnp.zeros_like(noise[0]))
    inside = np.abs(np.asarray(mean)) < 0.5  # far from the clip at +-1
    spread = np.asarray(acts - mean)[:, inside]
    np.testing.assert_allclose(spread.std(axis=0), config.exploration_noise, rtol=0.05)
    warm = state.replace(step=jnp.asarray(0))
    uniform = jnp.asarray(d.action.uniform[:, 0, 0])
    got = jax.vmap(lambda u: _act(config, nets, warm, u, jnp.zeros_like(u)))(uniform)
    np.testing.assert_array_equal(np.asarray(got), np.asarray(uniform))
