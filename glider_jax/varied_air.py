"""Air drawn anew for every episode (domain randomisation), beyond the paper.

``VariedAirEnv`` is SoaringEnv whose reset draws the episode's air and cue noise
from its key (``draw_air``) and keeps them in the state, so every step of the
episode flies the same drawn air; its step auto-resets into a new draw. The draw
(``AirDistribution``, every number a choice, named in the field comments):
1 to ``max_thermals`` thermals, the first at the origin (the paper's centre) and
the others 100-200 m from it in random directions, strengths and radii uniform in
their ranges, Gedeon's sink-ring profile with probability ``p_gedeon`` (else the
paper's Gaussian), a horizontal wind of uniform speed and direction in which the
thermals drift as bubbles, von Karman turbulence (glider_jax.turbulence: a frozen
field in space carried by that wind, MIL-F-8785C's moderate intensity at 100 m
times a uniform factor) and white cue noise of a uniform multiple of
TYPICAL_CUE_NOISE.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from glider_jax.air_wrapper import AirWrapper
from glider_jax.env import EnvState, SoaringEnv
from glider_jax.env_params import EnvParams
from glider_jax.thermals import (
    GAUSSIAN_MAX_SLOPE,
    GEDEON_MAX_SLOPE,
    ThermalField,
)
from glider_jax.turbulence import von_karman_turbulence

#: Sensor noise std per cue in SI units, about a hobby-grade IMU, pitot and
#: variometer (rad/s for p, q, r; m/s for V_h, V_a; rad for alpha, beta, theta,
#: roll; m/s^2 for a_w; m/s for V_w and tau). A choice, not a measured sensor.
TYPICAL_CUE_NOISE = np.array([0.02, 0.02, 0.02, 0.3, 0.3, 0.02, 0.02, 0.01, 0.01,
                              0.05, 0.2, 0.05])


@dataclasses.dataclass(frozen=True)
class AirDistribution:
    """What ``draw_air`` draws from (SI units; static, hashable)."""

    max_thermals: int = 3
    w0: tuple[float, float] = (5.0, 10.0)  # m/s, uniform
    radius: tuple[float, float] = (35.0, 65.0)  # m, uniform
    others_distance: tuple[float, float] = (100.0, 200.0)  # m from the origin
    p_gedeon: float = 0.5
    max_wind: float = 4.0  # m/s, uniform speed, uniform direction
    max_turbulence: float = 1.0  # times MIL-F-8785C's moderate sigma_w at 100 m
    max_noise: float = 2.0  # times TYPICAL_CUE_NOISE
    turbulence_modes: int = 64


@struct.dataclass
class DrawnAir:
    """One episode's air: the thermals as Gaussian and as Gedeon fields (one of
    the two weighted 1 by ``gedeon``, 0 or 1) plus a frozen von Karman gust
    (glider_jax.turbulence.VonKarmanTurbulence on still air)."""

    gaussian: ThermalField
    gedeon_field: ThermalField
    gedeon: jax.Array
    gust: object

    def wind_ned(self, pos_ned: jax.Array, t: jax.Array) -> jax.Array:
        g = jnp.asarray(self.gedeon, pos_ned.dtype)
        return ((1.0 - g) * self.gaussian.wind_ned(pos_ned, t)
                + g * self.gedeon_field.wind_ned(pos_ned, t)
                + self.gust.gust_ned(pos_ned, t))

    def updraft_bounds(self):
        """The strongest thermal's peak and slope (thermals lie apart) widened
        by 3 std of the gust's vertical component and of its gradient."""
        w0 = jnp.abs(jnp.asarray(self.gaussian.w0))
        radius = jnp.asarray(self.gaussian.radius)
        slope = jnp.maximum(GAUSSIAN_MAX_SLOPE, GEDEON_MAX_SLOPE)
        gust_w, gust_grad = self.gust.updraft_bounds()
        return jnp.max(w0) + gust_w, jnp.max(w0 * slope / radius) + gust_grad


def _thermals(dist: AirDistribution, key: jax.Array) -> dict:
    """Centres, strengths and radii (max_thermals,), unused thermals at w0 = 0."""
    n = dist.max_thermals
    k_count, k_dir, k_dist, k_w0, k_r = jax.random.split(key, 5)
    count = jax.random.randint(k_count, (), 1, n + 1)
    angle = jax.random.uniform(k_dir, (n,), maxval=2.0 * jnp.pi)
    distance = jax.random.uniform(k_dist, (n,), minval=dist.others_distance[0],
                                  maxval=dist.others_distance[1])
    distance = distance.at[0].set(0.0)
    w0 = jax.random.uniform(k_w0, (n,), minval=dist.w0[0], maxval=dist.w0[1])
    return {"x_c": distance * jnp.cos(angle), "y_c": distance * jnp.sin(angle),
            "w0": jnp.where(jnp.arange(n) < count, w0, 0.0),
            "radius": jax.random.uniform(k_r, (n,), minval=dist.radius[0],
                                         maxval=dist.radius[1])}


