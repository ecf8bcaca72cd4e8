"""The TD3 training loop under lax.scan: one scan, or chunks of it.

Loop structure (all static): a run is total_steps / log_interval blocks; a block is
log_interval / (policy_delay x update_every) iterations; an iteration is
policy_delay times (update_every env steps, each stored, then one critic update)
then one actor update and the target updates.
Updates are skipped (lax.cond) while the env step count is below the warm-up.
Each iteration draws all its random numbers with one key split (see _draws).
A privileged critic (TD3Config.critic) changes only what is stored and what the
critics see: the same random draws, env steps and loop.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp

from agents.buffer import buffer_add, buffer_gather
from agents.config import TD3Config
from agents.contract import FINAL_CRITIC_OBSERVATION, Env
from agents.td3 import Nets, TrainState, actor_update, critic_update, init_state
from agents.validate import validate_chunk_steps, validate_config

Metrics = dict[str, jax.Array]


def _act(config: TD3Config, nets: Nets, state: TrainState, uniform: jax.Array,
         noise: jax.Array) -> jax.Array:
    """Normalised action: uniform in warm-up, else pi(o) + N(0, expl_noise).

    uniform (in [-1, 1]) and noise (standard normal) are pre-drawn, (action_dim,).
    """
    a = nets.actor.apply(state.actor, state.scaling.obs(state.obs))
    a = a + config.exploration_noise * noise
    return jnp.where(state.step < config.warmup_steps, uniform, jnp.clip(a, -1, 1))


def _critic_observations(config, env, env_params, state: TrainState, info):
    """{} or, for a privileged critic, the critic observations of the state
    acted in and of the state reached (before any reset) for the buffer."""
    if not config.privileged_critic:
        return {}
    if FINAL_CRITIC_OBSERVATION not in info:
        raise ValueError(
            f"TD3Config.critic = 'privileged' needs info[{FINAL_CRITIC_OBSERVATION!r}]"
            f" from {type(env).__name__}.step (the critic observation before the "
            "reset, agents/contract.py); its info has only "
            f"{', '.join(sorted(info))}")
    return {"critic_obs": env.critic_observation(env_params, state.env_state),
            "next_critic_obs": info[FINAL_CRITIC_OBSERVATION]}


def _env_step(config, nets, env, env_params, state: TrainState, draws, key):
    """Act, step the env (auto-reset), store (o, a, r*scale, final obs, term)
    and, for a privileged critic, the critic observations of o and o'."""
    a = _act(config, nets, state, draws["uniform"], draws["explore"])
    obs, env_state, reward, term, trunc, info = env.step(
        key, state.env_state, state.scaling.action(a), env_params)
    scaled = jnp.asarray(reward, jnp.float32) * config.reward_scale
    buf = buffer_add(state.buffer, state.obs, a, scaled, info["final_observation"],
                     term, **_critic_observations(config, env, env_params, state,
                                                  info))
    done = term | trunc
    ep_ret = state.episode_return + reward
    stats = {"episodes": done.astype(jnp.float32),
             "return_sum": jnp.where(done, ep_ret, 0.0)}
    state = state.replace(
        buffer=buf, env_state=env_state, obs=obs, step=state.step + 1,
        episode_return=jnp.where(done, 0.0, ep_ret).astype(jnp.float32))
    return state, stats


def _split_grid(key: jax.Array, rows: int, cols: int) -> jax.Array:
    """rows x cols independent keys from one (jax.random.split, reshaped)."""
    keys = jax.random.split(key, rows * cols)
    return keys.reshape((rows, cols) + keys.shape[1:])


def _draws(config: TD3Config, state: TrainState) -> tuple[TrainState, dict]:
    """All random numbers of one iteration (policy_delay transitions) at once.

    One split of the carried key; each kind of draw is one call for all
    policy_delay transitions: uniform warm-up actions, exploration noise and env
    keys (update_every of each per transition), buffer indices (transition j
    samples from the buffer after its own adds, size min(size + (j + 1) x
    update_every, capacity)) and target-smoothing noise.
    """
    pd, batch, ue = config.policy_delay, config.batch_size, config.update_every
    act_dim = state.buffer.action.shape[-1]
    key, k_uni, k_expl, k_env, k_idx, k_tgt = jax.random.split(state.key, 6)
    size = jnp.minimum(state.buffer.size + ue * (1 + jnp.arange(pd)),
                       state.buffer.reward.shape[0])
    draws = {
        "uniform": jax.random.uniform(k_uni, (pd, ue, act_dim), jnp.float32, -1.0,
                                      1.0),
        "explore": jax.random.normal(k_expl, (pd, ue, act_dim), jnp.float32),
        "env_key": _split_grid(k_env, pd, ue),
        "idx": jax.random.randint(k_idx, (pd, batch), 0, size[:, None]),
        "target": jax.random.normal(k_tgt, (pd, batch, act_dim), jnp.float32),
    }
    return state.replace(key=key), draws


