"""B2, the reachable bound: open-loop setpoints optimised through the simulator.

From one start (an ``EnvParams``) find the ``episode_steps`` one-second setpoint pairs
(actions in [-1, 1]^2, scaled by ``pitch_limit`` and ``roll_limit`` as in
``SoaringEnv``) that maximise R, the sum of the eq. 12 rewards (J/kg) until the first
terminated step, inclusive.

Method (the study's B2, beyond the paper):

- actions = tanh(z), z free; Adam on z, many restarts vmapped in one call;
- the gradient comes from a smooth surrogate of R: every reward is weighted by a
  survival weight, the product over the earlier steps of
  sigmoid((h - h_min) / s_h) sigmoid((V - V_min) / s_V) sigmoid((V_max - V) / s_V)
  sigmoid((alpha_max - alpha) / s_alpha), with the scales s annealed towards zero;
- a coarse phase flies the surrogate with a longer RK4 step (``coarse_step_s``), the
  best ``keep`` restarts of each start then go through a fine phase at the
  environment's own physics step, where each iterate's hard R is tracked;
- the candidates (every initialisation, every fine restart's best iterate) are
  re-scored exactly with ``SoaringEnv.step_env`` and the best is returned, so the
  result is never worse than the best initialisation.

Initialisations: constant-bank circling (35-50 deg bank, pitch 5-8 deg, both turn
directions) and open-loop "turn to the updraft centre, dash, circle" sequences with
random parameters and noise, drawn from an explicit key.

Everything is a pure function of (params, key): ``optimise_starts`` vmaps it over a
stacked batch of EnvParams (the eight evaluation starts in one compiled call) and
shards that axis over the devices when there are several.
"""

from __future__ import annotations

import dataclasses
import math
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
import optax
from flax import struct

from agents import acting
from glider_jax.aerodynamics import air_data
from glider_jax.closed_loop import hold_setpoints, zero_integral
from glider_jax.cues import CUE
from glider_jax.dynamics import air_relative_velocity
from glider_jax.env import SoaringEnv, envelope_exceeded, specific_energy, start_state
from glider_jax.env_params import EnvParams
from glider_jax.sharding import dividing_mesh, shard_batch, stack_trees

DEG = math.pi / 180.0
#: log-weight given to a step once the surrogate flight has left any sane envelope.
_DEAD_LOG_WEIGHT = -50.0


@dataclasses.dataclass(frozen=True)
class OptimiseSettings:
    """Static settings of the optimiser (hashable: a jit static argument).

    restarts: initialisations per start; keep: of those, how many (the best after
    the coarse phase) go through the fine phase. coarse_step_s: RK4 step (s) of the
    coarse surrogate; the fine phase uses the params' physics_step_s. lr_*: Adam
    step on z (actions = tanh z), cosine-decayed to a tenth. kappa_*: the scale
    multiplier of the survival sigmoids, annealed geometrically over the coarse
    phase and held at kappa_end in the fine one; the sigmoid scales at kappa = 1
    are scale_altitude (m), scale_airspeed (m/s) and scale_alpha (rad).
    """

    restarts: int = 64
    coarse_iterations: int = 100
    fine_iterations: int = 40
    keep: int = 8
    coarse_step_s: float = 0.05
    lr_coarse: float = 0.05
    lr_fine: float = 0.01
    kappa_start: float = 1.0
    kappa_end: float = 0.05
    scale_altitude: float = 5.0
    scale_airspeed: float = 1.0
    scale_alpha: float = 1.0 * DEG
    constant_inits: int = 8

    def validate(self) -> OptimiseSettings:
        if self.restarts < 1 or self.keep < 1:
            raise ValueError(f"restarts = {self.restarts} and keep = {self.keep} "
                             "must both be >= 1")
        if self.coarse_iterations < 0 or self.fine_iterations < 0:
            raise ValueError("coarse_iterations and fine_iterations must be >= 0")
        if not 0.0 < self.coarse_step_s <= 0.2:
            raise ValueError(f"coarse_step_s = {self.coarse_step_s:g} s is outside "
                             "(0, 0.2]")
        return dataclasses.replace(self, keep=min(self.keep, self.restarts))


