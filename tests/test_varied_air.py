"""Air drawn per episode (glider_jax.varied_air): the draw's ranges and
reproducibility, one air for a whole episode and a new one after the reset, the
widest air's bounds above every draw's, and (slow) TD3 training in it."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from glider_jax import make_env_params
from glider_jax.varied_air import (
    TYPICAL_CUE_NOISE,
    AirDistribution,
    VariedAirEnv,
    draw_air,
    widest_air,
)

DIST = AirDistribution()


def _draws(n: int = 256):
    keys = jax.random.split(jax.random.PRNGKey(0), n)
    return jax.vmap(lambda k: draw_air(DIST, k))(keys)


@pytest.mark.slow  # default suite under 10 min on 2 cores
def test_draws_stay_in_their_ranges_and_repeat_from_a_key():
    air, noise = _draws()
    w0 = np.asarray(air.gaussian.w0)
    count = (w0 > 0).sum(axis=1)
    assert count.min() == 1 and count.max() == DIST.max_thermals
    assert w0[:, 0].min() >= DIST.w0[0] and w0.max() <= DIST.w0[1]
    assert np.allclose(np.asarray(air.gaussian.x_c)[:, 0], 0.0)
    assert np.allclose(np.asarray(air.gaussian.y_c)[:, 0], 0.0)
    dist = np.hypot(np.asarray(air.gaussian.x_c)[:, 1:],
                    np.asarray(air.gaussian.y_c)[:, 1:])
    assert dist.min() >= DIST.others_distance[0] - 1e-3
    assert dist.max() <= DIST.others_distance[1] + 1e-3
    wind = np.hypot(np.asarray(air.gaussian.north), np.asarray(air.gaussian.east))
    assert wind.max() <= DIST.max_wind and wind.max() > 0.5 * DIST.max_wind
    share = np.asarray(air.gedeon).mean()
    assert 0.35 < share < 0.65  # p_gedeon 0.5 over 256 draws
    ratio = np.asarray(noise) / TYPICAL_CUE_NOISE
    assert np.allclose(ratio, ratio[:, :1], rtol=1e-5)  # one level per episode
    assert ratio.max() <= DIST.max_noise
    again, _ = draw_air(DIST, jax.random.split(jax.random.PRNGKey(0), 256)[3])
    assert np.array_equal(np.asarray(again.gaussian.w0), w0[3])


@pytest.mark.slow  # default suite under 10 min on 2 cores
def test_widest_air_bounds_every_draw():
    air, _ = _draws()
    w_max, grad_max = jax.vmap(lambda a: a.updraft_bounds())(air)
    w_top, grad_top = widest_air(DIST).updraft_bounds()
    assert float(w_top) >= float(jnp.max(w_max))
    assert float(grad_top) >= float(jnp.max(grad_max))


@pytest.mark.slow  # default suite under 10 min on 2 cores
def test_one_air_per_episode_and_a_new_one_after_the_reset():
    env = VariedAirEnv()
    params = make_env_params(episode_steps=5)
    obs, state = env.reset(jax.random.PRNGKey(1), params)
    step = jax.jit(env.step)
    airs = [state.air.gaussian.w0]
    for i in range(7):
        obs, state, _, term, trunc, info = step(jax.random.PRNGKey(10 + i), state,
                                                jnp.array([0.1, 0.3]), params)
        airs.append(state.air.gaussian.w0)
        assert {"final_observation", "final_critic_observation", "terminated",
                "truncated"} <= set(info)
        assert obs.shape == (12,)
    same = [np.array_equal(airs[0], a) for a in airs]
    assert same[:5] == [True] * 5  # steps 1-4 of the 5-step episode
    assert not same[5]  # truncated at step 5: a new draw


@pytest.mark.slow
def test_td3_trains_in_varied_air_with_a_privileged_critic():
    import agents

    env = VariedAirEnv()
    params = make_env_params(cue_mask=np.eye(12)[11] + np.eye(12)[10])
    config = agents.TD3Config(total_steps=400, learning_starts=100, batch_size=32,
                              buffer_size=400, actor_hidden=(16,),
                              critic_hidden=(16,), log_interval=100,
                              critic="privileged")
    state, metrics = jax.jit(agents.make_train(config, env, params))(
        jax.random.PRNGKey(0))
    loss = np.asarray(metrics["critic_loss"])
    assert np.isnan(loss[0])  # the warm-up's interval: no update, no loss
    assert np.isfinite(loss[1:]).all()
    assert state.buffer.critic_obs.shape[-1] == env.critic_observation_space(
        params).shape[0]
