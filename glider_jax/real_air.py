"""Real air for training: a mixture that keeps the paper's air, and a curriculum.

``RealAirEnv`` wraps an env with SoaringEnv's contract (SoaringEnv, or CueMemory of
it, so the actor's memory sees the drawn air) and draws each episode's air and cue
noise at its reset (``draw_real_air``), as glider_jax.varied_air does, from a
mixture (``RealAirDistribution``, every number a choice named in its comments):

- with probability ``p_paper`` the paper's air exactly (eq. 5: one Gaussian, w0
  8 m/s, spread 2500 m^2 at the origin; no wind, gust or noise), of which a share
  ``p_paper_turbulence`` (0 by default) carries the turbulence below;
- else, with probability ``p_allen``, one Allen (2006) thermal (glider_jax.allen)
  near the origin, w* and the start height uniform in their ranges;
- else 1 to ``max_thermals`` thermals, Gedeon's profile with probability
  ``p_gedeon`` (else the paper's Gaussian), the first near the origin and the
  others ``others_distance`` from it, strengths and radii uniform;

and on every non-paper draw, each with its own probability, a horizontal wind
(uniform, or growing with height by a power law of drawn exponent) in which the
thermals drift as bubbles or lean as plumes, von Karman turbulence
(glider_jax.turbulence, carried by the wind of 100 m, ``turbulence_modes`` modes;
0 to ``max_turbulence`` times MIL-F-8785C's moderate sigma_w at 100 m) and white
cue noise (0 to ``max_noise`` times TYPICAL_CUE_NOISE).

Curriculum: a difficulty d in [0, 1] scales every departure from the paper's air
(strength and radius from 8 m/s and 50 m, the centre offset, the wind, gust and
noise factors; Allen's start above 100 m). d rises linearly from
``min_difficulty`` to 1 over the first ``ramp_steps`` env steps the env has taken
(a counter in the state that survives the auto-reset; ``ramp_steps`` 0: d = 1
throughout). The trainer needs no change: one env per agent, so the counter is
the agent's step count.

The critic may see more of the drawn air (``critic_air``, names of
``AIR_EXTRAS``): the nearest thermal's centre ahead / right of the glider, its
strength and radius, the gust at the glider, the wind ahead / right, and the
fraction of the episode left. The actor's observation is the inner env's.

Observation scaling (``obs_bounds``): "paper" keeps the paper's air's bounds (the
scaling of paper-air agents), "widest" bounds every draw (as varied_air does).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
from flax import struct

from glider_jax.air_wrapper import AirWrapper
from glider_jax.allen import AllenUpdraft, allen_scales
from glider_jax.env import Box, auto_reset_step
from glider_jax.env_params import EnvParams
from glider_jax.shear import power_factor
from glider_jax.thermals import GAUSSIAN_MAX_SLOPE, GEDEON_MAX_SLOPE, ThermalField
from glider_jax.turbulence import von_karman_turbulence
from glider_jax.varied_air import TYPICAL_CUE_NOISE, WIDEST_GUST_MARGIN, _scaled

#: The kinds of air a draw may be (RealAirState.kind, DrawnRealAir.kind).
KINDS = ("paper", "gaussian", "gedeon", "allen")
PAPER_W0, PAPER_RADIUS, PAPER_ALTITUDE = 8.0, 50.0, 100.0


@dataclasses.dataclass(frozen=True)
class RealAirDistribution:
    """What ``draw_real_air`` draws from (SI units; static, hashable)."""

    p_paper: float = 0.4  # the paper's air exactly
    p_allen: float = 0.25  # of the rest: one Allen thermal
    p_gedeon: float = 0.5  # of the other thermals: Gedeon's profile
    max_thermals: int = 2
    w0: tuple[float, float] = (5.0, 10.0)  # m/s, uniform (d = 1)
    radius: tuple[float, float] = (40.0, 65.0)  # m, uniform (d = 1)
    centre_offset: float = 25.0  # m, the first centre uniform in a disc (d = 1)
    others_distance: tuple[float, float] = (100.0, 200.0)  # m from the first
    allen_w_star: tuple[float, float] = (1.5, 3.0)  # m/s, uniform
    allen_z_i: float = 1496.5  # m, Allen's mixing-layer depth (S5's)
    allen_altitude: tuple[float, float] = (100.0, 300.0)  # m, start (d = 1)
    p_wind: float = 0.5
    max_wind: float = 4.0  # m/s at 100 m, uniform speed, uniform direction
    #: of the windy draws: the wind grows with height by the power law, its
    #: Hellmann exponent uniform in shear_exponent (0.05: unstable air over the
    #: sea, 0.4: stable air over rough land; 1/7, neutral air over open land,
    #: inside), else it is uniform
    p_shear: float = 0.5
    shear_exponent: tuple[float, float] = (0.05, 0.4)
    #: of the windy draws: the thermals rise from fixed sources and lean
    #: downwind (plumes; the air drifts through them), else they drift with
    #: the wind of 100 m (bubbles)
    p_plume: float = 0.5
    p_turbulence: float = 0.5
    #: the share of the paper's-air draws that carry turbulence as the others do
    p_paper_turbulence: float = 0.0
    max_turbulence: float = 1.0  # times MIL-F-8785C's moderate sigma_w at 100 m
    p_noise: float = 0.5
    max_noise: float = 2.0  # times TYPICAL_CUE_NOISE
    turbulence_modes: int = 16
    ramp_steps: int = 0  # env steps over which d rises to 1 (0: d = 1)
    min_difficulty: float = 0.0

    def __post_init__(self):
        for name in ("p_paper", "p_allen", "p_gedeon", "p_wind", "p_shear",
                     "p_plume", "p_turbulence", "p_paper_turbulence", "p_noise",
                     "min_difficulty"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"RealAirDistribution.{name} = {v!r} is out of "
                                 "range; allowed: 0 to 1")
        if self.max_thermals < 1 or self.turbulence_modes < 1 or self.ramp_steps < 0:
            raise ValueError("RealAirDistribution: max_thermals and "
                             "turbulence_modes must be >= 1, ramp_steps >= 0")
        for name in ("w0", "radius", "others_distance", "allen_w_star",
                     "allen_altitude", "shear_exponent"):
            lo, hi = getattr(self, name)
            if not 0.0 < lo <= hi:
                raise ValueError(f"RealAirDistribution.{name} = {(lo, hi)!r}: "
                                 "allowed: 0 < low <= high")

    def difficulty(self, steps: jax.Array) -> jax.Array:
        """d at the env's step count ``steps``."""
        if self.ramp_steps == 0:
            return jnp.ones((), jnp.float32)
        frac = jnp.asarray(steps, jnp.float32) / self.ramp_steps
        return jnp.clip(self.min_difficulty + (1.0 - self.min_difficulty) * frac,
                        0.0, 1.0)


