"""The TD3 training loop under lax.scan: one scan, or chunks of it.

``make_train(config, env, env_params)`` gives ``train(key) -> (state, metrics)``
(PureJaxRL's make_train style): pure, jittable, vmappable. ``make_train_chunks``
gives the same loop cut into chunks of ``chunk_steps`` env steps, for checkpoints
between them; n_chunks calls give the one scan's state and metrics bit for bit.

Outline (every loop is a lax.scan of static length; pd = policy_delay, ue =
update_every)::

    train(key)
      state = init_state(key)        nets (targets = nets), Adam, empty buffer, reset
      _block x (total_steps / log_interval)      -> one row of metrics (_summarise)
        _iteration x (log_interval / (pd ue))
          _iteration_draws          one split of state.key: every random number
                                    of the pd transitions below (IterationDraws)
          _transition x pd
            _collect                ue env steps:
              _env_step x ue          act (uniform during warm-up, else
                                      pi(window) + noise), env.step
                                      (auto-reset), store the step once
                                      (agents/td3/replay.py), count finished
                                      episodes
            _update_critic          gather a batch (windows rebuilt), one
                                    critic update (eq. 9)
          _update_actor             on the last transition's batch: one actor
                                    update (eq. 10) and the Polyak targets (eq. 11)

Warm-up gating: ``_update_critic`` and ``_update_actor`` run under lax.cond,
skipped while the env step count (after the transition's env steps) is at most
config.warmup_steps; ``_act`` draws uniform actions below it. A chunk
(``run_chunk``) is chunk_steps / log_interval blocks: the block scan cut into
pieces, so the chunks' concatenated metrics are train's rows.

A privileged critic (TD3Config.critic) changes only what is stored and what the
critics see: the same random draws, env steps and loop.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import chex
import jax
import jax.numpy as jnp

from agents.contract import FINAL_CRITIC_OBSERVATION, Env
from agents.td3.config import TD3Config
from agents.td3.replay import (
    ReplayStep,
    Transition,
    replay_add,
    replay_gather,
    window_step,
)
from agents.td3.update import (
    CriticStats,
    Nets,
    TrainState,
    actor_update,
    critic_update,
    init_state,
)
from agents.td3.validate import validate_chunk_steps, validate_config

#: The public metrics: name -> array, one row per block.
Metrics = dict[str, jax.Array]


class ActionDraws(NamedTuple):
    """Pre-drawn action randomness, each (..., action_dim): uniform warm-up
    actions in [-1, 1] and standard normal exploration noise."""

    uniform: jax.Array
    explore: jax.Array


class IterationDraws(NamedTuple):
    """All random numbers of one iteration; leading axis pd (one per transition).

    action: ActionDraws of (pd, ue, action_dim); env_key: (pd, ue, 2) raw keys;
    idx: (pd, batch_size) buffer indices; target: (pd, batch_size, action_dim)
    standard normal target-smoothing noise (eq. 7).
    """

    action: ActionDraws
    env_key: jax.Array
    idx: jax.Array
    target: jax.Array


class EpisodeStats(NamedTuple):
    """Episodes finished and the sum of their (unscaled) returns."""

    episodes: jax.Array
    return_sum: jax.Array


class ActorBatch(NamedTuple):
    """What the actor update reads of a batch: obs (B, obs_dim) and, for a
    privileged critic, critic_obs (B, critic_obs_dim) (else None)."""

    obs: jax.Array
    critic_obs: jax.Array | None


class TransitionOut(NamedTuple):
    """One transition's output: its episodes, critic stats (zeros if skipped),
    the batch the actor may learn on and learn (1.0 if the critic updated)."""

    episodes: EpisodeStats
    critic: CriticStats
    batch: ActorBatch
    learn: jax.Array


class IterationMetrics(NamedTuple):
    """Sums over one iteration: episodes finished and their returns, critic
    loss and q over its critic updates, the counts of critic and actor updates
    and the actor loss (0 when skipped)."""

    episodes: jax.Array
    return_sum: jax.Array
    critic_loss: jax.Array
    q: jax.Array
    critic_updates: jax.Array
    actor_loss: jax.Array
    actor_updates: jax.Array


def _act(config: TD3Config, nets: Nets, state: TrainState, uniform: jax.Array,
         noise: jax.Array) -> jax.Array:
    """Normalised action: uniform in warm-up, else pi(o) + N(0, expl_noise).

    uniform (in [-1, 1]) and noise (standard normal) are pre-drawn, (action_dim,).
    """
    a = nets.actor.apply(state.actor, state.scaling.obs(state.acting_obs))
    a = a + config.exploration_noise * noise
    return jnp.where(state.step < config.warmup_steps, uniform, jnp.clip(a, -1, 1))


def _critic_observations(config: TD3Config, env: Env, env_params: Any,
                         env_state: Any, info: dict
                         ) -> tuple[jax.Array | None, jax.Array | None]:
    """(None, None) or, for a privileged critic, the critic observations of
    the state reached before any reset (info's) and of the state the agent
    acts in next (after any reset)."""
    if not config.privileged_critic:
        return None, None
    if FINAL_CRITIC_OBSERVATION not in info:
        raise ValueError(
            f"TD3Config.critic = 'privileged' needs info[{FINAL_CRITIC_OBSERVATION!r}]"
            f" from {type(env).__name__}.step (the critic observation before the "
            "reset, agents/contract.py); its info has only "
            f"{', '.join(sorted(info))}")
    return (info[FINAL_CRITIC_OBSERVATION],
            env.critic_observation(env_params, env_state))


def _check_step(env: Env, state: TrainState, obs: jax.Array, reward: jax.Array,
                term: jax.Array, trunc: jax.Array, info: dict) -> None:
    """Trace-time shapes of one env.step (agents/contract.py): scalar reward
    and flags, the observation and final observation shaped as the last."""
    name = f"{type(env).__name__}.step"
    chex.assert_rank([reward, term, trunc], 0, custom_message=(
        f"{name}'s reward, terminated, truncated must be scalars"))
    chex.assert_equal_shape([state.obs, obs, info["final_observation"]],
                            custom_message=f"{name}'s obs, final_observation "
                            "and the last obs must have one shape")


def _env_step(config: TD3Config, nets: Nets, env: Env, env_params: Any,
              state: TrainState, draws: ActionDraws, key: jax.Array
              ) -> tuple[TrainState, EpisodeStats]:
    """One env step: act on the policy's window, env.step (auto-reset), store
    the step once (o, a, r x reward_scale, the flags, the final observation,
    the next observation; the critic's too for a privileged critic); count a
    finished episode and its return."""
    a = _act(config, nets, state, draws.uniform, draws.explore)
    obs, env_state, reward, term, trunc, info = env.step(
        key, state.env_state, state.scaling.action(a), env_params)
    _check_step(env, state, obs, reward, term, trunc, info)
    scaled = jnp.asarray(reward, jnp.float32) * config.reward_scale
    final_critic, next_critic = _critic_observations(config, env, env_params,
                                                     env_state, info)
    buf = replay_add(state.buffer, ReplayStep(
        obs=state.obs, critic_obs=state.critic_obs, action=a, reward=scaled,
        terminated=term, truncated=trunc, final_obs=info["final_observation"],
        final_critic_obs=final_critic, next_obs=obs, next_critic_obs=next_critic))
    done = term | trunc
    ep_ret = state.episode_return + reward
    stats = EpisodeStats(episodes=done.astype(jnp.float32),
                         return_sum=jnp.where(done, ep_ret, 0.0))
    window = window_step(state.acting_obs, obs, a, done, config.history_frames,
                         config.history_last_action)
    state = state.replace(
        buffer=buf, env_state=env_state, obs=obs, critic_obs=next_critic,
        acting_obs=window, step=state.step + 1,
        episode_return=jnp.where(done, 0.0, ep_ret).astype(jnp.float32))
    return state, stats


def _split_grid(key: jax.Array, rows: int, cols: int) -> jax.Array:
    """rows x cols independent keys from one (jax.random.split, reshaped)."""
    keys = jax.random.split(key, rows * cols)
    return keys.reshape((rows, cols) + keys.shape[1:])


def _iteration_draws(config: TD3Config, state: TrainState
                     ) -> tuple[TrainState, IterationDraws]:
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
                       state.buffer.capacity)
    action = ActionDraws(
        uniform=jax.random.uniform(k_uni, (pd, ue, act_dim), jnp.float32, -1.0,
                                   1.0),
        explore=jax.random.normal(k_expl, (pd, ue, act_dim), jnp.float32))
    draws = IterationDraws(
        action=action, env_key=_split_grid(k_env, pd, ue),
        idx=jax.random.randint(k_idx, (pd, batch), 0, size[:, None]),
        target=jax.random.normal(k_tgt, (pd, batch, act_dim), jnp.float32))
    return state.replace(key=key), draws


def _collect(config: TD3Config, nets: Nets, env: Env, env_params: Any,
             state: TrainState, action: ActionDraws, env_key: jax.Array
             ) -> tuple[TrainState, EpisodeStats]:
    """update_every env steps (a scan of _env_step); their summed EpisodeStats.
    action: ActionDraws of (update_every, action_dim); env_key (update_every, 2)."""
    state, stats = jax.lax.scan(
        lambda s, x: _env_step(config, nets, env, env_params, s, x[0], x[1]),
        state, (action, env_key))
    return state, jax.tree.map(lambda x: x.sum(axis=0), stats)


def _update_critic(config: TD3Config, nets: Nets, state: TrainState,
                   idx: jax.Array, noise: jax.Array
                   ) -> tuple[TrainState, CriticStats, Transition, jax.Array]:
    """Gather the batch at idx (batch_size,) and make one critic update with
    target noise (batch_size, action_dim), skipped (zero stats) while
    state.step <= warmup_steps; (state, stats, batch, learn)."""
    batch = replay_gather(state.buffer, idx)

    def update(learner):
        s = state.replace(critic=learner[0], critic_opt=learner[1])
        s, stats = critic_update(config, nets, s, batch, None, noise)
        return (s.critic, s.critic_opt), stats

    def skip(learner):
        return learner, CriticStats(critic_loss=jnp.zeros(()), q=jnp.zeros(()))

    # the cond carries only what it changes (a vmapped cond selects its outputs)
    learn = state.step > config.warmup_steps
    learner, stats = jax.lax.cond(learn, update, skip,
                                  (state.critic, state.critic_opt))
    state = state.replace(critic=learner[0], critic_opt=learner[1])
    return state, stats, batch, learn


def _transition(config: TD3Config, nets: Nets, env: Env, env_params: Any,
                state: TrainState, draws: IterationDraws
                ) -> tuple[TrainState, TransitionOut]:
    """One transition of an iteration: _collect (update_every env steps), then
    _update_critic. draws: this transition's row of the IterationDraws."""
    state, episodes = _collect(config, nets, env, env_params, state, draws.action,
                               draws.env_key)
    state, stats, batch, learn = _update_critic(config, nets, state, draws.idx,
                                                draws.target)
    return state, TransitionOut(episodes=episodes, critic=stats,
                                batch=ActorBatch(batch.obs, batch.critic_obs),
                                learn=learn.astype(jnp.float32))


def _update_actor(config: TD3Config, nets: Nets, state: TrainState,
                  batch: ActorBatch, learn: jax.Array
                  ) -> tuple[TrainState, jax.Array]:
    """One actor update and the target updates on batch, if learn (else
    skipped: loss 0); (state, actor loss)."""
    fields = ("actor", "actor_opt", "actor_target", "critic_target")

    def update(learner):
        s = state.replace(**dict(zip(fields, learner, strict=True)))
        s, loss = actor_update(config, nets, s, batch.obs, batch.critic_obs)
        return tuple(getattr(s, f) for f in fields), loss

    def skip(learner):
        return learner, jnp.zeros(())

    learner, actor_loss = jax.lax.cond(
        learn, update, skip, tuple(getattr(state, f) for f in fields))
    return state.replace(**dict(zip(fields, learner, strict=True))), actor_loss


def _iteration(config: TD3Config, nets: Nets, env: Env, env_params: Any,
               state: TrainState, _: Any) -> tuple[TrainState, IterationMetrics]:
    """policy_delay transitions, then the delayed actor and target updates.

    The random numbers of all policy_delay transitions are drawn at once; the
    transitions are an inner scan over them (unrolling it makes XLA copy the
    replay buffer to keep each gather before the next in-place add). The actor
    learns on the last transition's batch when its critic update ran.
    """
    state, draws = _iteration_draws(config, state)
    state, out = jax.lax.scan(
        lambda s, d: _transition(config, nets, env, env_params, s, d),
        state, draws)
    learn = out.learn[-1] > 0
    last = jax.tree.map(lambda x: x[-1], out.batch)
    state, actor_loss = _update_actor(config, nets, state, last, learn)
    return state, IterationMetrics(
        episodes=out.episodes.episodes.sum(),
        return_sum=out.episodes.return_sum.sum(),
        critic_loss=out.critic.critic_loss.sum(), q=out.critic.q.sum(),
        critic_updates=out.learn.sum(), actor_loss=actor_loss,
        actor_updates=learn.astype(jnp.float32))


def _summarise(m: IterationMetrics) -> Metrics:
    """A block's public metrics row from its summed IterationMetrics (NaN where
    undefined)."""
    def ratio(a, b):
        return jnp.where(b > 0, a / jnp.maximum(b, 1), jnp.nan)

    return {
        "episodes": m.episodes, "critic_updates": m.critic_updates,
        "mean_return": ratio(m.return_sum, m.episodes),
        "critic_loss": ratio(m.critic_loss, m.critic_updates),
        "q": ratio(m.q, m.critic_updates),
        "actor_loss": ratio(m.actor_loss, m.actor_updates),
    }


def _block(config: TD3Config, nets: Nets, env: Env, env_params: Any,
           state: TrainState, _: Any) -> tuple[TrainState, Metrics]:
    """log_interval env steps; returns one row of metrics."""
    state, m = jax.lax.scan(
        lambda s, x: _iteration(config, nets, env, env_params, s, x),
        state, None,
        length=config.log_interval // (config.policy_delay * config.update_every))
    return state, _summarise(jax.tree.map(lambda x: x.sum(axis=0), m))


def _prepare(config: TD3Config, env: Env, env_params: Any
             ) -> tuple[Callable[[jax.Array], TrainState],
                        Callable[[TrainState, int], tuple[TrainState, Metrics]]]:
    """(init(key), blocks(state, n)) after the config checks: a fresh state and
    n blocks of the loop (the scan train and run_chunk share)."""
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
