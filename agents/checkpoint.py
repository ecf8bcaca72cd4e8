"""Save / restore a batch of agents (TD3 or SHAC) with orbax-checkpoint, refusing
bad ones.

Layout of a checkpoint directory:
  state/          orbax StandardCheckpointer tree (the TrainState or SHACState
                  batch)
  td3_meta.json   config fingerprint, batch shape, dims, whether the buffer is in,
                  which critic (symmetric or privileged, with the critic
                  observation's size), the learner ("td3" or "shac"; files
                  written before SHAC lack it and are TD3's); written last, so a
                  directory without it is partial.

Multi-host (jax.distributed): every process calls save_checkpoint with the same
global batch and path; orbax writes each process's shards, process 0 the
directory and the metadata, with barriers between. restore_checkpoint with a
global sharding reads each process's shards.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import jax
import numpy as np
import orbax.checkpoint as ocp

from agents.contract import Env
from agents.learners import LearnerConfig, learner_name
from agents.shac.loop import Ctx, init_shac_state
from agents.td3.replay import replay_cleared
from agents.td3.update import Nets, TrainState, init_state

META = "td3_meta.json"
FORMAT = "glider-jax-td3/1"


class CheckpointError(ValueError):
    """A checkpoint that is partial, corrupt or from another configuration."""


def _host(x) -> np.ndarray:
    """x on the host, gathered from every process where it spans several."""
    if isinstance(x, jax.Array) and not x.is_fully_addressable:
        from jax.experimental import multihost_utils

        return multihost_utils.process_allgather(x, tiled=True)
    return np.asarray(x)


def _sync(name: str) -> None:
    """A barrier of all processes of a multi-host run; nothing in one process."""
    if jax.process_count() > 1:
        from jax.experimental import multihost_utils

        multihost_utils.sync_global_devices(name)


def _meta(state: TrainState, config: LearnerConfig, include_buffer: bool,
          extra: dict | None) -> dict:
    critic_dim = (None if state.critic_scaling is None
                  else int(state.critic_scaling.obs_offset.shape[-1]))
    return {
        "format": FORMAT,
        "config": config.to_dict(),
        "batch_shape": list(state.step.shape),
        "obs_dim": int(state.obs.shape[-1]),
        "action_dim": int(state.scaling.act_low.shape[-1]),
        "critic": config.critic,
        "learner": learner_name(config),
        "critic_obs_dim": critic_dim,
        "include_buffer": include_buffer,
        "step": int(np.max(_host(state.step))),
        "extra": extra or {},
    }


def save_checkpoint(path: str | os.PathLike, state: TrainState, config: LearnerConfig,
                    *, include_buffer: bool = True, extra: dict | None = None) -> Path:
    """Write a batch of agents to a new directory `path` (never overwrites).

    include_buffer=False drops TD3's replay buffers (much smaller; a resumed run
    then starts from an empty buffer and is no longer bit-identical). A SHAC
    state has no buffer: it is always saved whole.
    """
    path = Path(path).absolute()
    if path.exists():
        raise FileExistsError(f"refusing to overwrite existing checkpoint {path}")
    include_buffer = include_buffer or not hasattr(state, "buffer")
    meta = _meta(state, config, include_buffer, extra)
    tree = state if include_buffer else state.replace(buffer=None)
    _sync(f"checkpoint {path}: checked")  # all looked before process 0 makes it
    main = jax.process_index() == 0
    if main:
        path.mkdir(parents=True)
    _sync(f"checkpoint {path}: made")
    with ocp.StandardCheckpointer() as ckptr:
        ckptr.save(path / "state", tree)
        ckptr.wait_until_finished()
    if main:
        tmp = path / (META + ".tmp")
        tmp.write_text(json.dumps(meta, indent=1, sort_keys=True))
        os.replace(tmp, path / META)
    _sync(f"checkpoint {path}: written")
    return path


def read_meta(path: str | os.PathLike) -> dict:
    """The metadata of a complete checkpoint; raises if missing or partial."""
    path = Path(path).absolute()
    if not path.exists():
        raise FileNotFoundError(f"no checkpoint at {path}")
    meta_file = path / META
    if not meta_file.is_file() or not (path / "state").is_dir():
        raise CheckpointError(
            f"checkpoint {path} is partial (missing {META} or state/): "
            "it was not completely written; refusing to load it")
    meta = json.loads(meta_file.read_text())
    if meta.get("format") != FORMAT:
        raise CheckpointError(f"checkpoint {path} has format {meta.get('format')!r},"
                              f" expected {FORMAT!r}")
    return meta


def _check_config(path: Path, meta: dict, config: LearnerConfig) -> None:
    learner = meta.get("learner", "td3")  # written before SHAC: TD3's
    if learner != learner_name(config):
        raise CheckpointError(
            f"checkpoint {path} was trained by {learner}, the given config is "
            f"{learner_name(config)}'s ({type(config).__name__}); refusing to "
            "load it")
    saved = meta.get("critic", "symmetric")  # written before the field: symmetric
    if saved != config.critic:
        raise CheckpointError(
            f"checkpoint {path} was trained with a {saved} critic (TD3Config.critic"
            f" = {saved!r}), the given config has critic = {config.critic!r}; "
            "refusing to load it")
    want = config.to_dict()
    got = meta["config"]
    diff = sorted(k for k in set(want) | set(got) if want.get(k) != got.get(k))
    if diff:
        lines = ", ".join(f"{k}: saved {got.get(k)!r} != given {want.get(k)!r}"
                          for k in diff)
        raise CheckpointError(
            f"checkpoint {path} was written with another config ({lines}); "
            "refusing to load it")


def _init_fn(config: LearnerConfig, env: Env, env_params: Any):
    """init(key) -> a fresh state of the config's learner."""
    if learner_name(config) == "shac":
        ctx = Ctx(config, env, env_params)
        return lambda k: init_shac_state(ctx, k)
    nets = Nets(config, env.action_space(env_params).shape[0])
    return lambda k: init_state(config, nets, env, env_params, k)