@struct.dataclass
class DrawnRealAir:
    """One episode's air: Gaussian and Gedeon thermal fields and an Allen
    thermal, weighted by a one-hot ``weights`` (3,) (gaussian, gedeon, allen),
    plus a frozen von Karman gust; the wind (north, east) m/s carries all."""

    gaussian: ThermalField
    gedeon_field: ThermalField
    allen: AllenUpdraft
    weights: jax.Array
    gust: object
    wind: jax.Array

    def wind_ned(self, pos_ned: jax.Array, t: jax.Array) -> jax.Array:
        dtype = pos_ned.dtype
        w = jnp.asarray(self.weights, dtype)
        t = jnp.asarray(t, dtype)
        wind = jnp.asarray(self.wind, dtype)
        shift = jnp.stack([wind[0] * t, wind[1] * t, jnp.zeros((), dtype)])
        allen = self.allen.wind_ned(pos_ned - shift, t)  # a bubble at 100 m
        grow = power_factor(-pos_ned[..., 2], self.gaussian.shear_exponent)
        allen = allen + jnp.stack([wind[0] * grow, wind[1] * grow,
                                   jnp.zeros_like(grow)], axis=-1).astype(dtype)
        return (w[0] * self.gaussian.wind_ned(pos_ned, t)
                + w[1] * self.gedeon_field.wind_ned(pos_ned, t)
                + w[2] * allen + self.gust.gust_ned(pos_ned, t))

    def updraft_bounds(self):
        """The strongest thermal's peak and slope widened by the gust's."""
        w0 = jnp.abs(jnp.asarray(self.gaussian.w0))
        radius = jnp.asarray(self.gaussian.radius)
        slope = jnp.maximum(GAUSSIAN_MAX_SLOPE, GEDEON_MAX_SLOPE)
        gust_w, gust_grad = self.gust.updraft_bounds()
        return jnp.max(w0) + gust_w, jnp.max(w0 * slope / radius) + gust_grad


