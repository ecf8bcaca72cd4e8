"""Air-motion fields as pure functions of position and time.

A field is a ``flax.struct.dataclass`` with one method,
``wind_ned(pos_ned, t) -> (..., 3)``: the air velocity in the Earth frame (NED,
m/s) at position ``pos_ned`` (m) and time ``t`` (s). An updraft of V_w m/s upward is a
wind of -V_w along NED z. The dynamics only ever call ``wind_ned``, so new fields
(Allen 2006, Gedeon, frozen turbulence, several thermals, drift) slot in without
touching them; fields are pytrees, so their parameters can be vmapped.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

from glider_jax.validation import check_range


def _vertical_only(updraft_up: jax.Array) -> jax.Array:
    zero = jnp.zeros_like(updraft_up)
    return jnp.stack([zero, zero, -updraft_up], axis=-1)


@struct.dataclass
class StillAir:
    """No air motion anywhere."""

    def wind_ned(self, pos_ned: jax.Array, t: jax.Array) -> jax.Array:
        return jnp.zeros_like(pos_ned)

    def updraft_bounds(self) -> tuple[float, float]:
        """(max |V_w| in m/s, max |grad V_w| in 1/s) over all space and time."""
        return 0.0, 0.0

    def validate(self) -> StillAir:
        return self


@struct.dataclass
class UniformWind:
    """The same air velocity everywhere: (north, east, down) in m/s.

    ``UniformWind(down=-1.0)`` is a uniform 1 m/s updraft.
    """

    north: float = 0.0
    east: float = 0.0
    down: float = 0.0

    def wind_ned(self, pos_ned: jax.Array, t: jax.Array) -> jax.Array:
        w = jnp.stack([jnp.asarray(c, pos_ned.dtype) for c in
                       (self.north, self.east, self.down)])
        return jnp.broadcast_to(w, pos_ned.shape)

    def updraft_bounds(self):
        """(max |V_w| in m/s, max |grad V_w| in 1/s) over all space and time."""
        return jnp.abs(jnp.asarray(self.down)), jnp.zeros(())

    def validate(self) -> UniformWind:
        for name in ("north", "east", "down"):
            check_range(f"UniformWind.{name}", getattr(self, name), low=-50, high=50)
        return self


@struct.dataclass
class GaussianUpdraft:
    """The paper's round updraft (eq. 5), steady.

    V_w = w0 exp(-((x - x_c)^2 + (y - y_c)^2) / spread), x north and y east in m,
    V_w in m/s upward. The paper uses w0 = 8 m/s, centre (0, 0), spread 2500 m^2.
    """

    w0: float = 8.0  # m/s, paper section 2.3.4
    x_c: float = 0.0  # m north, paper eq. 5
    y_c: float = 0.0  # m east, paper eq. 5
    spread: float = 2500.0  # m^2, paper eq. 5

    def updraft(self, pos_ned: jax.Array) -> jax.Array:
        """Upward air speed V_w (...,), m/s."""
        dx = pos_ned[..., 0] - self.x_c
        dy = pos_ned[..., 1] - self.y_c
        return self.w0 * jnp.exp(-(dx * dx + dy * dy) / self.spread)

    def wind_ned(self, pos_ned: jax.Array, t: jax.Array) -> jax.Array:
        return _vertical_only(self.updraft(pos_ned))

    def updraft_bounds(self):
        """(max |V_w| in m/s, max |grad V_w| in 1/s): the gradient peaks at
        r = sqrt(spread / 2), where it is |w0| sqrt(2 / spread) exp(-1/2)."""
        w0 = jnp.abs(jnp.asarray(self.w0))
        return w0, w0 * jnp.sqrt(2.0 / self.spread) * jnp.exp(-0.5)

    def validate(self) -> GaussianUpdraft:
        check_range("GaussianUpdraft.w0", self.w0, low=-30.0, high=30.0)
        check_range("GaussianUpdraft.x_c", self.x_c, low=-1e5, high=1e5)
        check_range("GaussianUpdraft.y_c", self.y_c, low=-1e5, high=1e5)
        check_range("GaussianUpdraft.spread", self.spread, low=0.0, low_open=True)
        return self


def updraft_velocity(field, pos_ned: jax.Array, t: jax.Array) -> jax.Array:
    """Upward air speed V_w at a position (...,), m/s: -wind_ned_z."""
    return -field.wind_ned(pos_ned, t)[..., 2]


def updraft_rate_along_path(
    field, pos_ned: jax.Array, vel_ned: jax.Array, t: jax.Array
) -> jax.Array:
    """a_w = dV_w/dt along the flight path, m/s^2, for one point (3,).

    The total derivative grad(V_w) . v_ground + dV_w/dt, evaluated analytically by
    forward-mode differentiation: positive when flying toward stronger lift.
    """
    t = jnp.asarray(t, pos_ned.dtype)

    def v_w(p, tt):
        return updraft_velocity(field, p, tt)

    _, rate = jax.jvp(v_w, (pos_ned, t), (vel_ned, jnp.ones_like(t)))
    return rate
