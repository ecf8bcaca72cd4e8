"""Train every agent of the study in one compiled, sharded batch, in chunks.

After each chunk the batch is checkpointed (storage.checkpoints); a resumed run
restores the newest complete checkpoint and continues bit-identically.
"""

from __future__ import annotations

import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import agents
from glider_jax.sharding import batch_sharding, shard_batch, stack_trees
from sweeps.distributed import AGENT_AXIS, agent_mesh, sync, to_host
from sweeps.recipe import learner_config, train_params, training_env
from sweeps.spec import StudySpec
from sweeps.storage import checkpoints
from sweeps.storage.progress import Progress
from sweeps.storage.schema import CHECKPOINTS

#: The agents of a device train as vmapped groups, one after another: at least
#: this many groups, of at most MAX_GROUP_AGENTS agents each.
GROUPS_PER_DEVICE = 2
MAX_GROUP_AGENTS = 21


def agent_keys(spec: StudySpec, n: int) -> jax.Array:
    """One key per agent: fold_in(PRNGKey(spec.seed), agent index)."""
    root = jax.random.PRNGKey(spec.seed)
    return jax.vmap(lambda i: jax.random.fold_in(root, i))(jnp.arange(n))


def group_size(local_agents: int) -> int:
    """Agents per vmapped group on a device holding ``local_agents``: at least
    GROUPS_PER_DEVICE groups, of at most MAX_GROUP_AGENTS."""
    return max(1, min(-(-local_agents // GROUPS_PER_DEVICE), MAX_GROUP_AGENTS))


def padded_size(n_agents: int, n_devices: int) -> int:
    """The batch size that trains ``n_agents`` on every one of ``n_devices``: n
    itself when the devices divide it, else the next multiple of their count (the
    extra agents repeat the last one's settings with keys of their own; they are
    trained and dropped, never validated, saved or flown)."""
    return -(-n_agents // n_devices) * n_devices


class BatchTrainer:
    """Compiled init and chunk functions over the agents' batch axis.

    ``table``: the study's agents; the batch (``n_batch``) may hold a few more so
    that it splits evenly over every device (padded_size); ``real`` trims a
    batched result back to the table's agents.
    """

    def __init__(self, spec: StudySpec, env=None):
        self.spec, self.env = spec, env or training_env(spec)
        self.config = learner_config(spec)
        self.table = spec.agents()
        self.n_batch = padded_size(len(self.table), jax.device_count())
        padded = self.table + self.table[-1:] * (self.n_batch - len(self.table))
        self.params = stack_trees([train_params(spec, a) for a in padded])
        # Validate config against the env before anything compiles.
        agents.validate_config(self.config, self.env, self.env.default_params)
        self.mesh = agent_mesh(self.n_batch)
        self.sharding = batch_sharding(self.mesh, AGENT_AXIS)
        self.params = shard_batch(self.params, self.mesh, AGENT_AXIS)
        cfg, env, chunk = self.config, self.env, spec.chunk_steps

        def init_one(key, p):
            return agents.make_train_chunks(cfg, env, p, chunk)[0](key)

        def chunk_one(state, p):
            return agents.make_train_chunks(cfg, env, p, chunk)[1](state)

        self._init = jax.jit(jax.vmap(init_one), out_shardings=self.sharding)
        # the old state is dead once its chunk ran: donating it lets XLA write
        # the new one in place (one copy of the replay buffers, not two)
        self._chunk = jax.jit(self._per_device(chunk_one, self.n_batch),
                              donate_argnums=0)
        self.n_chunks = spec.total_steps // chunk

    def real(self, tree):
        """``tree``'s batched leaves cut to the table's agents (host arrays)."""
        n = len(self.table)
        return jax.tree.map(lambda x: np.asarray(x)[:n], to_host(tree))

    def _per_device(self, chunk_one, n_agents: int):
        """Each device trains its own agents, vmapped groups after another.

        Measured on the quick preset's 84 agents over 2 CPU devices: 3854
        agent-steps/s in groups of 21 against 3363 for one vmap of all 42 per
        device (3189 for one group of 42), as small batched matmuls run faster.
        The groups run in a loop whose carry is the whole (donated) state: each
        group is sliced out, trained and written back in place
        (train_groups_in_place), so a chunk holds one copy of the replay.
        """
        group = group_size(n_agents // self.mesh.size)

        def local_chunk(state, params):
            return train_groups_in_place(jax.vmap(chunk_one), state, params, group)

        spec = jax.sharding.PartitionSpec(AGENT_AXIS)
        return jax.shard_map(local_chunk, mesh=self.mesh, in_specs=(spec, spec),
                             out_specs=spec, check_vma=False)

    def init(self):
        keys = shard_batch(agent_keys(self.spec, self.n_batch), self.mesh,
                           AGENT_AXIS)
        return self._init(keys, self.params)

    def chunk(self, state):
        return self._chunk(state, self.params)

    def restore(self, path: Path):
        return agents.restore_checkpoint(path, self.config, self.env,
                                         self.env.default_params,
                                         sharding=self.sharding)


def train_groups_in_place(batched_chunk, state, params, group: int):
    """``batched_chunk(state, params) -> (state, metrics)`` over the leading
    (agent) axis, ``group`` agents at a time: a ``fori_loop`` whose carry holds
    the whole state and the metrics, each group taken out with
    ``dynamic_slice`` and written back with ``dynamic_update_slice``, in place
    when the state is donated. ``lax.map`` stacked every group's new state
    beside the old: for B1's 820 agents (a 3.08 GiB state) XLA's temporaries
    were 2.18 GiB per device against 0.10 here, and a chunk peaked at 9.33 GiB
    against 5.04 (benchmarks/train_memory.py). Bit-identical to it on the
    full-tiny preset's 182 agents (groups of 21 and a remainder of 7). A last,
    smaller group takes the agents that ``group`` does not divide."""
    n = jax.tree.leaves(state)[0].shape[0]
    group = min(group, n)
    full, rest = divmod(n, group)
    cut = lambda tree, i, size: jax.tree.map(  # noqa: E731
        lambda x: jax.lax.dynamic_slice_in_dim(x, i, size, 0), tree)
    put = lambda tree, part, i: jax.tree.map(  # noqa: E731
        lambda x, y: jax.lax.dynamic_update_slice_in_dim(x, y, i, 0), tree, part)
    one = jax.eval_shape(batched_chunk, cut(state, 0, group), cut(params, 0, group))
    metrics = jax.tree.map(lambda m: jnp.zeros((n, *m.shape[1:]), m.dtype), one[1])

    def run(i, size, carry):
        state, metrics = carry
        new, out = batched_chunk(cut(state, i, size), cut(params, i, size))
        return put(state, new, i), put(metrics, out, i)

    carry = jax.lax.fori_loop(0, full, lambda g, c: run(g * group, group, c),
                              (state, metrics))
    return run(full * group, rest, carry) if rest else carry


def _refuse_lost_finals(trainer: BatchTrainer, state) -> None:
    """Stop (before the chunk is saved) if any agent's replay overwrote the
    final observation of a truncated step it still holds (agents/td3/replay.py)."""
    replay = getattr(state, "buffer", None)
    if replay is None:
        return
    lost = int(np.asarray(trainer.real(replay.lost_finals)).sum())
    if lost:
        raise RuntimeError(
            f"train: {lost} truncated steps lost their final observation in the "
            "replay (TD3Config.final_capacity = "
            f"{trainer.config.final_capacity} holds too few for episodes this "
            "short); set a larger final_capacity")


def train_all(trainer: BatchTrainer, run_path: Path, on_chunk=None,
              snapshot=None):
    """Train (or continue training) the whole batch; returns the final state.

    ``snapshot(k, state)`` is called after chunk k, before its checkpoint is
    saved (so every checkpointed chunk has its snapshot); ``on_chunk(k)`` after
    it is saved (the tests use it to stop a run between chunks). Returns (state,
    seconds of the first, compiling chunk).
    """
    folder = run_path / CHECKPOINTS
    checkpoints.remove_stale(folder)
    sync("train: stale checkpoints removed")  # then every process sees the same
    done = checkpoints.complete_chunks(folder)
    start = done[-1] + 1 if done else 0
    state = (trainer.restore(checkpoints.chunk_path(folder, done[-1])) if done
             else trainer.init())
    bar = Progress(trainer.n_chunks, "train")
    bar.update(start, f"agents {len(trainer.table)}")
    first_seconds = None
    for k in range(start, trainer.n_chunks):
        t0 = time.perf_counter()
        state, metrics = trainer.chunk(state)
        jax.block_until_ready(state)
        first_seconds = first_seconds or time.perf_counter() - t0
        metrics = trainer.real(metrics)  # gathered from every process
        _refuse_lost_finals(trainer, state)
        checkpoints.save_metrics(run_path, k, metrics)
        if snapshot is not None:
            snapshot(k, state)
        checkpoints.save_chunk(folder, k, state, trainer.config)
        ret = np.nanmean(metrics["mean_return"][:, -1])
        bar.update(k + 1, f"mean R {ret:7.0f} J/kg")
        if on_chunk is not None:
            on_chunk(k)
    return state, first_seconds
