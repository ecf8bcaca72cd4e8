"""The privileged (asymmetric) critic: TD3Config(critic="privileged").

The critics see the env's critic observation, the actor only its observation:
both kinds of critic train, the buffer holds critic observations only when
privileged, the TD target and the actor loss read them (checked by hand in
NumPy), checkpoints remember the choice, and through SoaringEnv the actor's
action cannot depend on a masked cue.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from pendulum_env import PendulumEnv, PrivilegedPendulumEnv
from test_td3_helpers import assert_trees_equal, tiny_config

import agents
from agents.td3.replay import Transition, replay_gather
from agents.td3.update import Nets, actor_update, init_state, td_target
from glider_jax import (
    CRITIC_EXTRAS,
    CUE_NAMES,
    NUM_CUES,
    SoaringEnv,
    make_env_params,
)
from glider_jax.cues import scale_cues
from glider_jax.env import cue_mask_from_names

#: Slow (the default suite under 10 min on 2 cores): the study's tiny run trains
#: with the privileged critic in the default suite (tests/test_sweeps.py).
pytestmark = pytest.mark.slow

PENV = PrivilegedPendulumEnv()
PPARAMS = PENV.default_params
PRIV = tiny_config(critic="privileged")
SYM = tiny_config()


def _init(cfg, env=PENV, params=PPARAMS, action_dim=1):
    """A jitted fresh TrainState of cfg (eager init is slow)."""
    nets = Nets(cfg, action_dim)
    return jax.jit(lambda k: init_state(cfg, nets, env, params, k)), nets


@pytest.fixture(scope="module")
def trained():
    """Two agents of each critic, 400 steps (jit(vmap(train))), and their start."""
    keys = jax.random.split(jax.random.PRNGKey(4), 2)
    out = {}
    for name, cfg in (("symmetric", SYM), ("privileged", PRIV)):
        state, m = jax.jit(jax.vmap(agents.make_train(cfg, PENV, PPARAMS)))(keys)
        out[name] = (state, m, jax.vmap(_init(cfg)[0])(keys))
    return out


@pytest.mark.parametrize("critic", ["symmetric", "privileged"])
def test_both_critics_train(trained, critic):
    state, m, s0 = trained[critic]
    np.testing.assert_array_equal(m["critic_updates"][0], [0, 100, 100, 100])
    assert np.all(np.isfinite(m["critic_loss"][:, 1:]))
    assert np.all(np.isfinite(m["actor_loss"][:, 1:]))
    k = lambda p: p["params"]["MLP_0"]["Dense_0"]["kernel"]  # noqa: E731
    assert not np.allclose(k(state.actor), k(s0.actor))
    assert not np.allclose(k(state.critic), k(s0.critic))
    # the critic's first layer takes its observation (3) and the action (1)
    assert k(state.critic).shape == (2, 2, 4, 16)


def test_same_draws_for_both_critics(trained):
    """Only what the critics see differs: the warm-up (uniform actions from the
    same keys, no updates) is the same flight for both."""
    sym, priv = trained["symmetric"][0], trained["privileged"][0]
    np.testing.assert_array_equal(sym.buffer.obs[:, :100],
                                  priv.buffer.obs[:, :100])
    np.testing.assert_array_equal(sym.buffer.action[:, :100],
                                  priv.buffer.action[:, :100])
    assert_trees_equal(sym.env_state, priv.env_state)  # the same uniform keys


def _stored(state) -> agents.td3.replay.Transition:
    """The first agent's 500 steps as the update reads them."""
    replay = jax.tree.map(lambda x: x[0], state.buffer)
    return jax.tree.map(np.asarray, replay_gather(replay, jnp.arange(500)))


def test_buffer_holds_critic_obs_only_when_privileged(trained):
    sym, priv = trained["symmetric"][0], trained["privileged"][0]
    assert sym.buffer.critic_obs is None and sym.buffer.final_critic_obs is None
    assert sym.critic_scaling is None
    rows = _stored(sym)
    assert rows.critic_obs is None and rows.next_critic_obs is None
    b = _stored(priv)
    assert b.critic_obs.shape == b.next_critic_obs.shape == (500, 3)
    # critic obs (th, thdot, left) describe the same states as the obs
    np.testing.assert_allclose(np.cos(b.critic_obs[:400, 0]), b.obs[:400, 0],
                               atol=1e-5)
    np.testing.assert_allclose(b.critic_obs[:400, 1], b.obs[:400, 2])
    np.testing.assert_allclose(b.next_critic_obs[:400, 1], b.next_obs[:400, 2])
    # consecutive within an episode; at the truncation (step 200) the final
    # critic observation, with no time left, not the reset's
    cont = np.abs(b.next_critic_obs[:399] - b.critic_obs[1:400]).max(axis=1)
    assert np.all(cont[:199] < 1e-6) and cont[199] > 0.1
    np.testing.assert_allclose(b.next_critic_obs[199, 2], 0.0, atol=1e-6)
    np.testing.assert_allclose(b.critic_obs[200, 2], 1.0)
    nb = agents.replay_nbytes
    # per slot (501) and per final (32): the critic's 3 float32
    assert nb(500, 3, 1, critic_obs_dim=3) - nb(500, 3, 1) == (501 + 32) * 3 * 4


