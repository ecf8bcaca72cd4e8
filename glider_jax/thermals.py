"""Thermals beyond the paper's Gaussian: Gedeon's sink ring, Allen's height
profile, several thermals drifting with the wind, and a field plus a uniform wind.

Every field follows the protocol of glider_jax.updraft (``wind_ned(pos_ned, t)``
in m/s NED, ``updraft_bounds()``, optional ``validate()``), is a
``flax.struct.dataclass`` whose numbers are pytree leaves (vmappable,
differentiable) and uses height above ground z = -pos_ned[..., 2] in m.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from glider_jax.shear import power_factor, power_factor_integral
from glider_jax.updraft import StillAir
from glider_jax.validation import check_range


def _vertical(up: jax.Array) -> jax.Array:
    zero = jnp.zeros_like(up)
    return jnp.stack([zero, zero, -up], axis=-1)


def gedeon_profile(r_over_radius: jax.Array) -> jax.Array:
    """Gedeon (1973): exp(-s^2) (1 - s^2), s = r / R: 1 at the centre, zero at
    r = R, minimum -exp(-2) (about -0.135) at r = sqrt(2) R, zero net flux."""
    s2 = r_over_radius * r_over_radius
    exp = np.exp if isinstance(s2, np.ndarray) else jnp.exp  # NumPy: no XLA
    return exp(-s2) * (1.0 - s2)


def _max_abs_slope(profile, s_max: float = 4.0, n: int = 4001) -> float:
    """max |d profile / ds| on [0, s_max], from a fine grid (a constant; the
    profile computes in NumPy here, so that importing glider_jax starts no XLA
    backend)."""
    s = np.linspace(0.0, s_max, n)
    values = np.asarray(profile(s))
    return float(np.max(np.abs(np.diff(values) / np.diff(s))) * 1.01)


#: max |d/ds| of the Gedeon and Gaussian exp(-s^2) profiles (s = r / R).
GEDEON_MAX_SLOPE = _max_abs_slope(gedeon_profile)
GAUSSIAN_MAX_SLOPE = math.sqrt(2.0) * math.exp(-0.5)


@struct.dataclass
class GedeonUpdraft:
    """V_w = w0 gedeon_profile(r / radius) (Gedeon 1973): a thermal with a sink ring.

    w0 m/s at the centre (x_c m north, y_c m east), radius m where V_w = 0.
    """

    w0: float = 8.0
    radius: float = 50.0
    x_c: float = 0.0
    y_c: float = 0.0

    def updraft(self, pos_ned: jax.Array) -> jax.Array:
        dx, dy = pos_ned[..., 0] - self.x_c, pos_ned[..., 1] - self.y_c
        return self.w0 * gedeon_profile(jnp.sqrt(dx * dx + dy * dy + 1e-12)
                                        / self.radius)

    def wind_ned(self, pos_ned: jax.Array, t: jax.Array) -> jax.Array:
        return _vertical(self.updraft(pos_ned))

    def updraft_bounds(self):
        w0 = jnp.abs(jnp.asarray(self.w0))
        return w0, w0 * GEDEON_MAX_SLOPE / self.radius

    def validate(self) -> GedeonUpdraft:
        check_range("GedeonUpdraft.w0", self.w0, low=-30.0, high=30.0)
        check_range("GedeonUpdraft.radius", self.radius, low=1.0, high=1e4)
        check_range("GedeonUpdraft.x_c", self.x_c, low=-1e5, high=1e5)
        check_range("GedeonUpdraft.y_c", self.y_c, low=-1e5, high=1e5)
        return self


@struct.dataclass
class WithWind:
    """A field carried in a uniform horizontal wind (north, east) m/s: the air
    moves, so the glider drifts; air-relative cues are those of the field alone.
    For a thermal that drifts with the wind use ThermalField's drift instead."""

    field: object = StillAir()
    north: float = 0.0
    east: float = 0.0

    def wind_ned(self, pos_ned: jax.Array, t: jax.Array) -> jax.Array:
        w = self.field.wind_ned(pos_ned, t)
        horizontal = jnp.stack([jnp.asarray(self.north, w.dtype),
                                jnp.asarray(self.east, w.dtype),
                                jnp.zeros((), w.dtype)])
        return w + horizontal

    def updraft_bounds(self):
        return self.field.updraft_bounds()

    def validate(self) -> WithWind:
        check_range("WithWind.north", self.north, low=-30.0, high=30.0)
        check_range("WithWind.east", self.east, low=-30.0, high=30.0)
        if callable(getattr(self.field, "validate", None)):
            self.field.validate()
        return self


#: ThermalField's drift modes: the centres stay, move with the wind (a bubble:
#: x_c(t) = x0 + W t), the column leans downwind by W z / w (a plume, as
#: ArduPilot's SITL thermals lean; W int_0^z (z'/100 m)^a dz' / w in a sheared
#: wind), or "blend": the leaf ``plume`` (0: bubble, 1: plume) chooses per field,
#: so that a vmapped batch mixes both.
DRIFT_MODES = ("none", "bubble", "plume", "blend")


