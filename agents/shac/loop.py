"""SHAC (Xu et al. 2022): a policy trained through the simulator's gradients.

Per window (one actor update): ``num_envs`` envs, vmapped, fly ``horizon`` steps
from where the last window left them, the actor's actions feeding the
auto-resetting ``env.step``, and the actor's loss is differentiated through the
whole window (the env's dynamics included):

    loss = -1/(N H) sum_envs sum_t [ w_t r_t + cut_t w_(t+1) (1 - term_t) V'(s'_t) ]

r_t the scaled reward, V' the target critic on the state a step reached before
any reset (the bootstrap of the tail beyond the window, at an episode's end or
the window's), cut_t true at an episode's last step or the window's, w_t the
discount gamma^k since the episode's start in this window times, for an env with
``break_margins`` (agents.contract.SmoothBreaksEnv), the smooth survival of the
steps before: prod sigmoid(margin / survival_scale). Gradients stop at episode
boundaries (a reset state does not depend on the actor) and at the window's
start. The gradient's global norm is clipped to grad_clip (windows with a
non-finite gradient skip the update and are counted). Then the critic V fits
TD(lambda) targets of the window's states (critic_epochs passes of
critic_minibatches minibatches) and the target critic moves towards it.

The actor is agents.networks.Actor with the env's Scaling, so ``agents.policy_of``
gives the same ``Policy`` TD3 gives, and agents.evaluate flies it unchanged.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import chex
import flax.linen as nn
import jax
import jax.numpy as jnp
import optax
from flax import struct

from agents.contract import FINAL_CRITIC_OBSERVATION, Env, has_break_margins
from agents.keys import raw_key
from agents.learner_state import LearnerState
from agents.networks import MLP, Actor
from agents.shac.config import (
    SHACConfig,
    validate_shac_chunk_steps,
    validate_shac_config,
)
from agents.spaces import make_scaling

Metrics = dict[str, jax.Array]


@struct.dataclass(kw_only=True)
class SHACState(LearnerState):
    """One agent (agents.learner_state.LearnerState's fields, nothing more): its
    env state, observation and running return are num_envs wide, step counts
    all envs together."""


class WindowDraws(NamedTuple):
    """All random numbers of one window: action noise (horizon, num_envs,
    action_dim) standard normal, env keys (horizon, num_envs, 2) and the key
    of the critic fit's shuffles."""

    noise: jax.Array
    env_key: jax.Array
    fit: jax.Array


class StepRecord(NamedTuple):
    """One window step of all envs, (num_envs, ...) each, gradients stopped:
    x the critic input of the state acted in, r the scaled reward, v the
    target value of the state reached (before any reset), term and cut (0/1
    floats), reward (unscaled), done (bool), w the weight w_(t+1)."""

    x: jax.Array
    r: jax.Array
    v: jax.Array
    term: jax.Array
    cut: jax.Array
    reward: jax.Array
    done: jax.Array
    w: jax.Array


class ActorStats(NamedTuple):
    """One window's actor update: loss and gradient norm before clipping (0 if
    not finite), and clipped / nonfinite as 0/1 floats."""

    actor_loss: jax.Array
    grad_norm: jax.Array
    clipped: jax.Array
    nonfinite: jax.Array


class WindowMetrics(NamedTuple):
    """One window's metrics (summed over windows into a row by _summarise)."""

    actor_loss: jax.Array
    grad_norm: jax.Array
    clipped: jax.Array
    nonfinite: jax.Array
    episodes: jax.Array
    return_sum: jax.Array
    critic_loss: jax.Array
    value: jax.Array
    windows: jax.Array


class Value(nn.Module):
    """State value: normalised critic input (..., d) -> V (...)."""

    hidden: tuple[int, ...]

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        return MLP(self.hidden, 1)(x)[..., 0]


def _rate(lr, fraction: float | None, updates: int):
    """Adam's step size: constant, or falling linearly to lr x fraction."""
    if fraction is None:
        return lr
    return optax.linear_schedule(lr, lr * fraction, max(updates, 1))


class SHACNets:
    """The flax modules and optimisers of one configuration (Adam betas 0.7,
    0.95: Xu et al. 2022 and Brax APG)."""

    def __init__(self, config: SHACConfig, action_dim: int):
        self.actor = Actor(config.actor_hidden, action_dim)
        self.value = Value(config.critic_hidden)
        fits = config.windows * config.critic_epochs * config.critic_minibatches
        frac = config.lr_final_fraction
        self.actor_tx = optax.adam(_rate(config.actor_lr, frac, config.windows),
                                   b1=0.7, b2=0.95)
        self.critic_tx = optax.adam(_rate(config.critic_lr, frac, fits),
                                    b1=0.7, b2=0.95)


class Ctx:
    """What every step needs: config, nets, env, env_params (unbatched)."""

    def __init__(self, config: SHACConfig, env: Env, env_params: Any):
        self.config, self.env, self.params = config, env, env_params
        self.nets = SHACNets(config, env.action_space(env_params).shape[0])
        self.margins = has_break_margins(env)

        def step(key, state, action):
            return env.step(key, state, action, env_params)

        step = jax.vmap(step)
        self.step = jax.checkpoint(step) if config.remat else step


def critic_input(ctx: Ctx, state: SHACState, env_state: Any, obs: jax.Array
                 ) -> jax.Array:
    """The critic's normalised input (N, d) of the envs' states: their actor
    observation, or for a privileged critic their critic observation."""
    if state.critic_scaling is None:
        return state.scaling.obs(obs)
    raw = jax.vmap(lambda s: ctx.env.critic_observation(ctx.params, s))(env_state)
    return state.critic_scaling.obs(raw)


def final_input(ctx: Ctx, state: SHACState, info: dict) -> jax.Array:
    """The critic's input (N, d) of the states a step reached before any reset."""
    if state.critic_scaling is None:
        return state.scaling.obs(info["final_observation"])
    if FINAL_CRITIC_OBSERVATION not in info:
        raise ValueError(f"SHACConfig.critic = 'privileged' needs info["
                         f"{FINAL_CRITIC_OBSERVATION!r}] from env.step")
    return state.critic_scaling.obs(info[FINAL_CRITIC_OBSERVATION])


def log_survival(ctx: Ctx, info: dict) -> jax.Array:
    """(N,) sum of log sigmoid(margin / survival_scale) over the env's break
    margins of each step (0 for an env without break_margins)."""
    if not ctx.margins:
        return jnp.zeros(info["final_observation"].shape[:1])
    m = jax.vmap(lambda i: ctx.env.break_margins(ctx.params, i))(info)
    return jax.nn.log_sigmoid(m / ctx.config.survival_scale).sum(axis=-1)


def init_shac_state(ctx: Ctx, key: jax.Array) -> SHACState:
    """Fresh actor and critic (the target equal to it), num_envs envs reset, then
    staggered by up to stagger_steps forward steps of the fresh actor."""
    cfg, env, params = ctx.config, ctx.env, ctx.params
    key, k_actor, k_critic, k_reset, k_stagger = jax.random.split(raw_key(key), 5)
    scaling = make_scaling(env.observation_space(params), env.action_space(params),
                           cfg.normalize_obs)
    keys = jax.random.split(k_reset, cfg.num_envs)
    obs, env_state = jax.vmap(lambda k: env.reset(k, params))(keys)
    actor = ctx.nets.actor.init(k_actor, scaling.obs(obs[0]))
    critic_scaling = None
    if cfg.privileged_critic:
        critic_scaling = make_scaling(env.critic_observation_space(params),
                                      env.action_space(params), cfg.normalize_obs)
    state = SHACState(
        actor=actor, critic=None, critic_target=None, actor_opt=None,
        critic_opt=None, env_state=env_state, obs=obs, key=key,
        step=jnp.zeros((), jnp.int32),
        episode_return=jnp.zeros((cfg.num_envs,), jnp.float32), scaling=scaling,
        critic_scaling=critic_scaling)
    critic = ctx.nets.value.init(k_critic, critic_input(ctx, state, env_state,
                                                        obs)[0])
    state = state.replace(critic=critic, critic_target=critic,
                          actor_opt=ctx.nets.actor_tx.init(actor),
                          critic_opt=ctx.nets.critic_tx.init(critic))
    return stagger(ctx, state, k_stagger)


def stagger(ctx: Ctx, state: SHACState, key: jax.Array) -> SHACState:
    """Env i takes offset_i ~ U{0..stagger_steps-1} forward steps of the actor
    (auto-resetting), so the envs' episodes are out of phase."""
    n = ctx.config.stagger_steps
    if n == 0:
        return state
    k_off, k_env = jax.random.split(key)
    offset = jax.random.randint(k_off, (ctx.config.num_envs,), 0, n)
    keys = jax.random.split(k_env, n * ctx.config.num_envs).reshape(
        (n, ctx.config.num_envs) + k_env.shape)

    def body(carry, xs):
        env_state, obs = carry
        t, k = xs
        a = ctx.nets.actor.apply(state.actor, state.scaling.obs(obs))
        obs2, s2, *_ = ctx.step(k, env_state, state.scaling.action(a))
        go = t < offset
        keep = lambda new, old: jnp.where(  # noqa: E731
            go.reshape(go.shape + (1,) * (new.ndim - 1)), new, old)
        return (jax.tree.map(keep, s2, env_state), keep(obs2, obs)), None

    (env_state, obs), _ = jax.lax.scan(body, (state.env_state, state.obs),
                                       (jnp.arange(n), keys))
    return state.replace(env_state=env_state, obs=obs)


def _window_step(ctx: Ctx, state: SHACState, actor_params, carry, xs):
    """One differentiable step of all envs; the loss term and the records."""
    cfg, nets = ctx.config, ctx.nets
    env_state, obs, weight = carry
    noise, keys, last = xs
    a = nets.actor.apply(actor_params, state.scaling.obs(obs))
    a = jnp.clip(a + cfg.action_noise * noise, -1.0, 1.0)
    x = jax.lax.stop_gradient(critic_input(ctx, state, env_state, obs))
    obs2, s2, r, term, trunc, info = ctx.step(keys, env_state,
                                              state.scaling.action(a))
    chex.assert_shape([r, term, trunc], (cfg.num_envs,), custom_message=(
        "env.step's reward, terminated, truncated must be scalars"))
    chex.assert_equal_shape([obs, obs2], custom_message=(
        "env.step's obs must have the shape of reset's"))
    v_final = nets.value.apply(state.critic_target, final_input(ctx, state, info))
    r_s = jnp.asarray(r, weight.dtype) * cfg.reward_scale
    done = term | trunc
    cut = done | last
    w_next = weight * cfg.gamma * jnp.exp(log_survival(ctx, info))
    term_f = term.astype(weight.dtype)
    contrib = weight * r_s + jnp.where(cut, w_next * (1.0 - term_f) * v_final, 0.0)
    weight = jnp.where(done, 1.0, w_next).astype(weight.dtype)
    rec = jax.lax.stop_gradient(StepRecord(
        x=x, r=r_s, v=v_final, term=term_f, cut=cut.astype(weight.dtype),
        reward=r, done=done, w=w_next))
    return (s2, obs2, weight), (contrib, rec)


def actor_loss(actor_params: Any, ctx: Ctx, state: SHACState,
               draws: WindowDraws) -> tuple[jax.Array, tuple[Any, jax.Array,
                                                          StepRecord]]:
    """(loss, (env_state, obs, records)) of one window flown from state."""
    cfg = ctx.config
    start = jax.lax.stop_gradient((state.env_state, state.obs))
    carry = (*start, jnp.ones((cfg.num_envs,), jnp.result_type(float)))
    last = jnp.arange(cfg.horizon) == cfg.horizon - 1
    (env_state, obs, _), (contrib, rec) = jax.lax.scan(
        lambda c, xs: _window_step(ctx, state, actor_params, c, xs), carry,
        (draws.noise, draws.env_key, last))
    loss = -contrib.sum() / (cfg.num_envs * cfg.horizon)
    return loss, (env_state, obs, rec)


def td_lambda_targets(r: jax.Array, v: jax.Array, term: jax.Array, cut: jax.Array,
                      gamma: jax.Array, lam: jax.Array) -> jax.Array:
    """TD(lambda) returns (T, ...) of a window: G_t = r_t + gamma (cut_t ? (1 -
    term_t) v_t : (1 - lam) v_t + lam G_(t+1)), v_t the value of the state step t
    reached (before any reset), cut_t at an episode's end or the window's last
    step (which must be cut)."""
    def back(g_next, xs):
        r_t, v_t, term_t, cut_t = xs
        tail = jnp.where(cut_t > 0, (1.0 - term_t) * v_t,
                         (1.0 - lam) * v_t + lam * g_next)
        g = r_t + gamma * tail
        return g, g

    _, g = jax.lax.scan(back, jnp.zeros_like(r[0]), (r, v, term, cut), reverse=True)
    return g


def clip_gradient(grads, loss: jax.Array, max_norm: jax.Array):
    """(grads scaled to global norm <= max_norm, or zeros if non-finite; the norm
    before clipping; whether clipped; whether finite)."""
    norm = jnp.sqrt(sum(jnp.sum(jnp.square(g)) for g in jax.tree.leaves(grads)))
    finite = jnp.isfinite(norm) & jnp.isfinite(loss)
    scale = jnp.where(finite, jnp.minimum(1.0, max_norm / jnp.maximum(norm, 1e-12)),
                      0.0)
    grads = jax.tree.map(lambda g: jnp.where(finite, g * scale, 0.0), grads)
    return grads, norm, finite & (norm > max_norm), finite


def actor_update(ctx: Ctx, state: SHACState, draws: WindowDraws
                 ) -> tuple[SHACState, StepRecord, ActorStats]:
    """One window and one clipped Adam step on the actor (skipped when the
    gradient is not finite); (state, the window's records, stats)."""
    (loss, (env_state, obs, rec)), grads = jax.value_and_grad(
        actor_loss, has_aux=True)(state.actor, ctx, state, draws)
    grads, norm, clipped, finite = clip_gradient(grads, loss, ctx.config.grad_clip)
    updates, opt = ctx.nets.actor_tx.update(grads, state.actor_opt, state.actor)
    actor = optax.apply_updates(state.actor, updates)
    keep = lambda new, old: jnp.where(finite, new, old)  # noqa: E731
    state = state.replace(actor=jax.tree.map(keep, actor, state.actor),
                          actor_opt=jax.tree.map(keep, opt, state.actor_opt),
                          env_state=env_state, obs=obs)
    stats = ActorStats(actor_loss=jnp.where(finite, loss, 0.0),
                       grad_norm=jnp.where(finite, norm, 0.0),
                       clipped=clipped.astype(jnp.float32),
                       nonfinite=(~finite).astype(jnp.float32))
    return state, rec, stats


def critic_fit(ctx: Ctx, state: SHACState, x: jax.Array, g: jax.Array,
               key: jax.Array) -> tuple[SHACState, jax.Array]:
    """critic_epochs shuffled passes of critic_minibatches Adam steps on the MSE
    to targets g (M,) of inputs x (M, d); then the target critic update. Returns
    the mean loss."""
    cfg, nets = ctx.config, ctx.nets
    m, mb = g.shape[0], cfg.critic_minibatches

    def fit(carry, idx):
        params, opt = carry
        loss, grads = jax.value_and_grad(lambda p: jnp.mean(
            (nets.value.apply(p, x[idx]) - g[idx]) ** 2))(params)
        updates, opt = nets.critic_tx.update(grads, opt, params)
        return (optax.apply_updates(params, updates), opt), loss

    perms = jax.vmap(lambda k: jax.random.permutation(k, m))(
        jax.random.split(key, cfg.critic_epochs))
    idx = perms.reshape(cfg.critic_epochs * mb, m // mb)
    (critic, opt), losses = jax.lax.scan(fit, (state.critic, state.critic_opt), idx)
    target = optax.incremental_update(critic, state.critic_target,
                                      1.0 - cfg.target_alpha)
    return state.replace(critic=critic, critic_opt=opt,
                         critic_target=target), losses.mean()


def _draws(ctx: Ctx, state: SHACState) -> tuple[SHACState, WindowDraws]:
    """All random numbers of one window from one split of the carried key."""
    cfg = ctx.config
    key, k_noise, k_env, k_fit = jax.random.split(state.key, 4)
    act_dim = state.scaling.act_low.shape[-1]
    env_keys = jax.random.split(k_env, cfg.window_steps).reshape(
        (cfg.horizon, cfg.num_envs) + k_env.shape)
    return state.replace(key=key), WindowDraws(
        noise=jax.random.normal(k_noise, (cfg.horizon, cfg.num_envs, act_dim)),
        env_key=env_keys, fit=k_fit)


def _episode_stats(state: SHACState, rec: StepRecord
                   ) -> tuple[SHACState, tuple[jax.Array, jax.Array]]:
    """Running unscaled returns; (episodes finished, their summed return)."""
    def body(ret, xs):
        reward, done = xs
        ret = ret + reward
        return jnp.where(done, 0.0, ret), (done.sum(), jnp.where(done, ret, 0.0).sum())

    ret, (n, total) = jax.lax.scan(body, state.episode_return,
                                   (rec.reward.astype(jnp.float32), rec.done))
    return state.replace(episode_return=ret), (n.sum().astype(jnp.float32),
                                               total.sum())


def window(ctx: Ctx, state: SHACState, _: Any
           ) -> tuple[SHACState, WindowMetrics]:
    """One SHAC iteration: the actor's window update, then the critic's fit."""
    cfg = ctx.config
    state, draws = _draws(ctx, state)
    state, rec, stats = actor_update(ctx, state, draws)
    g = td_lambda_targets(rec.r, rec.v, rec.term, rec.cut, cfg.gamma, cfg.lam)
    x = rec.x.reshape((cfg.window_steps, -1))
    state, critic_loss = critic_fit(ctx, state, x, g.reshape(-1), draws.fit)
    state, (episodes, return_sum) = _episode_stats(state, rec)
    state = state.replace(step=state.step + cfg.window_steps)
    return state, WindowMetrics(
        **stats._asdict(), episodes=episodes, return_sum=return_sum,
        critic_loss=critic_loss, value=rec.v.mean(), windows=jnp.ones(()))


def _summarise(m: WindowMetrics) -> Metrics:
    """One public metrics row from the windows' metrics (NaN where undefined)."""
    s = jax.tree.map(lambda x: x.sum(axis=0), m)
    finite = s.windows - s.nonfinite

    def ratio(a, b):
        return jnp.where(b > 0, a / jnp.maximum(b, 1), jnp.nan)

    return {
        "episodes": s.episodes, "windows": s.windows,
        "mean_return": ratio(s.return_sum, s.episodes),
        "actor_loss": ratio(s.actor_loss, finite),
        "critic_loss": s.critic_loss / s.windows,
        "value": s.value / s.windows,
        "grad_norm": ratio(s.grad_norm, finite),
        "grad_norm_max": m.grad_norm.max(axis=0),
        "clip_fraction": s.clipped / s.windows,
        "nonfinite_windows": s.nonfinite,
    }


def _prepare(config: SHACConfig, env: Env, env_params: Any):
    """(init(key), blocks(state, n)) after the checks; a block is a metrics row
    of log_interval / (num_envs x horizon) windows."""
    validate_shac_config(config, env, env_params)
    ctx = Ctx(config, env, env_params)
    per_row = config.log_interval // config.window_steps

    def block(state, _):
        state, m = jax.lax.scan(lambda s, x: window(ctx, s, x), state, None,
                                length=per_row)
        return state, _summarise(m)

    def blocks(state: SHACState, n: int):
        return jax.lax.scan(block, state, None, length=n)

    return (lambda key: init_shac_state(ctx, key)), blocks


def make_train(config: SHACConfig, env: Env, env_params: Any
               ) -> Callable[[jax.Array], tuple[SHACState, Metrics]]:
    """train(key) -> (state, metrics): the whole run as one scan; pure, jittable.

    metrics: arrays of shape (total_steps / log_interval,): episodes finished in
    training and their mean_return (unscaled), windows, actor_loss, critic_loss,
    value (mean bootstrap value), grad_norm (mean global norm of the actor
    gradient before clipping), grad_norm_max, clip_fraction (share of windows
    clipped) and nonfinite_windows (updates skipped). vmap over key, env_params
    or (calling make_train inside the mapped function) the numeric leaves.
    """
    init, blocks = _prepare(config, env, env_params)

    def train(key: jax.Array) -> tuple[SHACState, Metrics]:
        return blocks(init(key), config.total_steps // config.log_interval)

    return train


def make_train_chunks(config: SHACConfig, env: Env, env_params: Any,
                      chunk_steps: int) -> tuple[Callable, Callable, int]:
    """(init(key) -> state, run_chunk(state) -> (state, metrics), n_chunks):
    n_chunks calls of run_chunk give the state and metrics of make_train (up to
    float rounding: they are other compiled programs)."""
    validate_shac_config(config, env, env_params)
    validate_shac_chunk_steps(config, chunk_steps)
    init, blocks = _prepare(config, env, env_params)

    def run_chunk(state: SHACState) -> tuple[SHACState, Metrics]:
        return blocks(state, chunk_steps // config.log_interval)

    return init, run_chunk, config.total_steps // chunk_steps