@struct.dataclass
class Trajectory:
    """An exactly scored episode; T = episode_steps, entry 0 of the T + 1 is the start.

    pos_ned (T+1, 3) m; altitude (T+1,) m; airspeed (T+1,) m/s; alpha (T+1,) rad;
    euler (T+1, 3) rad (roll, pitch, yaw); reward (T,) J/kg, zero after the episode
    ended; counted (T,) bool, the steps R sums (up to the first terminated one).
    """

    pos_ned: jax.Array
    altitude: jax.Array
    airspeed: jax.Array
    alpha: jax.Array
    euler: jax.Array
    reward: jax.Array
    counted: jax.Array


@struct.dataclass
class OptimumResult:
    """The best episode found from one start.

    R: J/kg, exact (SoaringEnv.step_env, hard break conditions). actions (T, 2) in
    [-1, 1]; setpoints_rad (T, 2) = (pitch, roll) setpoints, rad. steps: the number
    of steps R sums. init_R: the best initialisation's exact R (J/kg); restart_R
    (keep,): the exact R of each fine restart's best iterate; init_all_R
    (restarts,): the exact R of every initialisation.
    """

    R: jax.Array
    actions: jax.Array
    setpoints_rad: jax.Array
    trajectory: Trajectory
    steps: jax.Array
    init_R: jax.Array
    restart_R: jax.Array
    init_all_R: jax.Array


# --------------------------------------------------------------------------- exact


def rollout(params: EnvParams, actions: jax.Array) -> tuple[jax.Array, Trajectory]:
    """Fly actions (T, 2) with SoaringEnv.step_env; (R in J/kg, Trajectory).

    R sums the rewards up to the first terminated step, inclusive; the trajectory
    holds the state reached there for the rest of the episode, with rewards 0.
    Flown by agents.acting.unroll with an open-loop pilot reading actions[t].
    """
    env = SoaringEnv()
    key = jax.random.PRNGKey(0)
    flight = acting.start(env, params, key, pilot_state=jnp.zeros((), jnp.int32),
                          return_dtype=actions.dtype)
    cues0 = env.cues(params, flight.env_state)

    def open_loop(t, obs, env_state, k):
        return actions[t], t + 1, {}

    _, rec = acting.unroll(env, params, open_loop, flight, key, actions.shape[0])
    info, counted = rec["info"], rec["valid"]
    reward = rec["reward"] * counted

    def first(x0, xs):
        return jnp.concatenate([jnp.asarray(x0, xs.dtype)[None], xs], axis=0)

    fl = flight.env_state.flight
    vel, alpha = info["cues_si"][:, CUE.V_a], info["cues_si"][:, CUE.alpha]
    traj = Trajectory(pos_ned=first(fl.pos_ned, info["pos_ned"]),
                      altitude=first(fl.altitude, info["altitude"]),
                      airspeed=first(cues0[CUE.V_a], vel),
                      alpha=first(cues0[CUE.alpha], alpha),
                      euler=first(fl.euler, info["euler"]), reward=reward,
                      counted=counted)
    return reward.sum(), traj


def episode_return(params: EnvParams, actions: jax.Array) -> jax.Array:
    """Exact R (J/kg) of actions (T, 2) from params' start (step_env semantics)."""
    return rollout(params, actions)[0]


# ----------------------------------------------------------------------- surrogate


def _air(params: EnvParams, flight, t):
    """(specific energy g h + V^2 / 2 in J/kg, airspeed m/s, alpha rad)."""
    ad = air_data(air_relative_velocity(params.updraft, flight, t))
    return specific_energy(params, flight.altitude, ad.airspeed), ad.airspeed, ad.alpha


def _agent_step(params: EnvParams, n_sub: int, flight, integral, t, action):
    """One agent step (agent_step_s) in n_sub RK4 steps of hold_setpoints,
    checkpointed per RK4 step (remat: the reverse pass costs about 4 forward
    passes). Returns (flight, integral, reward J/kg, altitude m, airspeed m/s,
    alpha rad)."""
    dtype = flight.pos_ned.dtype
    setpoints = action * jnp.stack([params.pitch_limit, params.roll_limit]
                                   ).astype(dtype)
    e0 = _air(params, flight, t)[0]
    flight, integral = hold_setpoints(
        params.airframe, params.updraft, flight, integral, t, setpoints,
        dt=params.agent_step_s / n_sub, substeps=n_sub, remat=True)
    e1, airspeed, alpha = _air(params, flight, t + params.agent_step_s)
    return flight, integral, e1 - e0, flight.altitude, airspeed, alpha


