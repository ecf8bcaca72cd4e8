"""Wind that grows with height, and a thermal that leans or drifts in it.

A horizontal wind blows toward ``direction`` (rad from north, pi / 2 = toward
east) with a speed u(z) m/s at height z m above ground from one of two named
profiles (``profile``):

- "power": the Hellmann power law u = u_ref (z / z_ref)^exponent; 1/7 is the
  classical exponent of neutral air over open, level land (Hellmann 1916; the
  "one-seventh power law" of wind engineering);
- "log": the neutral surface layer's logarithmic law (Prandtl),
  u = u_ref ln(z / z0) / ln(z_ref / z0), with the roughness length z0 m (0.03 m:
  open flat terrain, roughness class 1 of Wieringa 1992 / the WMO's table).

Below ``floor`` m (1 m) the speed is held at u(floor), so that the log law stays
finite at the ground. The field inside (``field``, any field of
glider_jax.updraft's protocol: the paper's Gaussian, a ThermalField, ...) meets
the wind as ``carry`` says:

- "plume": a thermal rising from a fixed source at the core speed w_core m/s is
  carried downwind at each height, so its column leans: the field is seen at
  pos - lean(z) d, lean(z) = int_0^z u(z') / w_core dz' (analytic for both
  profiles), d the wind's unit vector. The air at height z moves through the
  column at u(z): a glider that circles with the air drifts out of the core.
- "bubble": the field drifts with the wind at ``z_drift`` m, pos - u(z_drift) t d;
  a glider above or below z_drift drifts out of it at u(z) - u(z_drift).

Like every field here it is a ``flax.struct.dataclass``: its numbers are pytree
leaves (vmappable, differentiable), the profile and carry are static.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
from flax import struct

from glider_jax.updraft import GaussianUpdraft
from glider_jax.validation import check_range

PROFILES = ("power", "log")
CARRIES = ("plume", "bubble")
#: The Hellmann exponent of neutral air over open land (the 1/7 law).
HELLMANN_OPEN_LAND = 1.0 / 7.0
#: Roughness length of open flat terrain, m (Wieringa 1992, class 1).
ROUGHNESS_OPEN_FLAT = 0.03


def power_factor(z: jax.Array, exponent, z_ref=100.0, floor=1.0) -> jax.Array:
    """u(z) / u(z_ref) of the power law, (z / z_ref)^exponent, held below floor m;
    exponent 0: a uniform wind."""
    return (jnp.maximum(jnp.asarray(z), floor) / z_ref) ** exponent


def power_factor_integral(z: jax.Array, exponent, z_ref=100.0, floor=1.0
                          ) -> jax.Array:
    """int_0^z power_factor dz' (m) for z >= 0, analytic (exponent 0: z)."""
    z = jnp.maximum(jnp.asarray(z), 0.0)
    below = power_factor(floor, exponent, z_ref, floor) * jnp.minimum(z, floor)
    p = 1.0 + exponent
    high = jnp.maximum(z, floor)
    return below + (high ** p - floor ** p) / (p * z_ref ** exponent)


@struct.dataclass
class ShearedWind:
    """A field in a horizontal wind whose speed grows with height (see the
    module docstring): u_ref m/s at z_ref m, toward ``direction`` rad from north;
    ``exponent`` (power) or ``roughness`` m (log); a plume rising at w_core m/s,
    or a bubble drifting with the wind at z_drift m."""

    field: object = GaussianUpdraft()
    u_ref: float = 3.0
    z_ref: float = 100.0
    direction: float = math.pi / 2.0
    exponent: float = HELLMANN_OPEN_LAND
    roughness: float = ROUGHNESS_OPEN_FLAT
    w_core: float = 8.0
    z_drift: float = 100.0
    floor: float = 1.0
    profile: str = struct.field(pytree_node=False, default="power")
    carry: str = struct.field(pytree_node=False, default="plume")

    def speed(self, z: jax.Array) -> jax.Array:
        """u(z) m/s at height z m (held at u(floor) below the floor)."""
        if self.profile == "log":
            z = jnp.maximum(jnp.asarray(z), self.floor)
            return (self.u_ref * jnp.log(z / self.roughness)
                    / jnp.log(self.z_ref / self.roughness))
        return self.u_ref * power_factor(z, self.exponent, self.z_ref, self.floor)

    def lean(self, z: jax.Array) -> jax.Array:
        """The plume's downwind offset at height z m: int_0^z u / w_core dz', m."""
        if self.profile == "power":
            return (self.u_ref * power_factor_integral(z, self.exponent, self.z_ref,
                                                       self.floor) / self.w_core)
        z = jnp.maximum(jnp.asarray(z), 0.0)
        zf, high = jnp.asarray(self.floor), jnp.maximum(z, self.floor)

        def antiderivative(s):
            return s * jnp.log(s / self.roughness) - s

        above = (self.u_ref * (antiderivative(high) - antiderivative(zf))
                 / jnp.log(self.z_ref / self.roughness))
        return (self.speed(self.floor) * jnp.minimum(z, self.floor) + above
                ) / self.w_core

    def _unit(self, dtype) -> jax.Array:
        d = jnp.asarray(self.direction, dtype)
        return jnp.stack([jnp.cos(d), jnp.sin(d), jnp.zeros((), dtype)])

    def wind_ned(self, pos_ned: jax.Array, t: jax.Array) -> jax.Array:
        dtype = pos_ned.dtype
        unit = self._unit(dtype)
        z = -pos_ned[..., 2]
        if self.carry == "bubble":
            shift = self.speed(self.z_drift) * jnp.asarray(t, dtype)
            shift = shift * jnp.ones_like(z)
        else:
            shift = self.lean(z)
        inner = self.field.wind_ned(pos_ned - shift[..., None] * unit, t)
        return inner + self.speed(z)[..., None].astype(dtype) * unit

    def updraft_bounds(self):
        return self.field.updraft_bounds()

    def validate(self) -> ShearedWind:
        if self.profile not in PROFILES:
            raise ValueError(f"ShearedWind.profile = {self.profile!r}: allowed: "
                             + ", ".join(repr(p) for p in PROFILES))
        if self.carry not in CARRIES:
            raise ValueError(f"ShearedWind.carry = {self.carry!r}: allowed: "
                             + ", ".join(repr(c) for c in CARRIES))
        check_range("ShearedWind.u_ref", self.u_ref, low=0.0, high=30.0)
        check_range("ShearedWind.z_ref", self.z_ref, low=1.0, high=5000.0)
        check_range("ShearedWind.exponent", self.exponent, low=0.0, high=1.0)
        check_range("ShearedWind.roughness", self.roughness, low=1e-5, high=0.5)
        check_range("ShearedWind.w_core", self.w_core, low=0.1, high=30.0)
        check_range("ShearedWind.z_drift", self.z_drift, low=0.0, high=5000.0)
        check_range("ShearedWind.floor", self.floor, low=0.5, high=10.0)
        if callable(getattr(self.field, "validate", None)):
            self.field.validate()
        return self
