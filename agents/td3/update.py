"""TD3 state, initialisation and one update (paper eqs. 7-11) for a single agent."""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import optax
from flax import struct

from agents.contract import Env
from agents.keys import raw_key
from agents.learner_state import LearnerState
from agents.networks import Actor, Critic, RecurrentActor, TwinCritic, first_head
from agents.spaces import window_scaling
from agents.td3.config import TD3Config
from agents.td3.replay import Replay, Transition, policy_window, replay_init


@struct.dataclass(kw_only=True)
class TrainState(LearnerState):
    """Everything one agent needs to continue training (a pytree of arrays).

    actor/critic params and their targets, Adam states, the replay
    (agents/td3/replay.py: each step once, the policy's windows rebuilt from it),
    the env state and current observation (the env's, one step; the policy
    acts on its window, ``acting_obs``), the rng key (raw uint32 (2,)), the
    env step count, the running (unscaled) return of the current episode and
    the obs/action scaling of the policy's window, taken from the env's
    spaces; critic_scaling normalises the critic's windows of a privileged
    critic (None for a symmetric one, whose critics take the actor's scaled
    window), critic_obs the env's critic observation of the current state
    (None for a symmetric critic).
    """

    actor_target: Any
    buffer: Replay
    critic_obs: jax.Array | None = None
    acting_obs: jax.Array | None = None