def _catastrophic(params: EnvParams, flight, alt, airspeed, alpha):
    """True once the surrogate flight is far outside the envelope (then frozen)."""
    finite = jnp.all(jnp.stack([jnp.all(jnp.isfinite(x)) for x in
                                jax.tree.leaves(flight)]))
    return (~finite | (alt < params.min_altitude - 50.0) | (airspeed < 3.0)
            | (airspeed > params.max_airspeed + 15.0) | (jnp.abs(alpha) > 30 * DEG))


def surrogate_start(params: EnvParams):
    """The surrogate's carry at the start: (flight, PI integral, t s, dead)."""
    f0 = start_state(params)
    return (f0, zero_integral(f0.pos_ned), jnp.zeros((), f0.pos_ned.dtype),
            jnp.zeros((), bool))


def surrogate_step(params: EnvParams, n_sub: int, safe, carry, action):
    """One surrogate agent step from ``carry`` (surrogate_start's form): the new
    carry and (reward J/kg, h m, V m/s, alpha rad, dead). A dead flight is held
    at ``safe`` (the start state, computed once by the caller; no gradient) and
    scores 0."""
    flight, integral, t, dead = carry
    safe = jax.lax.stop_gradient(safe)
    flight = jax.tree.map(lambda s, f: jnp.where(dead, s, f), safe, flight)
    flight, integral, r, alt, vel, alpha = _agent_step(
        params, n_sub, flight, integral, t, action)
    dead = dead | _catastrophic(params, flight, alt, vel, alpha)
    out = (jnp.where(dead, 0.0, r), alt, vel, alpha, dead)
    return (flight, integral, t + params.agent_step_s, dead), out


def _surrogate_rollout(params: EnvParams, actions: jax.Array, n_sub: int):
    """Fly actions (T, 2) in the surrogate; per step (reward, h, V, alpha, dead)."""
    carry = surrogate_start(params)
    return jax.lax.scan(partial(surrogate_step, params, n_sub, carry[0]), carry,
                        actions)[1]


def hard_return(params: EnvParams, reward, alt, vel, alpha, dead):
    """R (J/kg) with the break conditions: the sum up to the first terminated step."""
    term = envelope_exceeded(params, alt, vel, alpha) | dead
    before = jnp.cumsum(term) - term
    return jnp.sum(jnp.where(before == 0, reward, 0.0))


def soft_return(params, settings: OptimiseSettings, kappa, reward, alt, vel, alpha,
                dead, live=None):
    """Surrogate R (J/kg): each reward weighted by the soft survival before it;
    steps where ``live`` (bool, per step; None: all) is False neither score nor
    weigh."""
    s_h = kappa * settings.scale_altitude
    s_v = kappa * settings.scale_airspeed
    s_a = kappa * settings.scale_alpha
    ls = (jax.nn.log_sigmoid((alt - params.min_altitude) / s_h)
          + jax.nn.log_sigmoid((vel - params.min_airspeed) / s_v)
          + jax.nn.log_sigmoid((params.max_airspeed - vel) / s_v)
          + jax.nn.log_sigmoid((params.max_alpha - alpha) / s_a))
    ls = jnp.where(dead | ~jnp.isfinite(ls), _DEAD_LOG_WEIGHT, ls)
    if live is not None:
        ls, reward = jnp.where(live, ls, 0.0), jnp.where(live, reward, 0.0)
    log_w = jnp.cumsum(ls) - ls
    return jnp.sum(jnp.exp(log_w) * reward)


def surrogate_returns(params: EnvParams, z: jax.Array, kappa, n_sub: int,
                      settings: OptimiseSettings = OptimiseSettings()):
    """(soft R, hard R) in J/kg of actions tanh(z), z (T, 2), flown with n_sub RK4
    steps per agent step; soft R is what the optimiser climbs."""
    outs = _surrogate_rollout(params, jnp.tanh(z), n_sub)
    return (soft_return(params, settings, kappa, *outs),
            hard_return(params, *outs))


# -------------------------------------------------------------- initialisations