@struct.dataclass
class AirDraw:
    """The drawn air, its cue noise std (12,), start altitude (m), and a record
    of the draw: kind index into KINDS, thermals, wind speed (m/s), turbulence
    and noise factors, and the difficulty it was drawn at."""

    air: DrawnRealAir
    noise_std: jax.Array
    start_altitude: jax.Array
    kind: jax.Array
    n_thermals: jax.Array
    wind_speed: jax.Array
    turbulence: jax.Array
    noise: jax.Array
    difficulty: jax.Array

    def record(self) -> jax.Array:
        """(9,) float: RECORD_FIELDS (info["air"] of every step)."""
        air = self.air.gaussian
        return jnp.stack([jnp.asarray(x, jnp.float32) for x in (
            self.kind, self.n_thermals, self.wind_speed, self.turbulence,
            self.noise, self.difficulty, self.start_altitude, air.shear_exponent,
            air.plume)])


#: AirDraw.record's entries: the kind index into KINDS, the thermals, the wind
#: at 100 m (m/s), the turbulence and noise factors, the difficulty, the start
#: altitude (m), the wind's Hellmann exponent (0: uniform) and the plume flag.
RECORD_FIELDS = ("kind", "n_thermals", "wind_speed", "turbulence", "noise",
                 "difficulty", "start_altitude", "shear_exponent", "plume")


def _lerp(base, value, d):
    return base + d * (value - base)


def _shear_and_plume(dist: RealAirDistribution, key: jax.Array, d: jax.Array,
                     windy: jax.Array) -> tuple[jax.Array, jax.Array]:
    """The wind's Hellmann exponent (d x a uniform draw; 0 for a uniform wind)
    and the plume flag (1.: the thermals lean) of a draw with wind ``windy``;
    from a key of their own, so the other draws do not move."""
    k = jax.random.split(key, 3)
    sheared = windy & (jax.random.uniform(k[0], ()) < dist.p_shear)
    exponent = jnp.where(sheared, d * jax.random.uniform(
        k[1], (), minval=dist.shear_exponent[0], maxval=dist.shear_exponent[1]),
        0.0)
    plume = windy & (jax.random.uniform(k[2], ()) < dist.p_plume)
    return exponent, plume.astype(jnp.float32)