class Nets:
    """The flax modules and optimisers of one configuration."""

    def __init__(self, config: TD3Config, action_dim: int):
        dt = config.matmul_dtype
        if config.actor == "gru":
            self.actor = RecurrentActor(
                config.actor_hidden, action_dim, config.history_frames,
                action_dim if config.history_last_action else 0,
                config.actor_gru_width, dt)
        else:
            self.actor = Actor(config.actor_hidden, action_dim, dt)
        self.critic = TwinCritic(config.critic_hidden, dt)
        self.q1 = Critic(config.critic_hidden, dt)
        critic_updates = max(config.total_steps - config.warmup_steps, 1)
        self.actor_tx = optax.adam(_rate(config, critic_updates // config.policy_delay))
        self.critic_tx = optax.adam(_rate(config, critic_updates))


def _rate(config: TD3Config, updates: int):
    """The Adam step size: constant, or falling linearly over ``updates``."""
    if config.lr_final_fraction is None:
        return config.learning_rate
    return optax.linear_schedule(
        config.learning_rate, config.learning_rate * config.lr_final_fraction,
        max(updates, 1))


def init_state(config: TD3Config, nets: Nets, env: Env, env_params: Any,
               key: jax.Array) -> TrainState:
    """Fresh networks (targets equal to them), empty replay, env reset.

    A privileged critic is initialised on the env's critic observation; the
    random draws are the same for both kinds of critic."""
    key = raw_key(key)
    key, k_actor, k_critic, k_reset = jax.random.split(key, 4)
    obs_space = env.observation_space(env_params)
    act_space = env.action_space(env_params)
    window = {"frames": config.history_frames,
              "last_action": config.history_last_action}
    scaling = window_scaling(obs_space, act_space, config.normalize_obs, **window)
    obs, env_state = env.reset(k_reset, env_params)
    act_dim = act_space.shape[0]
    critic_scaling = critic_obs = critic_dim = None
    if config.privileged_critic:
        critic_scaling = window_scaling(
            obs_space, act_space, config.normalize_obs, **window,
            head_space=env.critic_observation_space(env_params))
        critic_obs = env.critic_observation(env_params, env_state)
        critic_dim = critic_obs.shape[0]
    buf = replay_init(config.replay_capacity, obs.shape[0], act_dim, **window,
                      critic_obs_dim=critic_dim,
                      final_capacity=config.final_capacity, dtype=obs.dtype)
    acting = policy_window(buf, obs)
    actor = nets.actor.init(k_actor, scaling.obs(acting))
    critic_in = scaling.obs(acting)
    if critic_obs is not None:
        critic_in = critic_scaling.obs(jnp.concatenate(
            [critic_obs.astype(acting.dtype), acting[obs.shape[0]:]]))
    critic = nets.critic.init(k_critic, critic_in, jnp.zeros((act_dim,),
                                                             obs.dtype))
    return TrainState(
        actor=actor, actor_target=actor, critic=critic, critic_target=critic,
        actor_opt=nets.actor_tx.init(actor), critic_opt=nets.critic_tx.init(critic),
        buffer=buf, env_state=env_state, obs=obs, key=key,
        step=jnp.zeros((), jnp.int32),
        episode_return=jnp.zeros((), jnp.float32), scaling=scaling,
        critic_scaling=critic_scaling, critic_obs=critic_obs, acting_obs=acting,
    )


class CriticStats(NamedTuple):
    """One critic update's summed eq. 9 loss of both critics and mean Q."""

    critic_loss: jax.Array
    q: jax.Array


def critic_inputs(state: TrainState, critic_obs: jax.Array | None,
                  actor_inputs: jax.Array) -> jax.Array:
    """The critics' (normalised) observations of a batch: critic_obs (raw critic
    observations) through critic_scaling for a privileged critic, else the
    actor's normalised observations themselves."""
    if state.critic_scaling is None:
        return actor_inputs
    return state.critic_scaling.obs(critic_obs)


def td_target(config: TD3Config, nets: Nets, state: TrainState,
              batch: Transition,
              key: jax.Array | None, noise: jax.Array | None = None) -> jax.Array:
    """Eqs. 7-8: y = r + gamma (1 - terminated) min_i Q'_i(o', pi'(o') + clipped eps).

    Only `terminated` stops the bootstrap; truncated transitions bootstrap from
    their true final observation (stored as next_obs). Shape (B,). batch: a
    Transition (only next_obs, reward, terminated and next_critic_obs are
    read). noise: standard normal draws of shape (B,
    action_dim), or None to draw them from key. With a privileged critic the
    target actor acts on the next actor observation and the target critics
    judge on the next critic observation (next_critic_obs).
    """
    next_obs = state.scaling.obs(batch.next_obs)
    next_critic = critic_inputs(state, batch.next_critic_obs, next_obs)
    a_next = nets.actor.apply(state.actor_target, next_obs)
    if noise is None:
        noise = jax.random.normal(key, a_next.shape, a_next.dtype)
    noise = noise * config.policy_noise
    noise = jnp.clip(noise, -config.noise_clip, config.noise_clip)
    a_next = jnp.clip(a_next + noise, -1.0, 1.0)
    q_next = nets.critic.apply(state.critic_target, next_critic, a_next).min(axis=0)
    not_done = 1.0 - batch.terminated.astype(q_next.dtype)
    return jax.lax.stop_gradient(batch.reward + config.gamma * not_done * q_next)


def critic_update(config: TD3Config, nets: Nets, state: TrainState,
                  batch: Transition,
                  key: jax.Array | None, noise: jax.Array | None = None
                  ) -> tuple[TrainState, CriticStats]:
    """Eq. 9 on both critics (summed MSE to the shared target), one Adam step."""
    y = td_target(config, nets, state, batch, key, noise)
    obs = critic_inputs(state, batch.critic_obs, state.scaling.obs(batch.obs))

    def loss_fn(params):
        q = nets.critic.apply(params, obs, batch.action)  # (2, B)
        return jnp.mean((q - y) ** 2, axis=-1).sum(), q

    (loss, q), grads = jax.value_and_grad(loss_fn, has_aux=True)(state.critic)
    updates, opt = nets.critic_tx.update(grads, state.critic_opt, state.critic)
    critic = optax.apply_updates(state.critic, updates)
    state = state.replace(critic=critic, critic_opt=opt)
    return state, CriticStats(critic_loss=loss, q=q.mean())


def actor_update(config: TD3Config, nets: Nets, state: TrainState,
                 obs_batch: jax.Array, critic_obs_batch: jax.Array | None = None
                 ) -> tuple[TrainState, jax.Array]:
    """Eq. 10 (maximise Q1(o, pi(o))) then the Polyak target updates of eq. 11.

    A privileged critic judges on the critic observations of the same
    transitions: the loss is -Q1(critic_obs, pi(obs)).
    """
    if (state.critic_scaling is None) != (critic_obs_batch is None):
        raise ValueError("actor_update: critic_obs_batch is required exactly for a "
                         "privileged critic (a TrainState with critic_scaling)")
    obs = state.scaling.obs(obs_batch)
    critic_obs = critic_inputs(state, critic_obs_batch, obs)
    q1_params = first_head(state.critic)

    def loss_fn(params):
        return -nets.q1.apply(q1_params, critic_obs,
                              nets.actor.apply(params, obs)).mean()

    loss, grads = jax.value_and_grad(loss_fn)(state.actor)
    updates, opt = nets.actor_tx.update(grads, state.actor_opt, state.actor)
    actor = optax.apply_updates(state.actor, updates)
    tau = config.tau
    state = state.replace(
        actor=actor, actor_opt=opt,
        actor_target=optax.incremental_update(actor, state.actor_target, tau),
        critic_target=optax.incremental_update(
            state.critic, state.critic_target, tau),
    )
    return state, loss