def draw_air(dist: AirDistribution, key: jax.Array) -> tuple[DrawnAir, jax.Array]:
    """(the episode's air, its cue noise std (12,) in SI units) from ``key``."""
    k_th, k_prof, k_wind, k_dir, k_turb, k_scale, k_noise = jax.random.split(key, 7)
    th = _thermals(dist, k_th)
    speed = jax.random.uniform(k_wind, (), maxval=dist.max_wind)
    heading = jax.random.uniform(k_dir, (), maxval=2.0 * jnp.pi)
    wind = {"north": speed * jnp.cos(heading), "east": speed * jnp.sin(heading)}
    gaussian = ThermalField(**th, **wind, profile="gaussian", drift="bubble")
    gedeon = ThermalField(**th, **wind, profile="gedeon", drift="bubble")
    gust = von_karman_turbulence(
        k_turb, None, "moderate", n_modes=dist.turbulence_modes,
        advection_ned=(wind["north"], wind["east"], 0.0))
    gust = _scaled(gust, jax.random.uniform(k_scale, (), maxval=dist.max_turbulence))
    is_gedeon = (jax.random.uniform(k_prof, ()) < dist.p_gedeon).astype(
        jnp.float32)
    noise = jax.random.uniform(k_noise, (), maxval=dist.max_noise) * jnp.asarray(
        TYPICAL_CUE_NOISE, jnp.float32)
    return DrawnAir(gaussian, gedeon, is_gedeon, gust), noise


@struct.dataclass
class VariedAirState:
    """SoaringEnv's state, the episode's drawn air and cue noise std."""

    env: EnvState
    air: DrawnAir
    noise_std: jax.Array


def widest_air(dist: AirDistribution) -> DrawnAir:
    """The air whose bounds bound every draw's: the strongest, narrowest
    thermal and the strongest gust (the observation space's scaling)."""
    air, _ = draw_air(dist, jax.random.PRNGKey(0))
    n = dist.max_thermals
    strongest = {"w0": jnp.full((n,), dist.w0[1]),
                 "radius": jnp.full((n,), dist.radius[0])}
    gust = von_karman_turbulence(jax.random.PRNGKey(0), None, "moderate",
                                 n_modes=dist.turbulence_modes)
    return air.replace(gaussian=air.gaussian.replace(**strongest),
                       gedeon_field=air.gedeon_field.replace(**strongest),
                       gust=_scaled(gust, WIDEST_GUST_MARGIN * dist.max_turbulence))


#: A drawn gust's own std and gradient (its updraft_bounds) vary by a few per cent
#: from draw to draw of its modes; the widest air's gust has this much more.
WIDEST_GUST_MARGIN = 1.25


def _scaled(gust, factor):
    """The gust with its amplitudes times ``factor``."""
    return gust.replace(amp_cos=gust.amp_cos * factor, amp_sin=gust.amp_sin * factor)


def _with_air(params: EnvParams, air: DrawnAir, noise_std: jax.Array) -> EnvParams:
    """``params`` flying in the drawn ``air`` with its cue noise std."""
    return params.replace(updraft=air, cue_noise_std=noise_std)


class VariedAirEnv(AirWrapper):
    """SoaringEnv in air drawn per episode (module docstring); the same contract
    (gymnax 1.x keys, the privileged critic observation, raw ``step_env``;
    glider_jax.air_wrapper)."""

    def __init__(self, distribution: AirDistribution = AirDistribution(),
                 critic_extras: tuple[str, ...] | None = None):
        self.inner = (SoaringEnv() if critic_extras is None
                      else SoaringEnv(critic_extras))
        self.distribution = distribution
        self._widest = widest_air(distribution)

    def _key(self):
        return (type(self), self.inner, self.distribution)

    def _bounds_params(self, params: EnvParams) -> EnvParams:
        return params.replace(updraft=self._widest)

    def _episode(self, params: EnvParams, state: VariedAirState) -> EnvParams:
        return _with_air(params, state.air, state.noise_std)

    def reset(self, key: jax.Array, params: EnvParams | None = None):
        """The episode's air and noise from fold_in(key, 2), then SoaringEnv's
        reset (heading draw and noise) from ``key`` itself."""
        params = self.default_params if params is None else params
        air, noise = draw_air(self.distribution, jax.random.fold_in(key, 2))
        obs, env_state = self.inner.reset(key, _with_air(params, air, noise))
        return obs, VariedAirState(env=env_state, air=air, noise_std=noise)
