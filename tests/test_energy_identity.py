"""Energy identity: d(g h + |v_ground|^2 / 2)/dt = F_aero . v_ground / m.

Gravity does work -m g . v, which cancels the potential term, and the body-frame
transport term omega x v is normal to v; so along any trajectory the specific
energy changes only by the aerodynamic power. The test flies open loop with
doublets through the Gaussian updraft (float64), recomputes the air-relative
velocity and the rotary-gust roll rate itself (eq. 5, its own rotation matrix),
takes F_aero from glider_jax.aerodynamics, and compares Simpson's integral of the
power over each pair of samples with the energy change.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import glider_jax
from glider_jax.aerodynamics import aero_forces_moments
from glider_jax.airframe import Airframe

pytestmark = pytest.mark.usefixtures("x64_module")

DT = 0.01  # s between samples (one RK4 step each)
DURATION = 12.0  # s
#: |energy change - integrated power| allowed per pair of samples, J/kg. The
#: energy changes by up to 1.7 J/kg over a pair (85 W/kg in the core); RK4's and
#: Simpson's errors are O(dt^5) per pair: measured 2.0e-7 J/kg at dt = 0.01 s and
#: 6.3e-9 J/kg at 0.005 s, largest just after a doublet switch.
TOLERANCE = 1e-6


def doublet_surfaces(trim_surfaces: np.ndarray, ref, dt: float) -> np.ndarray:
    """(T, 3) surfaces: trim plus elevator, aileron and rudder doublets.

    Each doublet is +d for 1 s then -d for 1 s; the switches fall on even sample
    indices so that each Simpson pair sees constant surfaces.
    """
    n = int(round(DURATION / dt))
    rows = np.tile(np.asarray(trim_surfaces), (n, 1))
    per_s = int(round(1.0 / dt))
    for axis, start, size in ((0, 1, 3.0), (1, 4, 6.0), (2, 7, 8.0)):
        rows[start * per_s:(start + 1) * per_s, axis] += size * ref.DEG
        rows[(start + 1) * per_s:(start + 2) * per_s, axis] -= size * ref.DEG
    return rows


def fly_doublets(ref, dt: float):
    """Trajectory from the 10 m/s trim, 25 m south-west of the updraft core.

    The trim's air-relative velocity is kept: the ground velocity is it plus the
    updraft's wind, so the flight starts without an alpha jump. One RK4 step of
    ``dt`` per sample. Returns (trajectory, surfaces (T, 3)).
    """
    state, trim_surfaces = glider_jax.trim_glide(10.0)
    pos = jnp.array([-25.0, -15.0, -100.0])
    wind_body = state.vel_body - ref.air_velocity_body(pos, state.vel_body,
                                                       state.euler)
    state = state.replace(pos_ned=pos, vel_body=state.vel_body + wind_body)
    rows = doublet_surfaces(trim_surfaces, ref, dt)
    run = jax.jit(lambda s, u: glider_jax.simulate_open_loop(
        s, u, dt=dt, updraft=glider_jax.GaussianUpdraft(), substeps=1))
    return run(state, jnp.asarray(rows)), rows


@pytest.fixture(scope="module")
def flight(x64_module, ref):
    """The doublet flight at DT."""
    return fly_doublets(ref, DT)


def specific_energy(traj, ref) -> np.ndarray:
    """g h + |v_ground|^2 / 2 (J/kg) at each sample."""
    h = -np.asarray(traj.pos_ned[:, 2])
    v = np.asarray(traj.vel_body)
    return ref.G * h + 0.5 * np.sum(v * v, axis=1)


def aero_power(traj, rows, ref, *, wind: bool = True, right: bool = False):
    """F_aero . v_ground / m (W/kg) with row k's surfaces, at sample k (or k + 1).

    ``right`` evaluates row k at the end of its interval, sample k + 1.
    """
    sl = slice(1, None) if right else slice(0, -1)
    arrays = (traj.pos_ned[sl], traj.vel_body[sl], traj.euler[sl], traj.rates[sl])
    if wind not in _POWER:
        _POWER[wind] = _power(ref, wind)
    return np.asarray(_POWER[wind](*arrays, jnp.asarray(rows)))


_POWER = {}


def _power(ref, wind: bool):
    """Jitted power of samples (pos, vel, euler, rates, surfaces), W/kg."""
    af = Airframe()

    def power(pos, vel, euler, rates, surfaces):
        if wind:
            v_air = ref.air_velocity_body(pos, vel, euler)
            left_tip, right_tip = ref.wingtips(pos, euler, af.span)
            tau = (ref.updraft(left_tip[:, 0], left_tip[:, 1])
                   - ref.updraft(right_tip[:, 0], right_tip[:, 1]))
        else:
            v_air, tau = vel, jnp.zeros(pos.shape[0], pos.dtype)
        force = aero_forces_moments(af, v_air, rates, tau / af.span, surfaces)[0]
        return jnp.sum(force * vel, axis=1) / af.mass

    return jax.jit(power)


def residuals(traj, rows, ref, *, wind: bool = True, dt: float = DT):
    """Energy change minus Simpson's integral of the power, per sample pair.

    Over a pair (2j, 2j+2) rows 2j and 2j+1 are equal, so the three Simpson
    points are P(t_2j; row 2j), P(t_2j+1; row 2j+1), P(t_2j+2; row 2j+1).
    Returns (residual, energy change) per pair.
    """
    energy = specific_energy(traj, ref)
    left = aero_power(traj, rows, ref, wind=wind)
    right = aero_power(traj, rows, ref, wind=wind, right=True)
    k = np.arange(0, len(rows) - 1, 2)
    integral = dt / 3.0 * (left[k] + 4.0 * left[k + 1] + right[k + 1])
    change = energy[k + 2] - energy[k]
    return change - integral, change


def test_flight_crosses_the_updraft(flight, ref):
    """The trajectory sees real updraft (so the wind terms matter)."""
    traj, _ = flight
    w = ref.updraft(np.asarray(traj.pos_ned[:, 0]), np.asarray(traj.pos_ned[:, 1]))
    assert w.min() > 0.5 and w.max() > 6.0
    assert np.all(np.isfinite(np.asarray(traj.vel_body)))


def test_energy_change_equals_aerodynamic_work(flight, ref):
    """Simpson's integral of F_aero . v / m matches the change of g h + v^2/2."""
    residual, change = residuals(*flight, ref)
    print(f"max |dE| per pair {np.max(np.abs(change)):.3e} J/kg, "
          f"max residual {np.max(np.abs(residual)):.3e} J/kg")
    assert np.max(np.abs(change)) > 1e-2  # the energy really changes
    assert np.max(np.abs(residual)) < TOLERANCE


def test_identity_needs_the_wind(flight, ref):
    """Control: ignoring the updraft in F_aero breaks the identity by far."""
    residual, _ = residuals(*flight, ref, wind=False)
    print(f"max residual without wind {np.max(np.abs(residual)):.3e} J/kg")
    assert np.max(np.abs(residual)) > 1e4 * TOLERANCE


def test_residual_vanishes_as_dt_to_the_fifth(flight, ref):
    """Halving the step cuts the residual ~32x: the identity holds in the limit."""
    coarse = np.max(np.abs(residuals(*flight, ref)[0]))
    fine = np.max(np.abs(residuals(*fly_doublets(ref, DT / 2), ref, dt=DT / 2)[0]))
    print(f"max residual {coarse:.3e} J/kg at {DT} s, {fine:.3e} at {DT / 2} s")
    assert fine < coarse / 16.0
