"""Allen's thermal (Allen 2006, NASA TM-2006-214691 / AIAA 2006-1510): updraft
with a height profile, a downdraft ring and an environmental sink.

Equations as in NASA's ``AllenThermal.m``: z~ = z / z_i; mean radius r_bar =
0.102 z~^(1/3) (1 - 0.25 z~) z_i; mean updraft w_bar = w* z~^(1/3) (1 - 1.1 z~);
r2 = max(10, r_bar); r1/r2 = 0.0011 r2 + 0.14 (r2 < 600 m, else 0.8); w_peak =
3 w_bar (r2^3 - r2^2 r1) / (r2^3 - r1^3); the bell 1 / (1 + |k1 r/r2 + k3|^k2) +
k4 r/r2 (clipped at 0) with the k-row nearest r1/r2; downdraft (pi/6) sin(pi r/r2)
for r1 < r < 2 r2, weighted 2.5 (z~ - 0.5) for 0.5 < z~ <= 0.9; environmental sink
w_e = -A_t w_bar (1 - s_wd) / (A - A_t), A_t = N pi r_bar^2, applied outside r1.
Zero above z_i. Not smooth (the row choice, max and clips): a field for flying and
evaluation; for gradients use the smooth fields of glider_jax.thermals.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from glider_jax.validation import check_range

#: Allen 2006, Table 1 (as in AllenThermal.m): r1/r2, k1, k2, k3, k4.
ALLEN_SHAPE_TABLE = np.array([
    [0.14, 1.5352, 2.5826, -0.0113, -0.1950],
    [0.25, 1.5265, 3.6054, -0.0176, -0.1265],
    [0.36, 1.4866, 4.8356, -0.0320, -0.0818],
    [0.47, 1.2042, 7.7904, 0.0848, -0.0445],
    [0.58, 0.8816, 13.9720, 0.3404, -0.0216],
    [0.69, 0.7067, 23.9940, 0.5689, -0.0099],
    [0.80, 0.6189, 42.7965, 0.7157, -0.0033],
])


def allen_scales(w_star, z_i, z) -> dict[str, jax.Array]:
    """Height-dependent scales at z m: r_bar, w_bar, r1, r2 (m, m/s), w_peak m/s,
    s_wd (downdraft weight) and zt = z / z_i."""
    zt = jnp.clip(z / z_i, 1e-6, 1.0)
    cube = zt ** (1.0 / 3.0)
    r_bar = 0.102 * cube * (1.0 - 0.25 * zt) * z_i
    w_bar = w_star * cube * (1.0 - 1.1 * zt)
    r2 = jnp.maximum(10.0, r_bar)
    ratio = jnp.where(r2 < 600.0, 0.0011 * r2 + 0.14, 0.8)
    r1 = ratio * r2
    w_peak = 3.0 * w_bar * (r2 ** 3 - r2 ** 2 * r1) / (r2 ** 3 - r1 ** 3)
    s_wd = jnp.where((zt > 0.5) & (zt <= 0.9), 2.5 * (zt - 0.5), 0.0)
    return {"zt": zt, "r_bar": r_bar, "w_bar": w_bar, "r1": r1, "r2": r2,
            "ratio": ratio, "w_peak": w_peak, "s_wd": s_wd}


def _bell(ratio, r_over_r2):
    table = jnp.asarray(ALLEN_SHAPE_TABLE, r_over_r2.dtype)
    row = table[jnp.argmin(jnp.abs(table[:, 0] - ratio[..., None]), axis=-1)]
    k1, k2, k3, k4 = row[..., 1], row[..., 2], row[..., 3], row[..., 4]
    return jnp.maximum(0.0, 1.0 / (1.0 + jnp.abs(k1 * r_over_r2 + k3) ** k2)
                       + k4 * r_over_r2)


@struct.dataclass
class AllenUpdraft:
    """One Allen thermal at (x_c m north, y_c m east): w_star m/s convective
    velocity, z_i m the mixing-layer depth; the environmental sink spreads over
    sink_area m^2 holding n_thermals (sink_area = inf: no environmental sink).
    Defaults: w* and z_i of the RL cross-country soaring work that uses Allen."""

    w_star: float = 2.0611
    z_i: float = 1496.5
    x_c: float = 0.0
    y_c: float = 0.0
    sink_area: float = math.inf
    n_thermals: float = 1.0

    def updraft(self, pos_ned: jax.Array) -> jax.Array:
        """V_w (...,) m/s at the positions."""
        z = -pos_ned[..., 2]
        s = allen_scales(self.w_star, self.z_i, z)
        dx, dy = pos_ned[..., 0] - self.x_c, pos_ned[..., 1] - self.y_c
        r = jnp.sqrt(dx * dx + dy * dy + 1e-12)
        x = r / s["r2"]
        w1 = jnp.where((r > s["r1"]) & (x < 2.0), jnp.pi / 6 * jnp.sin(jnp.pi * x),
                       0.0)
        w2 = _bell(s["ratio"], x) * s["w_peak"] + jnp.minimum(0.0, s["s_wd"] * w1
                                                              ) * s["w_bar"]
        a_t = self.n_thermals * jnp.pi * s["r_bar"] ** 2
        w_e = jnp.minimum(0.0, -a_t * s["w_bar"] * (1.0 - s["s_wd"])
                          / (self.sink_area - a_t))
        w = jnp.where(r > s["r1"], w2 * (1.0 - w_e / s["w_peak"]) + w_e, w2)
        return jnp.where((z > 0.0) & (z < self.z_i), w, 0.0)

    def wind_ned(self, pos_ned: jax.Array, t: jax.Array) -> jax.Array:
        up = self.updraft(pos_ned)
        zero = jnp.zeros_like(up)
        return jnp.stack([zero, zero, -up], axis=-1)

    def updraft_bounds(self):
        """(max |V_w|, max |grad V_w|) from a grid over height and radius, with a
        1.5x margin (the bounds only scale the observation space)."""
        z = jnp.linspace(0.02, 0.98, 49) * self.z_i
        r = jnp.linspace(0.0, 1.0, 401)[:, None] * 3.0 * allen_scales(
            self.w_star, self.z_i, z)["r2"][None, :]
        pos = jnp.stack([r + self.x_c, jnp.zeros_like(r) + self.y_c,
                         -jnp.broadcast_to(z, r.shape)], axis=-1)
        w = self.updraft(pos)
        slope = jnp.abs(jnp.diff(w, axis=0) / jnp.diff(r, axis=0))
        return 1.5 * jnp.max(jnp.abs(w)), 1.5 * jnp.max(slope)

    def validate(self) -> AllenUpdraft:
        check_range("AllenUpdraft.w_star", self.w_star, low=0.0, high=10.0,
                    low_open=True)
        check_range("AllenUpdraft.z_i", self.z_i, low=100.0, high=5000.0)
        check_range("AllenUpdraft.x_c", self.x_c, low=-1e5, high=1e5)
        check_range("AllenUpdraft.y_c", self.y_c, low=-1e5, high=1e5)
        check_range("AllenUpdraft.n_thermals", self.n_thermals, low=1.0, high=1e3)
        return self
