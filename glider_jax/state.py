"""The glider's rigid-body state and the frame rotations it needs."""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct


@struct.dataclass
class FlightState:
    """Rigid-body state; each field has shape (..., 3), SI units.

    pos_ned: position in the flat Earth frame (x north, y east, z down), m.
    vel_body: ground-relative velocity (u, v, w) in body axes, m/s.
    euler: (phi, theta, psi) roll, pitch, yaw in the 3-2-1 order, rad.
    rates: body angular rates (p, q, r), rad/s.
    """

    pos_ned: jax.Array
    vel_body: jax.Array
    euler: jax.Array
    rates: jax.Array

    @property
    def altitude(self) -> jax.Array:
        """Height above ground, m (= -z_ned)."""
        return -self.pos_ned[..., 2]


#: The component form of a FlightState: a 12-tuple of arrays (x, y, z, u, v, w,
#: phi, theta, psi, p, q, r). Under vmap each operation on it is a contiguous
#: elementwise one, which is why the integrators carry this form. Named slices:
POS = slice(0, 3)
VEL = slice(3, 6)
EULER = slice(6, 9)
RATES = slice(9, 12)


def flight_to_components(state: FlightState) -> tuple[jax.Array, ...]:
    """The 12-tuple (POS, VEL, EULER, RATES) of a FlightState, each (...,)."""
    return (*_unstack3(state.pos_ned), *_unstack3(state.vel_body),
            *_unstack3(state.euler), *_unstack3(state.rates))


def flight_from_components(y) -> FlightState:
    """The FlightState of a 12-tuple (see flight_to_components)."""
    return FlightState(
        pos_ned=jnp.stack(y[POS], axis=-1),
        vel_body=jnp.stack(y[VEL], axis=-1),
        euler=jnp.stack(y[EULER], axis=-1),
        rates=jnp.stack(y[RATES], axis=-1),
    )


def cos_sin(x: jax.Array) -> tuple[jax.Array, jax.Array]:
    """(cos x, sin x), bit-identical to ``jnp.cos``/``jnp.sin``, from one exp(i x).

    XLA's CPU fusion treats sin and cos as cheap and re-evaluates them inside every
    fusion that uses them (dozens of times per RK4 step); a complex exp is
    "expensive", so it is evaluated once and its real and imaginary parts read.
    """
    return jnp.cos(x), jnp.sin(x)


def euler_trig(phi, theta, psi):
    """(cos phi, sin phi, cos theta, sin theta, cos psi, sin psi, tan theta).

    Every rotation and kinematic term of one derivative evaluation is built from
    these seven values (see ``dcm_from_trig`` and ``euler_rates_from_trig``).
    """
    cf, sf = cos_sin(phi)
    ct, st = cos_sin(theta)
    cp, sp = cos_sin(psi)
    # tan as sin / cos: XLA's CPU tan is a scalar libm call per element.
    return (cf, sf, ct, st, cp, sp, st / ct)


def dcm_from_trig(trig):
    """Rows of C_nb as a 3-tuple of 3-tuples of arrays, from ``euler_trig``."""
    cf, sf, ct, st, cp, sp = trig[:6]
    return (
        (ct * cp, sf * st * cp - cf * sp, cf * st * cp + sf * sp),
        (ct * sp, sf * st * sp + cf * cp, cf * st * sp - sf * cp),
        (-st, sf * ct, cf * ct),
    )


def dcm_components(phi, theta, psi):
    """Rows of C_nb as a 3-tuple of 3-tuples of arrays, from the Euler angles (3-2-1).

    The component form of ``body_to_ned``: the derivative evaluations use it so that
    each rotation is a handful of elementwise products (no 3x3 batched dots).
    """
    return dcm_from_trig(euler_trig(phi, theta, psi))


def rotate_components(c, x, y, z):
    """C @ (x, y, z) for C in the tuple form of ``dcm_components``."""
    return tuple(row[0] * x + row[1] * y + row[2] * z for row in c)


def rotate_transpose_components(c, x, y, z):
    """C^T @ (x, y, z) for C in the tuple form of ``dcm_components``."""
    return tuple(c[0][i] * x + c[1][i] * y + c[2][i] * z for i in range(3))


def _unstack3(v: jax.Array):
    return v[..., 0], v[..., 1], v[..., 2]


def body_to_ned(euler: jax.Array) -> jax.Array:
    """Direction-cosine matrix C_nb (..., 3, 3): v_ned = C_nb @ v_body (3-2-1)."""
    rows = dcm_components(*_unstack3(euler))
    return jnp.stack([jnp.stack(r, axis=-1) for r in rows], axis=-2)


def ned_to_body_vector(euler: jax.Array, v_ned: jax.Array) -> jax.Array:
    """Rotate a vector (..., 3) from the Earth frame into body axes."""
    c = dcm_components(*_unstack3(euler))
    return jnp.stack(rotate_transpose_components(c, *_unstack3(v_ned)), axis=-1)


def body_to_ned_vector(euler: jax.Array, v_body: jax.Array) -> jax.Array:
    """Rotate a vector (..., 3) from body axes into the Earth frame."""
    c = dcm_components(*_unstack3(euler))
    return jnp.stack(rotate_components(c, *_unstack3(v_body)), axis=-1)


def euler_rates_from_trig(trig, p, q, r):
    """(phi_dot, theta_dot, psi_dot) from body rates and ``euler_trig``."""
    cf, sf, ct, tt = trig[0], trig[1], trig[2], trig[6]
    phi_dot = p + (q * sf + r * cf) * tt
    theta_dot = q * cf - r * sf
    psi_dot = (q * sf + r * cf) / ct
    return phi_dot, theta_dot, psi_dot


def euler_rates_components(phi, theta, p, q, r):
    """(phi_dot, theta_dot, psi_dot) from body rates, component form of euler_rates."""
    cf, sf = cos_sin(phi)
    ct, st = cos_sin(theta)
    return euler_rates_from_trig((cf, sf, ct, None, None, None, st / ct), p, q, r)


def euler_rates(euler: jax.Array, rates: jax.Array) -> jax.Array:
    """d(phi, theta, psi)/dt from body rates (p, q, r), rad/s (3-2-1 kinematics)."""
    phi, theta = euler[..., 0], euler[..., 1]
    return jnp.stack(euler_rates_components(phi, theta, *_unstack3(rates)), axis=-1)
