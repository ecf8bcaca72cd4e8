"""TD3 learns the pendulum swing-up (CleanRL / SB3 reach about -150 to -200)."""

from __future__ import annotations

import jax
import numpy as np
import pytest
from test_td3_helpers import ENV, PARAMS

import agents


@pytest.mark.slow
def test_td3_swings_up_the_pendulum_within_20k_steps():
    cfg = agents.TD3Config(total_steps=20_000)  # defaults: 64-64 nets, 1000 warm-up
    keys = jax.random.split(jax.random.PRNGKey(0), 4)
    state, metrics = jax.jit(jax.vmap(agents.make_train(cfg, ENV, PARAMS)))(keys)
    returns = agents.evaluate(state, ENV, PARAMS, jax.random.PRNGKey(99), episodes=10)
    per_seed = np.asarray(returns).mean(axis=1)
    print("eval return per seed:", per_seed.round(1))
    assert returns.shape == (4, 10)
    assert np.median(per_seed) > -250, per_seed
    # the training episodes improved too (first block is the random warm-up)
    train_ret = np.asarray(metrics["mean_return"])
    assert np.all(train_ret[:, -5:].mean(axis=1) > train_ret[:, 0])