def draw_real_air(dist: RealAirDistribution, key: jax.Array,
                  difficulty: jax.Array | float = 1.0) -> AirDraw:
    """One episode's air from ``key`` at difficulty ``difficulty``."""
    d = jnp.asarray(difficulty, jnp.float32)
    ks = jax.random.split(key, 16)
    u_kind = jax.random.uniform(ks[0], ())
    is_paper = u_kind < dist.p_paper
    is_allen = (~is_paper) & (jax.random.uniform(ks[1], ()) < dist.p_allen)
    is_gedeon = (~is_paper) & (~is_allen) & (
        jax.random.uniform(ks[2], ()) < dist.p_gedeon)
    is_gauss = ~(is_paper | is_allen | is_gedeon)
    kind = jnp.where(is_paper, 0, jnp.where(is_gauss, 1, jnp.where(is_gedeon, 2, 3)))

    n = dist.max_thermals
    count = jnp.where(is_paper | is_allen, 1,
                      jax.random.randint(ks[3], (), 1, n + 1))
    # the first centre uniform in a disc of radius d x centre_offset
    r0 = d * dist.centre_offset * jnp.sqrt(jax.random.uniform(ks[4], ()))
    a0 = jax.random.uniform(ks[5], (), maxval=2.0 * jnp.pi)
    r0 = jnp.where(is_paper, 0.0, r0)
    x0, y0 = r0 * jnp.cos(a0), r0 * jnp.sin(a0)
    angle = jax.random.uniform(ks[6], (n,), maxval=2.0 * jnp.pi)
    dist_o = jax.random.uniform(ks[7], (n,), minval=dist.others_distance[0],
                                maxval=dist.others_distance[1])
    x_c = (x0 + dist_o * jnp.cos(angle)).at[0].set(x0)
    y_c = (y0 + dist_o * jnp.sin(angle)).at[0].set(y0)
    w0 = _lerp(PAPER_W0, jax.random.uniform(ks[8], (n,), minval=dist.w0[0],
                                           maxval=dist.w0[1]), d)
    radius = _lerp(PAPER_RADIUS, jax.random.uniform(
        ks[9], (n,), minval=dist.radius[0], maxval=dist.radius[1]), d)
    w0 = jnp.where(is_paper, PAPER_W0, w0)
    radius = jnp.where(is_paper, PAPER_RADIUS, radius)
    w0 = jnp.where(jnp.arange(n) < count, w0, 0.0)

    def flag(k, p):
        return (~is_paper) & (jax.random.uniform(k, ()) < p)

    k_w = jax.random.split(ks[10], 2)
    speed = jnp.where(flag(k_w[0], dist.p_wind), d * jax.random.uniform(
        k_w[1], (), maxval=dist.max_wind), 0.0)
    heading = jax.random.uniform(ks[11], (), maxval=2.0 * jnp.pi)
    north, east = speed * jnp.cos(heading), speed * jnp.sin(heading)
    exponent, plume = _shear_and_plume(dist, jax.random.fold_in(key, 16), d,
                                       speed > 0.0)
    th = {"x_c": x_c, "y_c": y_c, "w0": w0, "radius": radius, "north": north,
          "east": east, "shear_exponent": exponent, "plume": plume,
          "drift": "blend"}
    gaussian = ThermalField(**th, profile="gaussian")
    gedeon = ThermalField(**th, profile="gedeon")

    k_a = jax.random.split(ks[12], 2)
    w_star = jax.random.uniform(k_a[0], (), minval=dist.allen_w_star[0],
                                maxval=dist.allen_w_star[1])
    allen = AllenUpdraft(w_star=w_star, z_i=jnp.asarray(dist.allen_z_i, jnp.float32),
                         x_c=x0, y_c=y0)
    altitude = _lerp(PAPER_ALTITUDE, jax.random.uniform(
        k_a[1], (), minval=dist.allen_altitude[0], maxval=dist.allen_altitude[1]), d)
    altitude = jnp.where(is_allen, altitude, PAPER_ALTITUDE)

    k_t = jax.random.split(ks[13], 3)
    p_turbulent = jnp.where(is_paper, dist.p_paper_turbulence, dist.p_turbulence)
    turbulent = jax.random.uniform(k_t[0], ()) < p_turbulent
    turb = jnp.where(turbulent, d * jax.random.uniform(
        k_t[1], (), maxval=dist.max_turbulence), 0.0)
    gust = von_karman_turbulence(k_t[2], None, "moderate",
                                 n_modes=dist.turbulence_modes,
                                 advection_ned=(north, east, 0.0))
    gust = _scaled(gust, turb)
    k_n = jax.random.split(ks[14], 2)
    noise = jnp.where(flag(k_n[0], dist.p_noise), d * jax.random.uniform(
        k_n[1], (), maxval=dist.max_noise), 0.0)
    weights = jnp.stack([is_gauss | is_paper, is_gedeon, is_allen]).astype(
        jnp.float32)
    air = DrawnRealAir(gaussian, gedeon, allen, weights, gust,
                       jnp.stack([north, east]))
    return AirDraw(air=air, noise_std=noise * jnp.asarray(TYPICAL_CUE_NOISE,
                                                           jnp.float32),
                   start_altitude=altitude, kind=kind, n_thermals=count,
                   wind_speed=speed, turbulence=turb, noise=noise, difficulty=d)


@struct.dataclass
class _Bounds:
    """A stand-in field for cue_bounds: (w_max, grad_max)."""

    w_max: jax.Array
    grad_max: jax.Array

    def updraft_bounds(self):
        return self.w_max, self.grad_max

    def wind_ned(self, pos_ned, t):  # never flown
        return jnp.zeros_like(pos_ned)


