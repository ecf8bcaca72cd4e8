"""The paper's glider: mass, geometry, aerodynamic derivatives and controller gains.

Every default is listed with its source in ``docs/airframe.md`` (built on the paper's
Tables 1-3); the comment beside each field names its basis. SI units and radians.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from glider_jax.validation import check_range

DEG = math.pi / 180.0

#: Standard gravity, m/s^2 (3rd CGPM, 1901).
GRAVITY = 9.80665


@struct.dataclass
class Airframe:
    """Mass, geometry, aerodynamics and attitude-controller gains of the glider.

    A pytree: every field is a leaf, so a batch of airframes can be vmapped.
    Coefficients are per radian; non-dimensional rates are
    p_hat = (p - p_g) b / 2V, q_hat = q c / 2V, r_hat = r b / 2V.
    """

    # Mass and geometry
    mass: float = 5.5  # kg, paper Table 1
    wing_area: float = 0.9225  # m^2, paper Table 1
    span: float = 4.95  # m, paper Table 1
    aspect_ratio: float = 26.56  # paper Table 1 (= b^2 / S)
    chord: float = 0.193  # m, MAC of a taper-0.5 trapezoid with the paper's S, b
    ixx: float = 3.0  # kg m^2, mass build-up (docs/airframe.md)
    iyy: float = 0.75  # kg m^2, mass build-up
    izz: float = 3.7  # kg m^2, mass build-up
    ixz: float = 0.04  # kg m^2, mass build-up
    air_density: float = 1.225  # kg/m^3, ISA sea level, constant below 1 km
    gravity: float = GRAVITY  # m/s^2

    # Longitudinal aerodynamics
    cl0: float = 0.1284  # paper Table 2
    cl_alpha: float = 0.1132 / DEG  # 6.486 /rad, paper Table 2
    cd0: float = 0.0230  # paper Table 2
    oswald: float = 0.90  # span efficiency e, lifting line 0.94 less margin
    cm0: float = -0.0421  # paper Table 2
    cm_alpha: float = -0.0226 / DEG  # -1.295 /rad, paper Table 2
    cl_q: float = 4.7  # tail volume 0.53
    cm_q: float = -25.0  # tail volume 0.53; Pilatus B4 model -22.8
    cl_de: float = 0.215  # elevator effectiveness 0.5
    cm_de: float = -1.17  # elevator effectiveness 0.5

    # Lateral-directional aerodynamics
    cy_beta: float = -0.30  # fin 0.07 m^2
    cy_p: float = 0.0
    cy_r: float = 0.11  # fin volume 0.017
    cy_da: float = 0.0
    cy_dr: float = 0.124
    cl_beta: float = -0.15  # about 6 deg effective dihedral
    cl_p: float = -0.70  # lifting line -0.696
    cl_r: float = 0.24  # about CL/4 at CL 0.955
    cl_da: float = 0.30  # ailerons on 50-95 % semispan, less 15 %
    cl_dr: float = 0.004
    cn_beta: float = 0.045  # fin 0.055 less fuselage
    cn_p: float = -0.10  # lifting line
    cn_r: float = -0.045  # fin, wing induced and profile
    cn_da: float = -0.020  # adverse yaw
    cn_dr: float = -0.028  # rudder arm

    # Surface limits, rad (docs/airframe.md, Surface limits)
    de_limit: float = 30.0 * DEG
    da_limit: float = 20.0 * DEG
    dr_limit: float = 25.0 * DEG

    # Attitude controller, paper eq. 4 and Table 3: (Kp, Ki, Kf)
    pitch_kp: float = 2.00
    pitch_ki: float = 1.50
    pitch_kf: float = 0.30
    roll_kp: float = 0.80
    roll_ki: float = 0.60
    roll_kf: float = 0.15

    @property
    def induced_drag_factor(self) -> jnp.ndarray:
        """k in CD = CD0 + k CL^2, equal to 1 / (pi e AR)."""
        return 1.0 / (jnp.pi * self.oswald * self.aspect_ratio)

    @property
    def inertia(self) -> jnp.ndarray:
        """Body-axis inertia tensor (3, 3), kg m^2, x forward, y right, z down."""
        zero = jnp.zeros_like(jnp.asarray(self.ixx))
        return jnp.stack(
            [
                jnp.stack([self.ixx, zero, -self.ixz]),
                jnp.stack([zero, self.iyy, zero]),
                jnp.stack([-self.ixz, zero, self.izz]),
            ]
        )

    def validate(self) -> Airframe:
        """Raise ValueError naming the first non-physical field; return self."""
        positive = (
            "mass wing_area span aspect_ratio chord ixx iyy izz air_density gravity"
        )
        for name in positive.split():
            check_range(f"Airframe.{name}", getattr(self, name), low=0.0, low_open=True)
        check_range("Airframe.oswald", self.oswald, low=0.0, high=1.0, low_open=True)
        check_range("Airframe.cd0", self.cd0, low=0.0)
        for name in ("de_limit", "da_limit", "dr_limit"):
            check_range(
                f"Airframe.{name}", getattr(self, name), low=0.0, high=math.pi / 2,
                low_open=True,
            )
        leaves = (self.ixx, self.izz, self.ixz)
        if not any(isinstance(v, jax.core.Tracer) for v in leaves):
            ixx, izz, ixz = (np.asarray(v, dtype=np.float64) for v in leaves)
            if np.any(ixz * ixz >= ixx * izz):
                raise ValueError(
                    f"Airframe.ixz = {np.max(np.abs(ixz)):g} makes the inertia "
                    "tensor singular: the allowed range is ixz^2 < ixx * izz"
                )
        return self
