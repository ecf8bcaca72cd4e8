"""JSBSim 1.3.3 as an independent reference for glider_jax's 6-DOF model.

``jsbsim_model`` writes the default ``Airframe`` as a JSBSim aircraft (every
coefficient, mass, inertia with Ixz, aerodynamic reference point at the CG) on a
flat-enough, non-rotating planet with constant density, and flies it open loop at
1 ms with Adams-Bashforth 4. glider_jax flies the same cases (RK4, 5 ms), and the
trajectories are compared at every row of surfaces, in float64:

1. 30 s trimmed glide at 10 m/s;
2. the same start in a uniform 1 m/s updraft (JSBSim's atmosphere/wind-down-fps):
   the still-air trim meets the updraft as a step gust (alpha 7.6 -> 13.3 deg),
   which excites the short period and the phugoid;
3. an aileron then a rudder doublet (5 deg, 1 s each way) over 10 s from trim.

Besides, the aircraft file's mass properties and initial state, and the forces and
moments at a general state (sideslip, rates, surfaces, wind), are checked against
glider_jax directly.

Measured (default Airframe, max over the samples): glide 0.03 mm, 8e-6 deg;
updraft 0.09 mm, 4e-5 deg; doublet 0.0015 deg/s, 0.01 mm, 1e-4 deg; forces and
moments to 1e-15 relative. The tolerances of the issue are two to four orders
above that, so a failure means a modelling difference, not integration error
(glider_jax with Ixz = 0 misses the doublet's by 0.16 deg/s, with -Ixz 0.33).
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np
import pytest
from jsbsim_model import FT, SLUG, fly_jsbsim, read_state, start_jsbsim, write_aircraft

import glider_jax
from glider_jax.aerodynamics import aero_forces_moments
from glider_jax.state import body_to_ned

pytestmark = pytest.mark.usefixtures("x64_module")

AIRSPEED = 10.0  # m/s, trimmed glide
RK4_STEP = 0.005  # s, glider_jax's step in every case
POSITION_TOL = 0.01  # m, glide and updraft
ATTITUDE_TOL = 0.01  # deg, glide and updraft
RATE_TOL = 0.1  # deg/s, doublet
DOUBLET = math.radians(5.0)  # rad, aileron and rudder doublet amplitude
LBF = SLUG * FT  # N per lbf


@pytest.fixture(scope="module")
def airframe():
    return glider_jax.Airframe()


@pytest.fixture(scope="module")
def jsbsim_root(tmp_path_factory, airframe):
    """A JSBSim root folder holding the airframe's aircraft file."""
    return write_aircraft(airframe, tmp_path_factory.mktemp("jsbsim"))


@pytest.fixture(scope="module")
def trim(x64_module):
    """(FlightState, surfaces) of the wings-level glide at AIRSPEED, float64."""
    state, surfaces = glider_jax.trim_glide(AIRSPEED)
    assert state.pos_ned.dtype == jnp.float64
    return state, np.asarray(surfaces)


def doublet(t: np.ndarray, start: float) -> np.ndarray:
    """+DOUBLET for 1 s from ``start``, then -DOUBLET for 1 s, else 0 (rad)."""
    first = (t > start) & (t < start + 1.0)
    second = (t > start + 1.0) & (t < start + 2.0)
    return DOUBLET * (first.astype(float) - second.astype(float))


def doublet_rows(trim_surfaces: np.ndarray, dt: float) -> np.ndarray:
    """(T, 3) rows over 10 s: trim elevator, aileron doublet from 0 s, rudder
    doublet from 3 s."""
    t = (np.arange(round(10.0 / dt)) + 0.5) * dt  # the middle of each row
    elevator = np.full_like(t, trim_surfaces[0])
    return np.stack([elevator, doublet(t, 0.0), doublet(t, 3.0)], axis=1)


def fly_glider_jax(state, rows, dt, airframe, updraft) -> np.ndarray:
    """glider_jax.simulate_open_loop as a (T + 1, 4, 3) array like
    ``read_state``'s."""
    traj = glider_jax.simulate_open_loop(
        state, jnp.asarray(rows), dt=dt, airframe=airframe, updraft=updraft,
        substeps=round(dt / RK4_STEP))
    fields = (traj.pos_ned, traj.vel_body, traj.euler, traj.rates)
    return np.stack([np.asarray(f, dtype=np.float64) for f in fields], axis=1)


