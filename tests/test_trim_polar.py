"""Trim, polar and modes against docs/airframe.md's independently computed figures.

The expected numbers are docs/airframe.md's "Reference figures" (a numpy 6-DOF and
JSBSim 1.3.3 flying the same coefficients); nothing here is produced by glider_jax.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import glider_jax
from glider_jax.airframe import Airframe
from glider_jax.dynamics import flight_derivative
from glider_jax.state import FlightState
from glider_jax.updraft import StillAir

pytestmark = pytest.mark.usefixtures("x64_module")

#: The trim, compiled once (trim_glide runs 30 fixed-point iterations).
trim = jax.jit(glider_jax.trim_glide)

DEG = math.pi / 180.0

#: docs/airframe.md, wings-level trim at 10 m/s.
TRIM_10 = {"alpha_deg": 7.64, "de_deg": -10.52, "theta_deg": 5.53,
           "gamma_deg": -2.108, "sink": 0.368, "l_over_d": 27.2}
#: docs/airframe.md, polar sink (m/s) against airspeed (m/s).
POLAR_SINK = {8.0: 0.282, 12.0: 0.522, 15.0: 0.898, 20.0: 1.991, 30.0: 6.548}
#: docs/airframe.md, best L/D.
BEST_LD, BEST_LD_SPEED, BEST_LD_SINK = 28.6, 8.52, 0.298
#: docs/airframe.md, modes at 10 m/s (1/s).
MODES = {
    "short period": complex(-5.13, 4.05),
    "phugoid": complex(-0.0070, 0.920),
    "roll subsidence": complex(-15.5, 0.0),
    "dutch roll": complex(-0.97, 2.39),
    "spiral": complex(0.141, 0.0),
}
#: Tolerance on each of Re and Im of a mode: 1 % of the reference part (the
#: reference is given to 2-3 significant figures) plus 1e-5 1/s.
MODE_RTOL, MODE_ATOL = 0.01, 1e-5


def glide_figures(state: FlightState, surfaces) -> dict[str, np.ndarray]:
    """alpha, de, theta, flight path (deg), sink (m/s) and L/D of a trim state."""
    u, w = np.asarray(state.vel_body[..., 0]), np.asarray(state.vel_body[..., 2])
    theta = np.asarray(state.euler[..., 1])
    alpha = np.arctan2(w, u)
    # Ground velocity in NED, wings level and psi = 0: rotate (u, 0, w) by theta.
    north = u * np.cos(theta) + w * np.sin(theta)
    down = -u * np.sin(theta) + w * np.cos(theta)
    return {
        "alpha_deg": np.degrees(alpha),
        "de_deg": np.degrees(np.asarray(surfaces[..., 0])),
        "theta_deg": np.degrees(theta),
        "gamma_deg": np.degrees(np.arctan2(-down, north)),
        "sink": down,
        "l_over_d": north / down,
    }


def test_trim_at_10_mps_matches_airframe_md():
    """alpha, de, theta, flight path, sink and L/D within 0.5 %."""
    state, surfaces = trim(10.0)
    got = glide_figures(state, surfaces)
    print({k: round(float(v), 4) for k, v in got.items()})
    for name, expected in TRIM_10.items():
        assert float(got[name]) == pytest.approx(expected, rel=5e-3), name
    assert np.allclose(np.asarray(state.euler)[[0, 2]], 0.0)
    assert np.allclose(np.asarray(state.rates), 0.0)
    assert float(jnp.linalg.norm(state.vel_body)) == pytest.approx(10.0, rel=1e-12)


def test_polar_sink_rates():
    """Sink at 8/12/15/20/30 m/s within 1 % of docs/airframe.md."""
    speeds = np.array(list(POLAR_SINK))
    state, surfaces = trim(jnp.asarray(speeds))
    sink = glide_figures(state, surfaces)["sink"]
    print(dict(zip(speeds.tolist(), np.round(sink, 4).tolist(), strict=True)))
    np.testing.assert_allclose(sink, list(POLAR_SINK.values()), rtol=1e-2)


def test_best_glide_ratio():
    """Best L/D 28.6 at 8.52 m/s, sink 0.298 m/s (scan at 0.01 m/s)."""
    speeds = np.arange(7.0, 11.0, 0.01)
    state, surfaces = trim(jnp.asarray(speeds))
    fig = glide_figures(state, surfaces)
    i = int(np.argmax(fig["l_over_d"]))
    print(f"best L/D {fig['l_over_d'][i]:.3f} at {speeds[i]:.2f} m/s, "
          f"sink {fig['sink'][i]:.4f} m/s")
    assert fig["l_over_d"][i] == pytest.approx(BEST_LD, rel=5e-3)
    assert speeds[i] == pytest.approx(BEST_LD_SPEED, abs=0.05)
    assert fig["sink"][i] == pytest.approx(BEST_LD_SINK, rel=1e-2)


@pytest.fixture(scope="module")
def trim_flight(x64_module):
    """30 s of open-loop flight from the 10 m/s trim, surfaces held."""
    state, surfaces = trim(10.0)
    rows = jnp.broadcast_to(surfaces, (30, 3))
    return glider_jax.simulate_open_loop(state, rows, dt=1.0), state


def test_trim_is_a_steady_state_of_the_dynamics(trim_flight):
    """Rates stay ~0, sink, airspeed and attitude stay constant for 30 s."""
    traj, start = trim_flight
    vel_ned = np.einsum("tij,tj->ti", _dcm(np.asarray(traj.euler)),
                        np.asarray(traj.vel_body))
    assert np.max(np.abs(np.asarray(traj.rates))) < 1e-9
    assert np.ptp(vel_ned[:, 2]) < 1e-8
    assert np.ptp(np.linalg.norm(np.asarray(traj.vel_body), axis=1)) < 1e-8
    assert np.max(np.abs(np.asarray(traj.euler) - np.asarray(start.euler))) < 1e-9
    # The glider has descended 30 s x sink and flown 30 s x the ground speed.
    drop = float(traj.pos_ned[-1, 2] - traj.pos_ned[0, 2])
    assert drop == pytest.approx(30.0 * TRIM_10["sink"], rel=5e-3)


def _dcm(euler):
    """C_nb of 3-2-1 Euler angles (numpy, elementary rotations)."""
    phi, theta, psi = euler[..., 0], euler[..., 1], euler[..., 2]
    c, s = np.cos, np.sin
    one, zero = np.ones_like(phi), np.zeros_like(phi)
    rx = np.stack([np.stack([one, zero, zero], -1),
                   np.stack([zero, c(phi), -s(phi)], -1),
                   np.stack([zero, s(phi), c(phi)], -1)], -2)
    ry = np.stack([np.stack([c(theta), zero, s(theta)], -1),
                   np.stack([zero, one, zero], -1),
                   np.stack([-s(theta), zero, c(theta)], -1)], -2)
    rz = np.stack([np.stack([c(psi), -s(psi), zero], -1),
                   np.stack([s(psi), c(psi), zero], -1),
                   np.stack([zero, zero, one], -1)], -2)
    return rz @ ry @ rx


def linearised_open_loop(airspeed: float) -> np.ndarray:
    """Jacobian (12, 12) of the open-loop state derivative at the still-air trim.

    State order: pos_ned, vel_body, euler, rates; surfaces held at trim.
    """
    af = Airframe()
    state, surfaces = trim(airspeed)

    def f(x):
        s = FlightState(pos_ned=x[0:3], vel_body=x[3:6], euler=x[6:9], rates=x[9:12])
        d = flight_derivative(af, StillAir(), s, surfaces, jnp.zeros(()))[0]
        return jnp.concatenate([d.pos_ned, d.vel_body, d.euler, d.rates])

    x0 = jnp.concatenate([state.pos_ned, state.vel_body, state.euler, state.rates])
    f0, jac = jax.jit(lambda x: (f(x), jax.jacfwd(f)(x)))(x0)
    assert float(jnp.max(jnp.abs(f0[3:]))) < 1e-12, "trim is not an equilibrium"
    return np.asarray(jac)


def test_modes_at_10_mps():
    """Eigenvalues of the linearised open-loop dynamics vs docs/airframe.md's modes."""
    a = linearised_open_loop(10.0)
    # In still air with constant density the position feeds back nowhere.
    assert np.max(np.abs(a[:, 0:3])) == 0.0
    eig = np.linalg.eigvals(a[3:, 3:])  # vel, euler, rates: 9 states
    print("eigenvalues:", np.round(np.sort_complex(eig), 5))
    remaining = list(eig)
    for name, expected in MODES.items():
        i = int(np.argmin([abs(z - expected) for z in remaining]))
        got = remaining.pop(i)
        print(f"{name}: {got:.5f} (reference {expected})")
        assert abs(got.real - expected.real) <= (
            MODE_RTOL * abs(expected.real) + MODE_ATOL), name
        assert abs(abs(got.imag) - expected.imag) <= (
            MODE_RTOL * expected.imag + MODE_ATOL), name
        if expected.imag:  # the conjugate partner
            j = int(np.argmin([abs(z - np.conj(got)) for z in remaining]))
            assert abs(remaining.pop(j) - np.conj(got)) < 1e-9, name
    # What is left is the heading (psi) integrator: a zero eigenvalue.
    assert len(remaining) == 1 and abs(remaining[0]) < 1e-9
