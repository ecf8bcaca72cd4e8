"""The recurrent actor (TD3Config.actor = "gru", agents.networks.RecurrentActor):
it is the GRU recurrence of Cho et al. (2014) over the policy's window, oldest
frame first, written out by hand here; a TD3 learner trains it on the same
replay, and its policy survives a checkpoint and flies through agents.evaluate
in CueMemory, whose observation is the window the trainer kept."""

from __future__ import annotations

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import agents
import glider_jax as gj
from agents.networks import RecurrentActor, actor_module
from agents.td3.update import Nets
from sweeps.spec import StudySpec


def _sigmoid(x):
    return 1.0 / (1.0 + np.exp(-x))


def _gru_by_hand(p: dict, frames: np.ndarray, width: int) -> np.ndarray:
    """flax's GRUCell equations: r, z gates, candidate n, h' = (1 - z) n + z h."""
    h = np.zeros(width)
    for x in frames:  # oldest first
        r = _sigmoid(x @ p["ir"]["kernel"] + p["ir"]["bias"] + h @ p["hr"]["kernel"])
        z = _sigmoid(x @ p["iz"]["kernel"] + p["iz"]["bias"] + h @ p["hz"]["kernel"])
        n = np.tanh(x @ p["in"]["kernel"] + p["in"]["bias"]
                    + r * (h @ p["hn"]["kernel"] + p["hn"]["bias"]))
        h = (1.0 - z) * n + z * h
    return h


def test_the_actor_is_a_gru_over_the_frames_oldest_first():
    frames, dim, act, width = 2, 4, 2, 5
    actor = RecurrentActor((8,), act, frames, last_action_dim=act, gru_width=width)
    window = jax.random.normal(jax.random.PRNGKey(0), ((frames + 1) * dim + act,))
    params = actor.init(jax.random.PRNGKey(1), window)
    p = jax.tree.map(np.asarray, params["params"])
    stacked = np.asarray(window[:(frames + 1) * dim]).reshape(frames + 1, dim)
    h = _gru_by_hand(p["GRUCell_0"], stacked[::-1], width)  # newest first stored
    x = np.concatenate([h, np.asarray(window[-act:])])
    mlp = p["MLP_0"]
    x = np.maximum(x @ mlp["Dense_0"]["kernel"] + mlp["Dense_0"]["bias"], 0.0)
    want = np.tanh(x @ mlp["Dense_1"]["kernel"] + mlp["Dense_1"]["bias"])
    np.testing.assert_allclose(actor.apply(params, window), want, rtol=1e-5,
                               atol=1e-6)
    # batched windows act one by one; the order of the frames matters
    batch = jnp.stack([window, window[::-1]])
    np.testing.assert_allclose(actor.apply(params, batch)[0], want, rtol=1e-5,
                               atol=1e-6)
    rebuilt = actor_module(params, window.shape[-1])
    assert rebuilt == actor
    with pytest.raises(ValueError, match="is not 3 frames"):
        actor.apply(params, window[:-1])


ENV = gj.SoaringEnv()
PARAMS = gj.make_env_params(start_x=-50.0, start_y=-50.0,
                            cue_mask=gj.cue_mask_from_names(["tau", "V_w"]),
                            start_heading_spread_deg=180.0)
CONFIG = agents.TD3Config(
    total_steps=300, log_interval=100, learning_starts=100, batch_size=32,
    buffer_size=250, actor_hidden=(16, 16), critic_hidden=(16, 16),
    critic="privileged", reward_scale=0.01, history_frames=2, actor="gru",
    actor_gru_width=8)


# a whole learner's compile and a checkpoint: about 41 s of the default suite
@pytest.mark.slow
def test_a_gru_learner_trains_checkpoints_and_flies(tmp_path):
    state, metrics = jax.jit(agents.make_train(CONFIG, ENV, PARAMS))(
        jax.random.PRNGKey(5))
    assert "GRUCell_0" in state.actor["params"]
    # the first interval is the warm-up: no update, no loss (NaN) yet
    assert np.all(np.isfinite(np.asarray(metrics["critic_loss"])[1:]))
    path = agents.save_checkpoint(tmp_path / "gru", state, CONFIG)
    back = agents.restore_checkpoint(path, CONFIG, ENV, PARAMS)
    chex.assert_trees_all_equal(back.actor, state.actor)
    memory_env = gj.CueMemory(ENV, frames=2, last_action=False)
    policy = agents.policy_of(back)
    # the window the trainer acted on is CueMemory's observation: the same action
    window = state.acting_obs
    np.testing.assert_allclose(
        agents.act(policy, window),
        state.scaling.action(Nets(CONFIG, 2).actor.apply(
            state.actor, state.scaling.obs(window))), rtol=1e-6)
    returns = agents.evaluate(policy, memory_env, PARAMS, jax.random.PRNGKey(9),
                              episodes=2)
    assert np.all(np.isfinite(np.asarray(returns)))


def test_bad_actor_settings_name_the_field():
    with pytest.raises(ValueError, match=r"TD3Config.actor = 'lstm' is invalid; "
                                         r"allowed: 'mlp' or 'gru'"):
        agents.validate_config(CONFIG.replace(actor="lstm"))
    with pytest.raises(ValueError, match="actor_gru_width = 0"):
        agents.validate_config(CONFIG.replace(actor_gru_width=0))
    with pytest.raises(ValueError, match="the gru actor with learner 'td3'"):
        StudySpec(actor="gru", learner="shac")


def test_recurrent_kernels_are_orthogonal_without_a_lapack_qr():
    """orthogonal_by_polar gives orthogonal matrices of both determinants
    (uniform over O(n), as flax's orthogonal init) from matmuls alone: vmapped
    over agents it never reaches the batched CPU QR that hung 8 GRU agents."""
    from agents.networks import orthogonal_by_polar

    draw = jax.vmap(lambda k: orthogonal_by_polar(k, (64, 64)))
    keys = jax.random.split(jax.random.PRNGKey(0), 16)
    qs = np.asarray(jax.jit(draw)(keys), np.float64)
    for q in qs:
        np.testing.assert_allclose(q.T @ q, np.eye(64), atol=2e-6)
    signs = np.sign(np.linalg.det(qs))
    assert set(signs) == {-1.0, 1.0}, signs
    hlo = jax.jit(draw).lower(keys).as_text()
    assert "lapack" not in hlo and "householder" not in hlo.lower()
    with pytest.raises(ValueError, match="shape"):
        orthogonal_by_polar(keys[0], (3, 4))