def abstract_state(config: LearnerConfig, env: Env, env_params: Any,
                   batch_shape: tuple[int, ...]) -> TrainState:
    """ShapeDtypeStructs of a TrainState (or SHACState) batch (no computation, no
    allocation)."""
    fn = _init_fn(config, env, env_params)
    for _ in batch_shape:
        fn = jax.vmap(fn)
    keys = jax.ShapeDtypeStruct(tuple(batch_shape) + (2,), np.uint32)
    return jax.eval_shape(fn, keys)


def restore_checkpoint(path: str | os.PathLike, config: LearnerConfig, env: Env,
                       env_params: Any = None, sharding: Any = None) -> TrainState:
    """Restore the batch saved at `path`, checking it is complete and matches.

    config must equal the saved one (fingerprint), env gives the shapes
    (env_params defaults to env.default_params). sharding: a jax Sharding for
    every leaf (default: this process's first device). Without a saved buffer,
    the buffer comes back empty.
    """
    path = Path(path).absolute()
    meta = read_meta(path)
    _check_config(path, meta, config)
    params = env.default_params if env_params is None else env_params
    batch = tuple(meta["batch_shape"])
    like = abstract_state(config, env, params, batch)
    saved_dim = meta.get("critic_obs_dim")
    if saved_dim is not None:
        env_dim = int(like.critic_scaling.obs_offset.shape[-1])
        if env_dim != saved_dim:
            raise CheckpointError(
                f"checkpoint {path} has a critic observation of size {saved_dim}, "
                f"the env's critic_observation_space gives {env_dim}; refusing to "
                "load it")
    sharding = sharding or jax.sharding.SingleDeviceSharding(jax.local_devices()[0])
    with_sharding = lambda x: jax.ShapeDtypeStruct(  # noqa: E731
        x.shape, x.dtype, sharding=sharding)
    like = jax.tree.map(with_sharding, like)
    target = like if meta["include_buffer"] else like.replace(buffer=None)
    try:
        with ocp.StandardCheckpointer() as ckptr:
            state = ckptr.restore(path / "state", target)
    except Exception as err:  # orbax raises many types for damaged trees
        raise CheckpointError(f"checkpoint {path} is partial or corrupt: {err}"
                              ) from err
    if not meta["include_buffer"]:
        state = state.replace(buffer=replay_cleared(like.buffer))
    return state


__all__ = ["CheckpointError", "abstract_state", "read_meta",
           "restore_checkpoint", "save_checkpoint"]