def _updraft_centre(params: EnvParams):
    """(x_c, y_c) of the updraft in m, or the origin for a field without one."""
    field = params.updraft
    return getattr(field, "x_c", 0.0), getattr(field, "y_c", 0.0)


def dash_and_circle_actions(params: EnvParams, u: jax.Array) -> jax.Array:
    """An open-loop init (T, 2): turn to the updraft centre, dash to it, circle.

    u (7,) in [0, 1]^7 picks the turn bank (25-45 deg), the dash pitch (0-6 deg), the
    circling bank (35-50 deg) and pitch (5-9 deg), the circling direction (u[4] <
    0.5: right) and scales the estimated turn and dash durations (0.7-1.3). The
    durations assume a 10 m/s turn and dash; the optimiser refines the rest.
    """
    xc, yc = _updraft_centre(params)
    dx, dy = xc - params.start_x, yc - params.start_y
    dist = jnp.sqrt(dx * dx + dy * dy)
    turn = jnp.arctan2(dy, dx) - params.start_heading
    turn = jnp.arctan2(jnp.sin(turn), jnp.cos(turn))
    bank_t = (25 + 20 * u[0]) * DEG
    pitch_d = (6 * u[1]) * DEG
    bank_c = (35 + 15 * u[2]) * DEG
    pitch_c = (5 + 4 * u[3]) * DEG
    direction = jnp.where(u[4] < 0.5, 1.0, -1.0)
    speed = 10.0  # m/s
    rate = params.airframe.gravity * jnp.tan(bank_t) / speed
    t_turn = (0.7 + 0.6 * u[5]) * jnp.abs(turn) / rate + 1.0
    t_dash = (0.7 + 0.6 * u[6]) * jnp.maximum(dist - 10.0, 0.0) / speed
    t_turn = jnp.where(dist > 10.0, t_turn, 0.0)
    t = jnp.arange(params.episode_steps) * params.agent_step_s
    roll = jnp.where(t < t_turn, jnp.sign(turn) * bank_t,
                     jnp.where(t < t_turn + t_dash, 0.0, direction * bank_c))
    pitch = jnp.where(t < t_turn, pitch_c,
                      jnp.where(t < t_turn + t_dash, pitch_d, pitch_c))
    action = jnp.stack([pitch / params.pitch_limit, roll / params.roll_limit], -1)
    return jnp.clip(action, -1.0, 1.0)


def constant_circling_actions(params: EnvParams, n: int) -> jax.Array:
    """n constant setpoint sequences (n, T, 2): (pitch, +-bank) from a fixed list,
    (8, +-42), (6, +-35), (5, +-50), (7, +-45) deg, both directions alternating."""
    table = np.array([[8, 42], [8, -42], [6, 35], [6, -35], [5, 50], [5, -50],
                      [7, 45], [7, -45]], float) * DEG
    rows = jnp.asarray(table[np.arange(n) % len(table)])
    limits = jnp.stack([params.pitch_limit, params.roll_limit])
    actions = jnp.clip(rows / limits, -1.0, 1.0)
    return jnp.broadcast_to(actions[:, None, :], (n, params.episode_steps, 2))


def initial_actions(params: EnvParams, key: jax.Array,
                    settings: OptimiseSettings = OptimiseSettings()) -> jax.Array:
    """settings.restarts action sequences (restarts, T, 2) in [-1, 1].

    The first min(constant_inits, restarts) are constant circling; the rest are
    dash_and_circle_actions with random parameters (alternating turn directions),
    half of them with noise on z.
    """
    n_const = min(settings.constant_inits, settings.restarts)
    n_pilot = settings.restarts - n_const
    const = constant_circling_actions(params, n_const)
    if n_pilot == 0:
        return const
    k_u, k_noise, k_scale = jax.random.split(key, 3)
    u = jax.random.uniform(k_u, (n_pilot, 7))
    u = u.at[:, 4].set(jnp.where(jnp.arange(n_pilot) % 2 == 0, 0.25, 0.75))
    pilots = jax.vmap(lambda ui: dash_and_circle_actions(params, ui))(u)
    scale = jax.random.uniform(k_scale, (n_pilot, 1, 1), maxval=0.6)
    scale = jnp.where(jnp.arange(n_pilot)[:, None, None] % 4 >= 2, scale, 0.0)
    noise = scale * jax.random.normal(k_noise, pilots.shape)
    pilots = jnp.tanh(to_free(pilots) + noise)
    return jnp.concatenate([const, pilots.astype(const.dtype)], axis=0)