def widest_bounds(dist: RealAirDistribution) -> _Bounds:
    """Bounds of every draw: the strongest, narrowest thermal (Gedeon's slope)
    and the strongest gust (varied_air.widest_air's rule)."""
    gust = von_karman_turbulence(jax.random.PRNGKey(0), None, "moderate",
                                 n_modes=dist.turbulence_modes)
    gust = _scaled(gust, WIDEST_GUST_MARGIN * dist.max_turbulence)
    g_w, g_grad = gust.updraft_bounds()
    w0 = max(dist.w0[1], PAPER_W0)
    radius = min(dist.radius[0], PAPER_RADIUS)
    slope = max(GAUSSIAN_MAX_SLOPE, GEDEON_MAX_SLOPE)
    return _Bounds(jnp.asarray(w0) + g_w, jnp.asarray(w0 * slope / radius) + g_grad)


@struct.dataclass
class RealAirState:
    """The inner env's state, the episode's draw and the env's step count."""

    env: object
    draw: AirDraw
    count: jax.Array


def _flight(state):
    """The FlightState inside an inner state (SoaringEnv's or CueMemory's)."""
    s = state
    while not hasattr(s, "flight"):
        s = s.env
    return s


def _nearest_thermal(draw: AirDraw, pos: jax.Array, t: jax.Array):
    """(dx, dy, w0, radius) of the drawn air's nearest active thermal at ``pos``."""
    air = draw.air
    is_allen = air.weights[2] > 0.5
    xc, yc = air.gaussian.centres(-pos[2], t)
    active = jnp.asarray(air.gaussian.w0) > 0.0
    dx, dy = xc - pos[0], yc - pos[1]
    dist2 = jnp.where(active, dx * dx + dy * dy, jnp.inf)
    i = jnp.argmin(dist2)
    s = allen_scales(air.allen.w_star, air.allen.z_i, jnp.maximum(-pos[2], 1.0))
    w0 = jnp.where(is_allen, s["w_peak"], jnp.asarray(air.gaussian.w0)[i])
    radius = jnp.where(is_allen, s["r2"], jnp.asarray(air.gaussian.radius)[i])
    return dx[i], dy[i], w0, radius


#: What the critic may see of the drawn air beyond the inner env's critic
#: observation: name -> (size, bound). centre: the nearest thermal's centre
#: ahead / right of the glider (m, clipped to +-bound); strength (m/s) and radius
#: (m) of that thermal (Allen's w_peak and r2 at the glider's height); gust: the
#: turbulence at the glider (NED, m/s); wind: ahead / right (m/s); time_left:
#: the fraction of the episode still to fly.
AIR_EXTRAS: dict[str, tuple[int, float]] = {
    "centre": (2, 300.0), "strength": (1, 12.0), "radius": (1, 150.0),
    "gust": (3, 6.0), "wind": (2, 6.0), "time_left": (1, 1.0),
}


def _air_extras(names, params: EnvParams, state: RealAirState) -> jax.Array:
    f = _flight(state.env)
    flight, step = f.flight, f.step
    t = jnp.asarray(step * params.agent_step_s, flight.pos_ned.dtype)
    c, s = jnp.cos(flight.euler[2]), jnp.sin(flight.euler[2])

    def ahead_right(north, east):
        return jnp.stack([c * north + s * east, c * east - s * north])

    dx, dy, w0, radius = _nearest_thermal(state.draw, flight.pos_ned, t)
    parts = {
        "centre": jnp.clip(ahead_right(dx, dy), -300.0, 300.0),
        "strength": w0[None], "radius": radius[None],
        "gust": state.draw.air.gust.gust_ned(flight.pos_ned, t),
        "wind": ahead_right(*(state.draw.air.wind * power_factor(
            -flight.pos_ned[2], state.draw.air.gaussian.shear_exponent))),
        "time_left": ((params.episode_steps - step) / params.episode_steps)[None],
    }
    return jnp.concatenate([jnp.asarray(parts[n], jnp.float32).reshape(-1)
                            for n in AIR_EXTRAS if n in names])


