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
from glider_jax.real_air import AIR_EXTRAS, RealAirDistribution, RealAirEnv
from glider_jax.sharding import batch_sharding, shard_batch, stack_trees
from glider_jax.smooth_breaks import SmoothBreaks
from glider_jax.varied_air import VariedAirEnv
from sweeps.distributed import AGENT_AXIS, agent_mesh, sync, to_host
from sweeps.spec import AgentSpec, StudySpec, eval_params, policy_env, with_memory
from sweeps.storage import checkpoints
from sweeps.storage.progress import Progress
from sweeps.storage.schema import CHECKPOINTS

#: The agents of a device train as vmapped groups, one after another: at least
#: this many groups, of at most MAX_GROUP_AGENTS agents each.
GROUPS_PER_DEVICE = 2
MAX_GROUP_AGENTS = 21


#: Rewards (J/kg per 1 s step, up to ~100) are stored times 0.01, and the TD3
#: settings beyond agents.TD3Config's defaults; the measurements behind both are in
#: agents/README.md, "Study settings: measurements".
REWARD_SCALE = 0.01
STUDY_TD3 = {"learning_rate": 1e-3, "policy_noise": 0.1, "noise_clip": 0.25}


def td3_config(spec: StudySpec) -> agents.TD3Config:
    """The study's TD3 configuration (defaults of agents.TD3Config otherwise)."""
    return agents.TD3Config(total_steps=spec.total_steps, reward_scale=REWARD_SCALE,
                            actor_hidden=spec.hidden, critic_hidden=spec.hidden,
                            log_interval=spec.log_interval, critic=spec.critic,
                            update_every=spec.update_every,
                            buffer_size=spec.buffer_size,
                            history_frames=spec.memory_frames, **STUDY_TD3)


#: The study's SHAC settings beyond agents.SHACConfig's defaults (Xu et al.
#: 2022's), measured in agents/README.md ("SHAC: tuning"): 16 envs per agent,
#: 100 forward steps (one episode) to stagger them, break margins softened by
#: 0.3 of glider_jax.smooth_breaks' scales (1.0 held every run near 5,700
#: J/kg), step sizes falling linearly to a tenth, action noise 0.1; the
#: simulator's RK4 steps checkpointed (train_params' EnvParams.remat) instead of
#: each agent step: 1.29x the forward and backward rate of one 64 x 32 window
#: (benchmarks/shac_remat.py, agents/README.md, SHAC).
STUDY_SHAC = {"num_envs": 16, "stagger_steps": 100, "survival_scale": 0.3,
              "lr_final_fraction": 0.1, "action_noise": 0.1, "remat": False}


def shac_config(spec: StudySpec) -> agents.SHACConfig:
    """The study's SHAC configuration (defaults of agents.SHACConfig otherwise)."""
    return agents.SHACConfig(total_steps=spec.total_steps,
                             reward_scale=REWARD_SCALE, actor_hidden=spec.hidden,
                             critic_hidden=spec.hidden,
                             log_interval=spec.log_interval, critic=spec.critic,
                             **STUDY_SHAC)


def learner_config(spec: StudySpec) -> agents.TD3Config | agents.SHACConfig:
    """The config of the spec's learner (StudySpec.learner): td3_config or
    shac_config; what load_policies needs to read any run's agents."""
    return shac_config(spec) if spec.learner == "shac" else td3_config(spec)


#: The difficulty of real air reaches 1 after this fraction of the training
#: steps (20k of 35k: measured against no ramp in docs/robust-run/real-air.md).
REAL_AIR_RAMP_FRACTION = 4 / 7
#: Gust modes of real air in training (S5 flies 64): the modes are most of the
#: env step's cost, 8 cost 1.7x one (docs/robust-run/real-air.md, Cost).
REAL_AIR_MODES = 8


def real_air_distribution(spec: StudySpec) -> RealAirDistribution:
    """glider_jax.real_air's mixture as the study trains in it: the defaults of
    RealAirDistribution (40 % the paper's air; Allen, Gaussian and Gedeon thermals,
    wind, turbulence, cue noise) with REAL_AIR_MODES gust modes and the
    difficulty ramped over REAL_AIR_RAMP_FRACTION of spec.total_steps."""
    ramp = round(REAL_AIR_RAMP_FRACTION * spec.total_steps)
    return RealAirDistribution(turbulence_modes=REAL_AIR_MODES, ramp_steps=ramp)


def real_air_env(spec: StudySpec) -> RealAirEnv:
    """RealAirEnv around the spec's policy_env (its frames see the drawn air),
    the critic seeing the drawn air too (every AIR_EXTRAS name; only a
    privileged critic reads it), the paper's observation bounds."""
    return RealAirEnv(policy_env(spec), real_air_distribution(spec),
                      critic_air=tuple(AIR_EXTRAS), obs_bounds="paper")


def training_env(spec: StudySpec):
    """SoaringEnv, or in varied air VariedAirEnv (a new draw each episode), or
    in real air real_air_env; TD3 keeps the spec's actor memory itself
    (td3_config's history_frames), SHAC trains on CueMemory's (spec.with_memory)
    and with the smooth break margins its loss weights rewards by
    (glider_jax.smooth_breaks)."""
    if spec.air == "real":
        env = real_air_env(spec)
    elif spec.air == "varied":
        env = VariedAirEnv()
        env = env if spec.learner == "td3" else with_memory(env, spec)
    else:  # the paper's air
        env = policy_env(spec)
    return SmoothBreaks(env) if spec.learner == "shac" else env


def train_params(spec: StudySpec, agent: AgentSpec):
    """EnvParams of an agent's training episodes (its start, cues, heading
    spread; for SHAC, which differentiates them, each RK4 step checkpointed)."""
    spread = spec.train_heading_spread_deg * np.pi / 180.0
    return eval_params(agent.train_start, agent.cues).replace(
        start_heading_spread=spread, remat=spec.learner == "shac").validate()


def agent_keys(spec: StudySpec, n: int) -> jax.Array:
    """One key per agent: fold_in(PRNGKey(spec.seed), agent index)."""
    root = jax.random.PRNGKey(spec.seed)
    return jax.vmap(lambda i: jax.random.fold_in(root, i))(jnp.arange(n))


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
        """
        local = n_agents // self.mesh.size
        group = max(1, min(-(-local // GROUPS_PER_DEVICE), MAX_GROUP_AGENTS))

        def local_chunk(state, params):
            return jax.lax.map(lambda sp: chunk_one(*sp), (state, params),
                               batch_size=group)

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


def _refuse_lost_finals(trainer: BatchTrainer, state) -> None:
    """Stop (before the chunk is saved) if any agent's replay overwrote the
    final observation of a truncated step it still holds (agents/replay.py)."""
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
