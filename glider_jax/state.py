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


def body_to_ned(euler: jax.Array) -> jax.Array:
    """Direction-cosine matrix C_nb (..., 3, 3): v_ned = C_nb @ v_body (3-2-1)."""
    phi, theta, psi = euler[..., 0], euler[..., 1], euler[..., 2]
    cf, sf = jnp.cos(phi), jnp.sin(phi)
    ct, st = jnp.cos(theta), jnp.sin(theta)
    cp, sp = jnp.cos(psi), jnp.sin(psi)
    rows = [
        [ct * cp, sf * st * cp - cf * sp, cf * st * cp + sf * sp],
        [ct * sp, sf * st * sp + cf * cp, cf * st * sp - sf * cp],
        [-st, sf * ct, cf * ct],
    ]
    return jnp.stack([jnp.stack(r, axis=-1) for r in rows], axis=-2)


def ned_to_body_vector(euler: jax.Array, v_ned: jax.Array) -> jax.Array:
    """Rotate a vector (..., 3) from the Earth frame into body axes."""
    return jnp.einsum("...ji,...j->...i", body_to_ned(euler), v_ned)


def body_to_ned_vector(euler: jax.Array, v_body: jax.Array) -> jax.Array:
    """Rotate a vector (..., 3) from body axes into the Earth frame."""
    return jnp.einsum("...ij,...j->...i", body_to_ned(euler), v_body)


def euler_rates(euler: jax.Array, rates: jax.Array) -> jax.Array:
    """d(phi, theta, psi)/dt from body rates (p, q, r), rad/s (3-2-1 kinematics)."""
    phi, theta = euler[..., 0], euler[..., 1]
    p, q, r = rates[..., 0], rates[..., 1], rates[..., 2]
    sf, cf = jnp.sin(phi), jnp.cos(phi)
    ct, tt = jnp.cos(theta), jnp.tan(theta)
    phi_dot = p + (q * sf + r * cf) * tt
    theta_dot = q * cf - r * sf
    psi_dot = (q * sf + r * cf) / ct
    return jnp.stack([phi_dot, theta_dot, psi_dot], axis=-1)
