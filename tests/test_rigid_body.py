"""Torque-free rigid body: rigid_body_derivative with zero aerodynamic load.

With no moment the inertial angular momentum C_nb (I w) and the rotational energy
w . I w / 2 are constants of motion (Euler's equations with the Ixz product); with
gravity the only force, the ground velocity in NED grows as g t along z and the
position follows the parabola. The inertia tensor, the rotation matrix and the
expected motion are built here, not taken from glider_jax.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from glider_jax.airframe import Airframe
from glider_jax.dynamics import rigid_body_derivative
from glider_jax.integrate import rk4_step
from glider_jax.state import FlightState

pytestmark = pytest.mark.usefixtures("x64_module")

DT = 0.002  # s
STEPS = 5000  # 10 s


def tumble(af: Airframe, state: FlightState) -> FlightState:
    """STEPS RK4 steps of the torque- and aero-force-free body; all samples."""
    zero = jnp.zeros(3)

    def deriv(y, t):
        return rigid_body_derivative(af, y, zero, zero)

    def body(y, i):
        y = rk4_step(deriv, y, i * DT, DT)
        return y, y

    _, traj = jax.lax.scan(body, state, jnp.arange(STEPS))
    return jax.tree.map(lambda a, b: jnp.concatenate([a[None], b]), state, traj)


#: Spin mostly about body z (the largest principal axis: a stable spin, so the
#: pitch stays well away from the Euler singularity at +-90 deg), with nutation.
START = FlightState(
    pos_ned=np.array([10.0, -5.0, -100.0]),
    vel_body=np.array([10.0, 1.0, 0.5]),
    euler=np.array([0.2, 0.1, 0.5]),
    rates=np.array([0.3, 0.2, 1.5]),
)


@pytest.fixture(scope="module", params=[0.04, 0.8], ids=["ixz=0.04", "ixz=0.8"])
def motion(request, x64_module):
    """(airframe, trajectory) for the default Ixz and a strongly coupled one."""
    af = Airframe(ixz=request.param)
    start = jax.tree.map(jnp.asarray, START)
    return af, jax.jit(tumble)(af, start)


def test_stays_clear_of_gimbal_lock(motion):
    """The check below is only meaningful if the Euler angles stay regular."""
    _, traj = motion
    print("max |theta| deg", np.degrees(np.max(np.abs(np.asarray(traj.euler[:, 1])))))
    assert np.max(np.abs(np.asarray(traj.euler[:, 1]))) < np.radians(80.0)
    assert np.all(np.isfinite(np.asarray(traj.rates)))


def test_inertial_angular_momentum_is_conserved(motion, ref):
    """C_nb (I w) is constant to 1e-10 relative over 10 s."""
    af, traj = motion
    inertia = ref.inertia(af.ixx, af.iyy, af.izz, af.ixz)
    h_body = np.asarray(traj.rates) @ inertia.T
    h_ned = np.einsum("tij,tj->ti", ref.dcm(np.asarray(traj.euler)), h_body)
    drift = np.max(np.linalg.norm(h_ned - h_ned[0], axis=1))
    print(f"Ixz {af.ixz}: |H| {np.linalg.norm(h_ned[0]):.4f}, drift {drift:.2e}")
    # The body-frame momentum really moves (so this is not trivially constant).
    assert np.max(np.linalg.norm(h_body - h_body[0], axis=1)) > 0.1
    assert drift < 1e-10 * np.linalg.norm(h_ned[0])


def test_rotational_energy_is_conserved(motion, ref):
    """w . I w / 2 is constant to 1e-10 relative over 10 s."""
    af, traj = motion
    inertia = ref.inertia(af.ixx, af.iyy, af.izz, af.ixz)
    w = np.asarray(traj.rates)
    energy = 0.5 * np.einsum("ti,ij,tj->t", w, inertia, w)
    print(f"Ixz {af.ixz}: T {energy[0]:.5f} J, drift {np.ptp(energy):.2e}")
    assert np.ptp(energy) < 1e-10 * energy[0]


def test_free_fall_translation(motion, ref):
    """v_ned = v0 + g t e_z and pos = p0 + v0 t + g t^2 / 2 e_z, whatever the spin."""
    af, traj = motion
    t = np.arange(STEPS + 1) * DT
    vel_ned = np.einsum("tij,tj->ti", ref.dcm(np.asarray(traj.euler)),
                        np.asarray(traj.vel_body))
    v0 = vel_ned[0]
    expected_vel = v0 + np.outer(t, [0.0, 0.0, af.gravity])
    expected_pos = (START.pos_ned + np.outer(t, v0)
                    + np.outer(0.5 * t * t, [0.0, 0.0, af.gravity]))
    np.testing.assert_allclose(vel_ned, expected_vel, atol=1e-8)
    np.testing.assert_allclose(np.asarray(traj.pos_ned), expected_pos, atol=1e-7)