def _mlp(params, x, out_fn=lambda y: y):
    """NumPy forward pass of agents.networks.MLP (ReLU hidden layers)."""
    layers = params["params"]["MLP_0"]
    n = len(layers)
    for i in range(n):
        x = x @ np.asarray(layers[f"Dense_{i}"]["kernel"]) + np.asarray(
            layers[f"Dense_{i}"]["bias"])
        x = np.maximum(x, 0.0) if i < n - 1 else x
    return out_fn(x)


def _head(twin, i):
    return jax.tree.map(lambda x: np.asarray(x[i]), twin)


def _tiny_privileged_state():
    cfg = tiny_config(critic="privileged", gamma=0.9, policy_noise=0.0)
    init, nets = _init(cfg)
    state = init(jax.random.PRNGKey(0))
    # targets apart from the online nets, so that using the wrong ones shows
    state = state.replace(
        critic_target=jax.tree.map(lambda x: 1.3 * x, state.critic_target),
        actor_target=jax.tree.map(lambda x: 0.7 * x, state.actor_target))
    return cfg, nets, state


def test_td_target_reads_next_critic_obs_by_hand():
    cfg, nets, state = _tiny_privileged_state()
    next_obs = np.array([[1.0, 0.0, 0.5], [0.6, 0.8, -2.0]], np.float32)
    next_crit = np.array([[0.0, 0.5, 0.3], [0.9, -2.0, 0.0]], np.float32)
    batch = Transition(obs=None, action=None, next_obs=jnp.asarray(next_obs),
                       next_critic_obs=jnp.asarray(next_crit),
                       reward=jnp.array([1.5, -0.5]),
                       terminated=jnp.array([False, True]))
    target = jax.jit(lambda s, b: td_target(cfg, nets, s, b, None,
                                            jnp.zeros((2, 1))))
    y = np.asarray(target(state, batch))
    # by hand: actor on normalised next obs ([-1, 1] bounds: cos, sin, thdot / 8)
    a = _mlp(state.actor_target, next_obs / np.array([1, 1, 8]), np.tanh)
    # critics on normalised next critic obs: th / pi, thdot / 8, 2 left - 1
    c_in = (next_crit - [0, 0, 0.5]) * [1 / np.pi, 1 / 8, 2.0]
    x = np.concatenate([c_in, a], axis=1).astype(np.float32)
    q = np.stack([_mlp(_head(state.critic_target, i), x)[:, 0] for i in (0, 1)])
    want = np.array([1.5 + 0.9 * q[:, 0].min(), -0.5])
    np.testing.assert_allclose(y, want, rtol=1e-5, atol=1e-6)
    assert abs(q[:, 0].min()) > 1e-3
    # the next critic obs changes y; the critic never sees the actor's obs
    other = batch._replace(next_critic_obs=batch.next_critic_obs + 0.5)
    assert not np.allclose(target(state, other)[0], y[0])


def test_actor_loss_is_q1_of_critic_obs_and_actor_action_by_hand():
    cfg, nets, state = _tiny_privileged_state()
    obs = np.array([[0.0, 1.0, 3.0], [-1.0, 0.0, -1.0]], np.float32)
    crit = np.array([[1.5, 3.0, 0.8], [-3.0, -1.0, 0.1]], np.float32)
    _, loss = jax.jit(lambda s, o, c: actor_update(cfg, nets, s, o, c))(
        state, jnp.asarray(obs), jnp.asarray(crit))
    a = _mlp(state.actor, obs / np.array([1, 1, 8]), np.tanh)
    c_in = (crit - [0, 0, 0.5]) * [1 / np.pi, 1 / 8, 2.0]
    q1 = _mlp(_head(state.critic, 0),
              np.concatenate([c_in, a], axis=1).astype(np.float32))[:, 0]
    np.testing.assert_allclose(float(loss), -q1.mean(), rtol=1e-5)


def test_checkpoint_remembers_the_critic(trained, tmp_path):
    state = trained["privileged"][0]
    path = agents.save_checkpoint(tmp_path / "priv", state, PRIV)
    meta = agents.read_meta(path)
    assert meta["critic"] == "privileged" and meta["critic_obs_dim"] == 3
    assert meta["config"]["critic"] == "privileged"
    assert_trees_equal(agents.restore_checkpoint(path, PRIV, PENV, PPARAMS), state)
    with pytest.raises(agents.CheckpointError,
                       match="privileged critic .* critic = 'symmetric'"):
        agents.restore_checkpoint(path, SYM, PENV, PPARAMS)
    sym_path = agents.save_checkpoint(tmp_path / "sym", trained["symmetric"][0],
                                      SYM)
    sym_meta = agents.read_meta(sym_path)
    assert sym_meta["critic"] == "symmetric" and sym_meta["critic_obs_dim"] is None
    # every field is written (a reader of older configs fills what they lack)
    assert sym_meta["config"]["critic"] == "symmetric"
    with pytest.raises(agents.CheckpointError,
                       match="symmetric critic .* critic = 'privileged'"):
        agents.restore_checkpoint(sym_path, PRIV, PENV, PPARAMS)