# ---------------------------------------------------------------------- optimiser


def to_free(actions):
    """z with tanh(z) = actions, actions clipped into (-1, 1)."""
    return jnp.arctanh(jnp.clip(actions, -0.995, 0.995))


def _coarse_substeps(params: EnvParams, settings: OptimiseSettings) -> int:
    return max(1, int(round(params.agent_step_s / settings.coarse_step_s)))


def _ascend(params, settings, z, n_sub, iterations, lr, kappas):
    """Adam ascent on the soft R of every row of z (n, T, 2); tracks each row's
    best iterate by hard R. Returns (best z, best hard R (n,), last z)."""
    if iterations == 0:
        hard = jax.vmap(lambda zz: surrogate_returns(params, zz, 1.0, n_sub,
                                                     settings)[1])(z)
        return z, hard, z
    opt = optax.adam(optax.cosine_decay_schedule(lr, iterations, alpha=0.1))

    def loss(zz, kappa):
        soft, hard = jax.vmap(lambda zi: surrogate_returns(params, zi, kappa, n_sub,
                                                           settings))(zz)
        return -jnp.sum(soft), hard

    def body(carry, kappa):
        z, state, best_z, best_r = carry
        (_, hard), grad = jax.value_and_grad(loss, has_aux=True)(z, kappa)
        ok = jnp.all(jnp.isfinite(grad), axis=(1, 2), keepdims=True)
        grad = jnp.where(ok, grad, 0.0)
        better = hard > best_r
        best_z = jnp.where(better[:, None, None], z, best_z)
        best_r = jnp.where(better, hard, best_r)
        updates, state = opt.update(grad, state, z)
        return (optax.apply_updates(z, updates), state, best_z, best_r), None

    best_r = jnp.full(z.shape[:1], -jnp.inf, z.dtype)
    carry = (z, opt.init(z), z, best_r)
    (z, _, best_z, best_r), _ = jax.lax.scan(body, carry, kappas)
    return best_z, best_r, z


def _kappas(settings: OptimiseSettings, n: int, dtype):
    """The annealed sigmoid-scale multipliers of the coarse phase, (n,)."""
    frac = jnp.linspace(0.0, 1.0, max(n, 1), dtype=dtype)[:n]
    return settings.kappa_start * (settings.kappa_end / settings.kappa_start) ** frac


def _initial_set(params, key, settings, init_actions):
    """The initialisations (restarts, T, 2): init_actions (m, T, 2) first, if given,
    then restarts - m generated ones (at least as many as given in all)."""
    if init_actions is None:
        return initial_actions(params, key, settings)
    given = jnp.clip(jnp.asarray(init_actions, jnp.result_type(float)), -1.0, 1.0)
    extra = settings.restarts - given.shape[0]
    if extra <= 0:
        return given
    more = initial_actions(params, key, dataclasses.replace(settings, restarts=extra))
    return jnp.concatenate([given, more.astype(given.dtype)], axis=0)


def _optimise_core(params: EnvParams, key, init_actions, settings: OptimiseSettings):
    """The whole optimisation from one start: pure, jittable, vmappable over params."""
    init = _initial_set(params, key, settings, init_actions)
    coarse_z, coarse_r, _ = _ascend(
        params, settings, to_free(init), _coarse_substeps(params, settings),
        settings.coarse_iterations, settings.lr_coarse,
        _kappas(settings, settings.coarse_iterations, init.dtype))
    keep = min(settings.keep, init.shape[0])
    chosen = jax.lax.top_k(jnp.where(jnp.isfinite(coarse_r), coarse_r, -1e30),
                           keep)[1]
    fine_kappas = jnp.full((settings.fine_iterations,), settings.kappa_end,
                           init.dtype)
    best_z, _, last_z = _ascend(params, settings, coarse_z[chosen], params.substeps,
                                settings.fine_iterations, settings.lr_fine,
                                fine_kappas)
    # Every initialisation and each fine restart's best and last iterate, scored
    # exactly in one vmapped rollout.
    every = jnp.concatenate([init, jnp.tanh(best_z), jnp.tanh(last_z)], axis=0)
    every_r, every_traj = jax.vmap(lambda a: rollout(params, a))(every)
    every_r = jnp.where(jnp.isfinite(every_r), every_r, -jnp.inf)
    n = init.shape[0]
    best = jnp.argmax(every_r)
    actions = every[best]
    limits = jnp.stack([params.pitch_limit, params.roll_limit]).astype(actions.dtype)
    traj = jax.tree.map(lambda x: x[best], every_traj)
    return OptimumResult(
        R=every_r[best], actions=actions, setpoints_rad=actions * limits,
        trajectory=traj, steps=jnp.sum(traj.counted), init_R=jnp.max(every_r[:n]),
        restart_R=jnp.maximum(every_r[n:n + keep], every_r[n + keep:]),
        init_all_R=every_r[:n])