def _transition(config, nets, env, env_params, state: TrainState, draws):
    """update_every env steps then one critic update (skipped during warm-up)."""
    steps = {k: draws[k] for k in ("uniform", "explore", "env_key")}
    state, stats = jax.lax.scan(
        lambda s, d: _env_step(config, nets, env, env_params, s, d, d["env_key"]),
        state, steps)
    stats = jax.tree.map(lambda x: x.sum(axis=0), stats)
    batch = buffer_gather(state.buffer, draws["idx"])

    def update(learner):
        s = state.replace(critic=learner[0], critic_opt=learner[1])
        s, info = critic_update(config, nets, s, batch, None, draws["target"])
        return (s.critic, s.critic_opt), info

    def skip(learner):
        return learner, {"critic_loss": jnp.zeros(()), "q": jnp.zeros(())}

    # the cond carries only what it changes (a vmapped cond selects its outputs)
    learn = state.step > config.warmup_steps
    learner, info = jax.lax.cond(learn, update, skip,
                                 (state.critic, state.critic_opt))
    state = state.replace(critic=learner[0], critic_opt=learner[1])
    batches = {"obs_batch": batch["obs"]}
    if config.privileged_critic:
        batches["critic_obs_batch"] = batch["critic_obs"]
    return state, {**stats, **info, **batches, "learn": learn.astype(jnp.float32)}


def _iteration(config, nets, env, env_params, state: TrainState, _):
    """policy_delay transitions, then the delayed actor and target updates.

    The random numbers of all policy_delay transitions are drawn at once; the
    transitions are an inner scan over them (unrolling it makes XLA copy the
    replay buffer to keep each gather before the next in-place add).
    """
    state, draws = _draws(config, state)
    state, out = jax.lax.scan(
        lambda s, d: _transition(config, nets, env, env_params, s, d),
        state, draws)
    learn = out["learn"][-1] > 0
    fields = ("actor", "actor_opt", "actor_target", "critic_target")

    def update(learner):
        s = state.replace(**dict(zip(fields, learner, strict=True)))
        critic_obs = (out["critic_obs_batch"][-1] if config.privileged_critic
                      else None)
        s, loss = actor_update(config, nets, s, out["obs_batch"][-1], critic_obs)
        return tuple(getattr(s, f) for f in fields), loss

    def skip(learner):
        return learner, jnp.zeros(())

    learner, actor_loss = jax.lax.cond(
        learn, update, skip, tuple(getattr(state, f) for f in fields))
    state = state.replace(**dict(zip(fields, learner, strict=True)))
    n_learn = out["learn"].sum()
    metrics = {
        "episodes": out["episodes"].sum(), "return_sum": out["return_sum"].sum(),
        "critic_loss": out["critic_loss"].sum(), "q": out["q"].sum(),
        "critic_updates": n_learn, "actor_loss": actor_loss,
        "actor_updates": learn.astype(jnp.float32),
    }
    return state, metrics


def _summarise(m: Metrics) -> Metrics:
    """Per-block metrics from summed per-iteration ones (NaN where undefined)."""
    def ratio(a, b):
        return jnp.where(b > 0, a / jnp.maximum(b, 1), jnp.nan)

    return {
        "episodes": m["episodes"], "critic_updates": m["critic_updates"],
        "mean_return": ratio(m["return_sum"], m["episodes"]),
        "critic_loss": ratio(m["critic_loss"], m["critic_updates"]),
        "q": ratio(m["q"], m["critic_updates"]),
        "actor_loss": ratio(m["actor_loss"], m["actor_updates"]),
    }


def _block(config, nets, env, env_params, state: TrainState, _):
    """log_interval env steps; returns one row of metrics."""
    state, m = jax.lax.scan(
        lambda s, x: _iteration(config, nets, env, env_params, s, x),
        state, None,
        length=config.log_interval // (config.policy_delay * config.update_every))
    return state, _summarise(jax.tree.map(lambda x: x.sum(axis=0), m))


def _prepare(config, env, env_params):
    validate_config(config, env, env_params)
    nets = Nets(config, env.action_space(env_params).shape[0])

    def init(key: jax.Array) -> TrainState:
        return init_state(config, nets, env, env_params, key)

    def blocks(state: TrainState, n: int) -> tuple[TrainState, Metrics]:
        return jax.lax.scan(
            lambda s, x: _block(config, nets, env, env_params, s, x),
            state, None, length=n)

    return init, blocks


def make_train(config: TD3Config, env: Env, env_params: Any
               ) -> Callable[[jax.Array], tuple[TrainState, Metrics]]:
    """train(key) -> (state, metrics): the whole run as one scan; pure, jittable.

    metrics: dict of arrays of shape (total_steps / log_interval,): episodes
    finished, mean_return of those (unscaled, NaN if none), critic_updates, mean
    critic_loss, q and actor_loss. vmap over key, env_params or (by calling
    make_train inside the mapped function) the config's numeric leaves.
    """
    init, blocks = _prepare(config, env, env_params)

    def train(key: jax.Array) -> tuple[TrainState, Metrics]:
        return blocks(init(key), config.total_steps // config.log_interval)

    return train


def make_train_chunks(config: TD3Config, env: Env, env_params: Any,
                      chunk_steps: int
                      ) -> tuple[Callable, Callable[[TrainState], Any], int]:
    """(init(key) -> state, run_chunk(state) -> (state, metrics), n_chunks).

    run_chunk advances chunk_steps env steps; n_chunks calls of it after init give
    bit-identical state and metrics (concatenated) to make_train's train(key).
    """
    validate_chunk_steps(config, chunk_steps)
    init, blocks = _prepare(config, env, env_params)

    def run_chunk(state: TrainState) -> tuple[TrainState, Metrics]:
        return blocks(state, chunk_steps // config.log_interval)

    return init, run_chunk, config.total_steps // chunk_steps