def test_bad_critic_values_are_refused():
    with pytest.raises(ValueError) as err:
        agents.make_train(tiny_config(critic="asymmetric"), PENV, PPARAMS)
    msg = str(err.value)
    assert msg == ("TD3Config.critic = 'asymmetric' is invalid; allowed: "
                   "'symmetric' or 'privileged'"), msg
    with pytest.raises(ValueError) as err:
        agents.make_train(PRIV, PendulumEnv(), PPARAMS)
    msg = str(err.value)
    assert "\n" not in msg and msg.startswith("TD3Config.critic = 'privileged' is "
                                              "invalid; allowed: 'symmetric' for "
                                              "PendulumEnv"), msg
    assert agents.has_critic_observation(PENV)
    assert not agents.has_critic_observation(PendulumEnv())


# ---- SoaringEnv ---------------------------------------------------------------

LIVE = ("V_w", "tau")


def _glider_states(env, params):
    """A reset state and one that differs only in the masked cues: other body
    rates and velocity (p, q, r, V_h, V_a, alpha, beta change; V_w and tau,
    functions of position and attitude, do not)."""
    _, a = env.reset(jax.random.PRNGKey(0), params)
    f = a.flight
    b = a.replace(flight=f.replace(rates=f.rates + jnp.array([0.3, -0.2, 0.1]),
                                   vel_body=f.vel_body * 1.4 + jnp.array(
                                       [0.0, 0.5, 0.8])))
    return a, b


def test_actor_sees_only_its_cues_through_soaring_env():
    env = SoaringEnv()
    params = make_env_params(cue_mask=cue_mask_from_names(LIVE))
    state = _init(PRIV, env, params, 2)[0](jax.random.PRNGKey(2))
    policy = agents.policy_of(state)
    a, b = _glider_states(env, params)
    cues_a, cues_b = env.cues(params, a), env.cues(params, b)
    masked = np.array([n not in LIVE for n in CUE_NAMES])
    assert np.all(np.asarray(cues_a != cues_b)[masked][:7])  # p .. beta differ
    obs_a, obs_b = env.observe(params, cues_a), env.observe(params, cues_b)
    np.testing.assert_array_equal(obs_a, obs_b)
    act_a, act_b = agents.act(policy, obs_a), agents.act(policy, obs_b)
    np.testing.assert_array_equal(act_a, act_b)
    # the critic sees the difference, and all cues whatever the mask
    crit_a = env.critic_observation(params, a)
    crit_b = env.critic_observation(params, b)
    assert not np.allclose(crit_a, crit_b)
    np.testing.assert_array_equal(crit_a[:NUM_CUES], scale_cues(cues_a))
    # by default the critic also sees the altitude (glider_jax.env)
    assert state.critic_scaling.obs_offset.shape == (NUM_CUES + 1,)
    np.testing.assert_allclose(crit_a[NUM_CUES:], [100.0])


def test_soaring_critic_observation_space_and_final_critic_obs():
    env = SoaringEnv(critic_extras=tuple(CRITIC_EXTRAS))
    params = make_env_params(cue_mask=cue_mask_from_names(LIVE))
    space = env.critic_observation_space(params)
    assert space.shape == (NUM_CUES + 6,)
    assert np.all(np.isfinite(space.low)) and np.all(space.high > space.low)
    obs, state = env.reset(jax.random.PRNGKey(0), params)
    crit = env.critic_observation(params, state)
    assert crit.shape == space.shape and bool(space.contains(crit))
    # altitude, time left, centre ahead / right (start (-50, -50) heading north),
    # controller integrals
    np.testing.assert_allclose(crit[NUM_CUES:], [100, 1, 50, 50, 0, 0], atol=1e-4)
    with pytest.raises(ValueError, match="critic_extras"):
        SoaringEnv(critic_extras=("altitude", "wind"))
    assert SoaringEnv() != env and SoaringEnv() == SoaringEnv()
    # step: the final critic observation is that of the pre-reset state; the
    # actor's observation is the default env's
    step = jax.jit(lambda s, p: (env.step(jax.random.PRNGKey(1), s, jnp.zeros(2),
                                          p),
                                 env.step_env(jax.random.PRNGKey(1), s,
                                              jnp.zeros(2), p)))
    last = state.replace(step=jnp.asarray(params.episode_steps - 1))
    (o, s_out, _, _, trunc, info), (o_raw, s_raw, *_) = step(last, params)
    assert bool(trunc) and int(s_out.step) == 0
    # (jit and eager round the cue arithmetic apart in the last bit)
    np.testing.assert_allclose(info["final_critic_observation"],
                               env.critic_observation(params, s_raw), rtol=1e-6,
                               atol=1e-6)
    assert float(info["final_critic_observation"][NUM_CUES + 1]) == 0.0
    np.testing.assert_array_equal(info["final_observation"], o_raw)
    np.testing.assert_array_equal(o, obs)