def make_settings(restarts: int = 64, iterations: int | None = None,
                  fine_iterations: int | None = None,
                  settings: OptimiseSettings | None = None, **overrides
                  ) -> OptimiseSettings:
    """OptimiseSettings from the defaults (or ``settings``) and these overrides,
    validated. iterations sets the coarse phase, fine_iterations the fine one."""
    base = OptimiseSettings() if settings is None else settings
    if iterations is not None:
        overrides["coarse_iterations"] = iterations
    if fine_iterations is not None:
        overrides["fine_iterations"] = fine_iterations
    return dataclasses.replace(base, restarts=restarts, **overrides).validate()


@partial(jax.jit, static_argnames="settings")
def _optimise_jit(params, key, init_actions, settings):
    return _optimise_core(params, key, init_actions, settings)


@partial(jax.jit, static_argnames=("settings", "init_per_start"))
def _optimise_many_jit(params, keys, init_actions, settings, init_per_start=False):
    init_axis = 0 if init_per_start else None
    return jax.vmap(_optimise_core, in_axes=(0, 0, init_axis, None))(
        params, keys, init_actions, settings)


def optimise_episode(params: EnvParams, key: jax.Array, *, restarts: int = 64,
                     iterations: int | None = None,
                     fine_iterations: int | None = None,
                     init_actions: jax.Array | None = None,
                     settings: OptimiseSettings | None = None,
                     **overrides) -> OptimumResult:
    """The best episode from one start: see the module docstring.

    key: the explicit key of the random restarts. iterations: Adam steps of the
    coarse phase (default 100), fine_iterations those of the fine one (default 40).
    init_actions (m, T, 2) in [-1, 1]: sequences to start from as well (the result
    is never worse than any of them). Further OptimiseSettings fields as keywords.
    """
    settings = make_settings(restarts, iterations, fine_iterations, settings,
                             **overrides)
    return _optimise_jit(params.validate(), key, init_actions, settings)


def optimise_starts(params_list, key: jax.Array, *, restarts: int = 64,
                    iterations: int | None = None,
                    fine_iterations: int | None = None,
                    init_actions: jax.Array | None = None,
                    settings: OptimiseSettings | None = None,
                    **overrides) -> OptimumResult:
    """optimise_episode for several starts (a list of EnvParams) in one compiled call.

    Each start draws its restarts from its own fold of key. init_actions: (m, T, 2)
    shared by every start, or (n, m, T, 2), start i's own m sequences (a warm
    start from flights flown there). Returns an OptimumResult whose leaves have a
    leading axis over the starts. With several devices (e.g.
    XLA_FLAGS=--xla_force_host_platform_device_count=2 on a CPU), the starts are
    sharded over them.
    """
    settings = make_settings(restarts, iterations, fine_iterations, settings,
                             **overrides)
    n = len(params_list)
    per_start = init_actions is not None and np.ndim(init_actions) == 4
    if per_start and np.shape(init_actions)[0] != n:
        raise ValueError(f"init_actions has shape {np.shape(init_actions)}: allowed: "
                         f"(m, T, 2) or ({n}, m, T, 2), one set per start")
    keys = jax.random.split(key, n)
    stacked = stack_trees([p.validate() for p in params_list])
    mesh = dividing_mesh(n)
    stacked, keys = shard_batch((stacked, keys), mesh)
    if per_start:
        init_actions = shard_batch(jnp.asarray(init_actions), mesh)
    return _optimise_many_jit(stacked, keys, init_actions, settings,
                              init_per_start=per_start)