@struct.dataclass
class ThermalField:
    """Several thermals summed: arrays (N,) of centres x_c, y_c (m), strengths w0
    (m/s) and radii (m), a fixed N so the field vmaps; profile "gaussian"
    (exp(-(r/R)^2), the paper's shape with spread = R^2) or "gedeon". The air also
    moves with the horizontal wind (north, east) m/s at 100 m, which grows with
    height z by the power law (z / 100 m)^shear_exponent (glider_jax.shear; 0: a
    uniform wind); drift in DRIFT_MODES: a bubble moves with the wind of 100 m,
    a plume leans by int_0^z wind dz' / w0."""

    x_c: jax.Array = struct.field(default_factory=lambda: np.array([0.0]))
    y_c: jax.Array = struct.field(default_factory=lambda: np.array([0.0]))
    w0: jax.Array = struct.field(default_factory=lambda: np.array([8.0]))
    radius: jax.Array = struct.field(default_factory=lambda: np.array([50.0]))
    north: float = 0.0
    east: float = 0.0
    shear_exponent: float = 0.0
    plume: float = 0.0
    profile: str = struct.field(pytree_node=False, default="gaussian")
    drift: str = struct.field(pytree_node=False, default="none")

    def centres(self, z: jax.Array, t: jax.Array) -> tuple[jax.Array, jax.Array]:
        """Thermal centres (..., N) in m at height z (...,) m and time t s."""
        x0, y0 = jnp.asarray(self.x_c), jnp.asarray(self.y_c)
        bubble = jnp.asarray(t)[..., None] * jnp.ones_like(x0)
        # a thermal of w0 = 0 (a padded slot) leans as one of 0.1 m/s: finite
        rise = jnp.maximum(jnp.abs(jnp.asarray(self.w0)), 0.1)
        plume = power_factor_integral(z, self.shear_exponent)[..., None] / rise
        if self.drift == "bubble":
            shift = bubble
        elif self.drift == "plume":
            shift = plume
        elif self.drift == "blend":
            shift = bubble + self.plume * (plume - bubble)
        else:
            shift = jnp.zeros_like(x0)
        return x0 + self.north * shift, y0 + self.east * shift

    def updraft(self, pos_ned: jax.Array, t: jax.Array) -> jax.Array:
        """V_w (...,) m/s: the sum over the thermals."""
        xc, yc = self.centres(-pos_ned[..., 2], t)
        dx, dy = pos_ned[..., 0, None] - xc, pos_ned[..., 1, None] - yc
        s = jnp.sqrt(dx * dx + dy * dy + 1e-12) / jnp.asarray(self.radius)
        shape = gedeon_profile(s) if self.profile == "gedeon" else jnp.exp(-s * s)
        return jnp.sum(jnp.asarray(self.w0) * shape, axis=-1)

    def wind_ned(self, pos_ned: jax.Array, t: jax.Array) -> jax.Array:
        up = self.updraft(pos_ned, jnp.asarray(t, pos_ned.dtype))
        grow = power_factor(-pos_ned[..., 2], self.shear_exponent).astype(up.dtype)
        return jnp.stack([grow * self.north, grow * self.east, -up], axis=-1)

    def updraft_bounds(self):
        """Sums over the thermals of |w0| and |w0| slope / R (an upper bound)."""
        w0, radius = jnp.abs(jnp.asarray(self.w0)), jnp.asarray(self.radius)
        slope = GEDEON_MAX_SLOPE if self.profile == "gedeon" else GAUSSIAN_MAX_SLOPE
        return jnp.sum(w0), jnp.sum(w0 * slope / radius)

    def validate(self) -> ThermalField:
        n = np.shape(self.x_c)
        for name in ("y_c", "w0", "radius"):
            if np.shape(getattr(self, name))[-1:] != n[-1:]:
                raise ValueError(f"ThermalField.{name} has shape "
                                 f"{np.shape(getattr(self, name))}: allowed: the "
                                 f"shape of x_c, {n}")
        check_range("ThermalField.w0", self.w0, low=-30.0, high=30.0)
        check_range("ThermalField.radius", self.radius, low=1.0, high=1e4)
        check_range("ThermalField.north", self.north, low=-30.0, high=30.0)
        check_range("ThermalField.east", self.east, low=-30.0, high=30.0)
        check_range("ThermalField.shear_exponent", self.shear_exponent, low=0.0,
                    high=1.0)
        check_range("ThermalField.plume", self.plume, low=0.0, high=1.0)
        if self.profile not in ("gaussian", "gedeon"):
            raise ValueError(f"ThermalField.profile = {self.profile!r}: allowed: "
                             "'gaussian', 'gedeon'")
        if self.drift not in DRIFT_MODES:
            raise ValueError(f"ThermalField.drift = {self.drift!r}: allowed: "
                             + ", ".join(repr(m) for m in DRIFT_MODES))
        return self
