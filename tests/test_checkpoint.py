"""Checkpoints: resume equality, refusal of missing/partial/foreign, no overwrite."""

from __future__ import annotations

import json
import shutil

import chex
import jax
import numpy as np
import pytest
from test_td3_helpers import ENV, PARAMS, tiny_config

import agents

CFG = tiny_config()


@pytest.fixture(scope="module")
def run():
    """Jitted init/chunk for a batch of 2 agents, and the uninterrupted result."""
    init, run_chunk, n = agents.make_train_chunks(CFG, ENV, PARAMS, 100)
    init, chunk = jax.jit(jax.vmap(init)), jax.jit(jax.vmap(run_chunk))
    keys = jax.random.split(jax.random.PRNGKey(11), 2)
    state = init(keys)
    after = []
    for _ in range(n):
        state, _ = chunk(state)
        after.append(state)
    return init, chunk, keys, after


@pytest.fixture(scope="module")
def saved(run, tmp_path_factory):
    """A checkpoint of the batch after chunk 2 of 4."""
    path = tmp_path_factory.mktemp("ckpt") / "after2"
    agents.save_checkpoint(path, run[3][1], CFG, extra={"chunk": 2})
    return path


def test_resume_reaches_the_same_final_state(run, saved):
    _, chunk, _, after = run
    state = agents.restore_checkpoint(saved, CFG, ENV, PARAMS)
    chex.assert_trees_all_equal(state, after[1], strict=True)
    for _ in range(2):
        state, _ = chunk(state)
    chex.assert_trees_all_equal(state, after[3], strict=True)
    meta = agents.read_meta(saved)
    assert meta["batch_shape"] == [2] and meta["step"] == 200
    assert meta["extra"] == {"chunk": 2}


def test_refuses_to_overwrite(run, saved):
    with pytest.raises(FileExistsError, match="refusing to overwrite"):
        agents.save_checkpoint(saved, run[3][1], CFG)


def test_missing_checkpoint_is_refused(tmp_path):
    with pytest.raises(FileNotFoundError, match="no checkpoint at"):
        agents.restore_checkpoint(tmp_path / "nothing", CFG, ENV)


def test_partial_checkpoint_is_refused(saved, tmp_path):
    no_meta = tmp_path / "no_meta"
    shutil.copytree(saved, no_meta)
    (no_meta / "td3_meta.json").unlink()
    with pytest.raises(agents.CheckpointError, match="partial"):
        agents.restore_checkpoint(no_meta, CFG, ENV)
    damaged = tmp_path / "damaged"
    shutil.copytree(saved, damaged)
    victims = [p for p in (damaged / "state").rglob("*") if p.is_file()]
    assert victims
    for p in victims:
        if p.name != "_CHECKPOINT_METADATA":
            p.unlink()
    with pytest.raises(agents.CheckpointError, match="partial or corrupt"):
        agents.restore_checkpoint(damaged, CFG, ENV)


def test_other_config_is_refused(saved):
    other = tiny_config(learning_rate=1e-3)
    with pytest.raises(agents.CheckpointError, match="learning_rate: saved 0.0003"):
        agents.restore_checkpoint(saved, other, ENV)
    meta = json.loads((saved / "td3_meta.json").read_text())
    assert meta["config"]["learning_rate"] == pytest.approx(3e-4)


def test_without_buffer_params_come_back_buffer_empty(run, tmp_path):
    state = run[3][1]
    path = agents.save_checkpoint(tmp_path / "nobuf", state, CFG,
                                  include_buffer=False)
    assert sum(f.stat().st_size for f in path.rglob("*") if f.is_file()) < 200_000
    back = agents.restore_checkpoint(path, CFG, ENV)
    chex.assert_trees_all_equal(back.actor, state.actor, strict=True)
    chex.assert_trees_all_equal(back.critic_opt, state.critic_opt,
                                strict=True)
    assert int(np.asarray(back.buffer.size).max()) == 0