def trajectory_errors(root, airframe, state, rows, dt, wind_down=0.0):
    """Max |JSBSim - glider_jax| over the samples: position (m), attitude (deg),
    rates (deg/s), each per axis; and the glider_jax trajectory."""
    fdm = start_jsbsim(root, state, rows[0], wind_ned=(0.0, 0.0, wind_down))
    reference = fly_jsbsim(fdm, rows, dt)
    updraft = glider_jax.UniformWind(down=wind_down)
    ours = fly_glider_jax(state, rows, dt, airframe, updraft)
    err = reference - ours
    err[:, 2, 2] = (err[:, 2, 2] + np.pi) % (2 * np.pi) - np.pi  # psi in [0, 2 pi)
    peak = np.abs(err).max(axis=0)
    return peak[0], np.degrees(peak[2]), np.degrees(peak[3]), ours


@pytest.mark.filterwarnings("ignore:the matrix subclass:PendingDeprecationWarning")
def test_aircraft_file_mass_properties(jsbsim_root, airframe, trim):
    """JSBSim reads the mass, inertia tensor (Ixz sign) and initial state as meant."""
    fdm = start_jsbsim(jsbsim_root, trim[0], trim[1])
    inertia = np.asarray(fdm.get_mass_balance().get_J()) * SLUG * FT**2
    np.testing.assert_allclose(inertia, np.asarray(airframe.inertia), rtol=1e-12)
    assert fdm["inertia/mass-slugs"] * SLUG == pytest.approx(airframe.mass, rel=1e-7)
    state = trim[0]
    expected = np.stack([np.asarray(a) for a in (
        state.pos_ned, state.vel_body, state.euler, state.rates)])
    np.testing.assert_allclose(read_state(fdm), expected, atol=1e-9)


def test_forces_and_moments_at_a_general_state(jsbsim_root, airframe, trim):
    """Every coefficient at once: sideslip, all three rates, all surfaces, wind."""
    state = trim[0].replace(vel_body=jnp.array([9.5, 1.2, 1.6]),
                            euler=jnp.array([0.3, 0.1, 0.5]),
                            rates=jnp.array([0.4, -0.3, 0.25]))
    surfaces = np.array([-0.1, 0.08, -0.06])
    wind_ned = np.array([0.7, -0.4, -1.3])
    fdm = start_jsbsim(jsbsim_root, state, surfaces, wind_ned=tuple(wind_ned))
    fdm.suspend_integration()
    fdm.run()  # the wind and surfaces into the forces, no time step
    force = np.array([fdm[f"forces/fb{c}-aero-lbs"] for c in "xyz"]) * LBF
    moment = np.array([fdm[f"moments/{c}-aero-lbsft"] for c in "lmn"]) * LBF * FT
    c_bn = np.asarray(body_to_ned(state.euler)).T
    vel_air = np.asarray(state.vel_body) - c_bn @ wind_ned
    ours_f, ours_m, _ = aero_forces_moments(airframe, jnp.asarray(vel_air),
                                            state.rates, 0.0, jnp.asarray(surfaces))
    np.testing.assert_allclose(force, np.asarray(ours_f), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(moment, np.asarray(ours_m), rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("wind_down", [0.0, -1.0], ids=["still-air", "updraft"])
def test_trimmed_glide_30s(jsbsim_root, airframe, trim, wind_down):
    """30 s from the 10 m/s trim: position < 1 cm, attitude < 0.01 deg."""
    state, surfaces = trim
    rows = np.tile(surfaces, (30, 1))
    pos, att, _, ours = trajectory_errors(jsbsim_root, airframe, state, rows, 1.0,
                                          wind_down)
    assert np.all(np.isfinite(ours))
    assert np.max(pos) < POSITION_TOL, f"position error {pos} m"
    assert np.max(att) < ATTITUDE_TOL, f"attitude error {att} deg"


def test_aileron_rudder_doublet_10s(jsbsim_root, airframe, trim):
    """Aileron then rudder doublet from trim: body rates within 0.1 deg/s."""
    state, surfaces = trim
    dt = 0.1
    rows = doublet_rows(surfaces, dt)
    pos, att, rates, ours = trajectory_errors(jsbsim_root, airframe, state, rows, dt)
    assert np.degrees(np.abs(ours[:, 3, 0]).max()) > 5.0  # the doublet does roll it
    assert np.max(rates) < RATE_TOL, (
        f"rate error {rates} deg/s (position {pos} m, attitude {att} deg)")