class RealAirEnv(AirWrapper):
    """``inner`` (SoaringEnv's contract) in air drawn per episode from ``dist``
    (module docstring); gymnax 1.x keys, a privileged critic observation and raw
    ``step_env``; info["air"] holds the draw's record (AirDraw.record)."""

    def __init__(self, inner, distribution: RealAirDistribution = RealAirDistribution(),
                 critic_air: tuple[str, ...] = (), obs_bounds: str = "paper"):
        unknown = [n for n in critic_air if n not in AIR_EXTRAS]
        if unknown or isinstance(critic_air, str):
            raise ValueError(f"RealAirEnv critic_air = {critic_air!r} is invalid; "
                             f"allowed: a tuple of names from {', '.join(AIR_EXTRAS)}")
        if obs_bounds not in ("paper", "widest"):
            raise ValueError(f"RealAirEnv obs_bounds = {obs_bounds!r}; allowed: "
                             "paper, widest")
        self.inner = inner
        self.distribution = distribution
        self.critic_air = tuple(n for n in AIR_EXTRAS if n in critic_air)
        self.obs_bounds = obs_bounds

    def _key(self):
        return (type(self), self.inner, self.distribution, self.critic_air,
                self.obs_bounds)

    def _bounds_params(self, params: EnvParams) -> EnvParams:
        if self.obs_bounds == "paper":
            return params
        return params.replace(updraft=widest_bounds(self.distribution))

    def critic_observation_space(self, params: EnvParams):
        box = super().critic_observation_space(params)
        if not self.critic_air:
            return box
        lows, highs = [box.low], [box.high]
        for name in self.critic_air:
            size, bound = AIR_EXTRAS[name]
            lo = 0.0 if name in ("strength", "radius", "time_left") else -bound
            lows.append(jnp.full((size,), lo, box.low.dtype))
            highs.append(jnp.full((size,), bound, box.low.dtype))
        low, high = jnp.concatenate(lows), jnp.concatenate(highs)
        return Box(low=low, high=high, shape=low.shape, dtype=low.dtype)

    @staticmethod
    def _with_draw(params: EnvParams, draw: AirDraw) -> EnvParams:
        return params.replace(updraft=draw.air, cue_noise_std=draw.noise_std,
                              start_altitude=draw.start_altitude)

    def _episode(self, params: EnvParams, state: RealAirState) -> EnvParams:
        return self._with_draw(params, state.draw)

    def critic_observation(self, params: EnvParams | None, state: RealAirState):
        params = self.default_params if params is None else params
        critic = super().critic_observation(params, state)
        if not self.critic_air:
            return critic
        extras = _air_extras(self.critic_air, params, state)
        return jnp.concatenate([critic, extras.astype(critic.dtype)])

    def _reset_at(self, key, params: EnvParams, count):
        d = self.distribution.difficulty(count)
        draw = draw_real_air(self.distribution, jax.random.fold_in(key, 2), d)
        obs, env_state = self.inner.reset(key, self._with_draw(params, draw))
        return obs, RealAirState(env=env_state, draw=draw,
                                 count=jnp.asarray(count, jnp.int32))

    def reset(self, key: jax.Array, params: EnvParams | None = None):
        """The air from fold_in(key, 2) at the difficulty of step count 0, then
        the inner reset from ``key``."""
        params = self.default_params if params is None else params
        return self._reset_at(key, params, 0)

    def step_env(self, key, state: RealAirState, action, params=None):
        """One step in the episode's air, without auto-reset; the step count
        goes on and info["air"] records the draw."""
        obs, state_out, reward, terminated, truncated, info = super().step_env(
            key, state, action, params)
        info = dict(info, air=state.draw.record())
        return (obs, state_out.replace(count=state.count + 1), reward, terminated,
                truncated, info)

    def step(self, key, state: RealAirState, action, params=None):
        """One step; at the episode's end a reset into new air, drawn at the
        difficulty of the env's step count (the count carries over)."""
        params = self.default_params if params is None else params
        return auto_reset_step(
            self, key, state, action, params,
            reset=lambda k, reached: self._reset_at(k, params, reached.count))


__all__ = ["AIR_EXTRAS", "KINDS", "RECORD_FIELDS", "AirDraw", "DrawnRealAir",
           "RealAirDistribution", "RealAirEnv", "RealAirState", "draw_real_air",
           "widest_bounds"]
