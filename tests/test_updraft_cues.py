"""The updraft (paper eq. 5) and the 12 cues (section 2.4, Table 4).

Expected values come from eq. 5 and the cue definitions of docs/conventions.md,
evaluated here with an own rotation matrix, never from glider_jax's cue code.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import glider_jax
from glider_jax import CUE_NAMES, EnvParams, GaussianUpdraft, SoaringEnv
from glider_jax.airframe import Airframe
from glider_jax.cues import cues_si
from glider_jax.dynamics import flight_derivative
from glider_jax.env import EnvState
from glider_jax.state import FlightState
from glider_jax.updraft import UniformWind

pytestmark = pytest.mark.usefixtures("x64_module")

DEG = math.pi / 180.0
T0 = jnp.zeros(())
SPAN = Airframe().span


def test_cue_order():
    assert CUE_NAMES == ("p", "q", "r", "V_h", "V_a", "alpha", "beta", "theta",
                         "roll", "a_w", "V_w", "tau")
    assert glider_jax.NUM_CUES == 12 and len(glider_jax.CUE_UNITS) == 12


def test_gaussian_updraft_is_eq5(ref):
    """V_w = w0 exp(-r^2 / 2500) (paper eq. 5), also with a moved centre."""
    rng = np.random.default_rng(0)
    pts = rng.uniform(-150.0, 150.0, (200, 3))
    for kwargs in ({}, {"w0": 3.5, "xc": 20.0, "yc": -40.0, "spread": 900.0}):
        field = GaussianUpdraft(**{{"xc": "x_c", "yc": "y_c"}.get(k, k): v
                                   for k, v in kwargs.items()})
        got = np.asarray(field.wind_ned(jnp.asarray(pts), T0))
        expected = ref.updraft(pts[:, 0], pts[:, 1], **kwargs)
        np.testing.assert_allclose(-got[:, 2], expected, rtol=1e-13, atol=1e-300)
        np.testing.assert_array_equal(got[:, :2], 0.0)
    core = GaussianUpdraft().wind_ned(jnp.array([0.0, 0.0, -100.0]), T0)
    assert float(-core[2]) == 8.0
    # At r = 50 m: 8 / e.
    edge = GaussianUpdraft().wind_ned(jnp.array([30.0, 40.0, -100.0]), T0)
    assert float(-edge[2]) == pytest.approx(8.0 / math.e, rel=1e-14)


def _state(pos, euler, vel_body=(10.0, 0.4, 0.6), rates=(0.1, -0.05, 0.2)):
    return FlightState(pos_ned=jnp.asarray(pos, float),
                       vel_body=jnp.asarray(vel_body, float),
                       euler=jnp.asarray(euler, float),
                       rates=jnp.asarray(rates, float))


def expected_cues(state: FlightState, ref) -> np.ndarray:
    """The 12 cues (SI) from their definitions (docs/conventions.md), independently."""
    pos, vel, euler = (np.asarray(a) for a in (state.pos_ned, state.vel_body,
                                                state.euler))
    c_nb = ref.dcm(euler)
    vel_ned = c_nb @ vel
    v_air = ref.air_velocity_body(pos, vel, euler)
    airspeed = np.linalg.norm(v_air)
    v_w = ref.updraft(pos[0], pos[1])
    # grad V_w = -2 (x, y) / 2500 V_w, so a_w = grad V_w . v_ground.
    a_w = -2.0 * v_w / 2500.0 * (pos[0] * vel_ned[0] + pos[1] * vel_ned[1])
    left, right = ref.wingtips(pos, euler, SPAN)
    tau = ref.updraft(left[0], left[1]) - ref.updraft(right[0], right[1])
    return np.array([
        *np.asarray(state.rates), -vel_ned[2], airspeed,
        math.atan2(v_air[2], v_air[0]), math.asin(v_air[1] / airspeed),
        euler[1], euler[0], a_w, v_w, tau,
    ])


@pytest.mark.parametrize("euler_deg", [(0, 0, 0), (30, 8, 120), (-50, -12, -75)])
def test_cues_match_their_definitions(ref, euler_deg):
    state = _state([-20.0, 35.0, -120.0], np.radians(euler_deg))
    got = np.asarray(cues_si(Airframe(), GaussianUpdraft(), state, T0))
    expected = expected_cues(state, ref)
    for i, name in enumerate(CUE_NAMES):
        assert got[i] == pytest.approx(expected[i], rel=1e-10, abs=1e-12), name


FLY_DT, FLY_ROWS = 0.05, 160  # s per row, rows: 8 s


@jax.jit
def fly_held(state, surfaces, field):
    """FLY_ROWS rows of ``surfaces`` held, FLY_DT s each (5 RK4 steps), in field."""
    rows = jnp.broadcast_to(surfaces, (FLY_ROWS, 3))
    return glider_jax.simulate_open_loop(state, rows, dt=FLY_DT, substeps=5,
                                         updraft=field)


@pytest.fixture(scope="module")
def straight_flight(x64_module):
    """A wings-level glide across the updraft's flank, trim surfaces held.

    Uncontrolled it banks slowly, but the path is what a_w's definition needs.
    """
    state, surfaces = glider_jax.trim_glide(10.0)
    state = state.replace(pos_ned=jnp.array([-60.0, -20.0, -100.0]))
    return fly_held(state, surfaces, GaussianUpdraft())


def test_a_w_is_the_rate_of_change_of_v_w_along_the_path(straight_flight):
    """a_w(t) = d V_w(t)/dt along the flown path (central differences, 0.05 s)."""
    traj = straight_flight
    cue = jax.jit(jax.vmap(lambda s: cues_si(Airframe(), GaussianUpdraft(), s, T0)))
    cues = np.asarray(cue(traj))
    v_w, a_w = cues[:, 10], cues[:, 9]
    fd = (v_w[2:] - v_w[:-2]) / (2 * FLY_DT)
    assert np.max(np.abs(a_w)) > 0.3  # it crosses real gradients
    np.testing.assert_allclose(a_w[1:-1], fd, atol=2e-3 * np.max(np.abs(a_w)))


@pytest.mark.parametrize("east, sign", [(10.0, 1.0), (-10.0, -1.0)])
def test_tau_sign_and_the_roll_it_causes(east, sign):
    """Heading north east of the core, the left (west) wingtip is in stronger
    lift: tau > 0, and the uncontrolled glider rolls right (p_g = tau / b);
    mirrored, tau < 0 and it rolls left. A uniform updraft of the same V_w
    gives no roll: the roll comes from the gradient."""
    state, surfaces = glider_jax.trim_glide(10.0)
    state = state.replace(pos_ned=jnp.array([0.0, east, -100.0]))
    tau = float(cues_si(Airframe(), GaussianUpdraft(), state, T0)[11])
    v_w = float(cues_si(Airframe(), GaussianUpdraft(), state, T0)[10])
    assert sign * tau > 0.0
    # The first 0.5 s (10 rows) of the held flight.
    traj = jax.tree.map(lambda a: a[:11],
                        fly_held(state, surfaces, GaussianUpdraft()))
    uniform = jax.tree.map(lambda a: a[:11],
                           fly_held(state, surfaces, UniformWind(down=-v_w)))
    roll, p = np.asarray(traj.euler[:, 0]), np.asarray(traj.rates[:, 0])
    assert sign * p[1] > 0.0 and sign * roll[-1] > 0.0
    assert abs(roll[-1]) > 1e-3  # a clear effect within 0.5 s
    assert np.max(np.abs(np.asarray(uniform.euler[:, 0]))) < 1e-9


@pytest.mark.parametrize(("north", "east", "roll_deg"),
                         [(0.0, 10.0, 0.0), (-20.0, -15.0, 25.0), (30.0, 35.0, -40.0)])
def test_rotary_gust_moments_are_the_roll_damping_of_p_g(ref, north, east,
                                                         roll_deg):
    """The updraft gradient acts as a roll rate p_g = tau / b seen by the roll
    damping: against a uniform updraft of the same V_w at the CG (same air data),
    the moments change by dL = -Cl_p (b / 2V) (tau / b) q S b and dN = -Cn_p
    (b / 2V) (tau / b) q S b, with tau, V and q = rho V^2 / 2 computed here
    (eq. 5, own wingtips) and the moments read off I dw/dt (the w x I w terms are
    the same in both fields)."""
    af = Airframe()
    state, surfaces = glider_jax.trim_glide(10.0)
    euler = state.euler.at[0].set(roll_deg * DEG)
    state = state.replace(pos_ned=jnp.array([north, east, -100.0]), euler=euler)
    pos, vel, eul = (np.asarray(a) for a in (state.pos_ned, state.vel_body,
                                              state.euler))
    v_w = float(ref.updraft(pos[0], pos[1]))
    left, right = ref.wingtips(pos, eul, af.span)
    tau = float(ref.updraft(left[0], left[1]) - ref.updraft(right[0], right[1]))
    airspeed = float(np.linalg.norm(ref.air_velocity_body(pos, vel, eul)))
    qbar_s_b = 0.5 * af.air_density * airspeed**2 * af.wing_area * af.span
    p_g_hat = (tau / af.span) * af.span / (2.0 * airspeed)
    expected_dl = -af.cl_p * p_g_hat * qbar_s_b
    expected_dn = -af.cn_p * p_g_hat * qbar_s_b

    def rate_dot(field):
        return np.asarray(flight_derivative(af, field, state, surfaces, T0)[0].rates)

    d = rate_dot(GaussianUpdraft()) - rate_dot(UniformWind(down=-v_w))
    inertia = ref.inertia(af.ixx, af.iyy, af.izz, af.ixz)
    dl, dm, dn = inertia @ d
    assert abs(tau) > 1e-2 and abs(expected_dl) > 1e-2  # not vacuous
    assert dl == pytest.approx(expected_dl, rel=1e-9)
    assert dn == pytest.approx(expected_dn, rel=1e-9)
    assert dm == pytest.approx(0.0, abs=1e-12)


def test_observation_scales_a_w_and_tau_by_100():
    env, params = SoaringEnv(), EnvParams()
    obs, state = env.reset(jax.random.PRNGKey(0), params)
    cues = np.asarray(env.cues(params, state))
    scale = np.ones(12)
    scale[[CUE_NAMES.index("a_w"), CUE_NAMES.index("tau")]] = 100.0
    np.testing.assert_allclose(np.asarray(obs), cues * scale, rtol=1e-14)
    assert abs(cues[CUE_NAMES.index("tau")]) > 1e-3  # non-trivial at the start


def test_masked_observation_shows_the_fixed_values():
    env = SoaringEnv()
    mask = glider_jax.cue_mask_from_names(["tau", "V_w", "p"])
    fixed = np.arange(12.0) * 10.0 + 0.5
    params = EnvParams(cue_mask=mask, cue_fixed=fixed)
    obs, state = env.reset(jax.random.PRNGKey(0), params)
    live, _ = env.reset(jax.random.PRNGKey(0), EnvParams())
    obs, live = np.asarray(obs), np.asarray(live)
    np.testing.assert_array_equal(mask, [1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1, 1])
    np.testing.assert_array_equal(obs[mask == 0], fixed[mask == 0])
    np.testing.assert_allclose(obs[mask == 1], live[mask == 1], rtol=1e-14)
    # (After steps too: tests/test_env_vmap_grad.py::test_batch_members_differ.)


def test_start_state_flies_the_start_airspeed_in_the_updraft():
    """Paper 2.3.4: the start's airspeed is 8 m/s (air-relative) at (-50, -50)."""
    env, params = SoaringEnv(), EnvParams()
    _, state = env.reset(jax.random.PRNGKey(0), params)
    cues = np.asarray(env.cues(params, state))
    assert cues[CUE_NAMES.index("V_a")] == pytest.approx(8.0, rel=1e-12)
    assert cues[CUE_NAMES.index("alpha")] == pytest.approx(0.0, abs=1e-12)
    assert cues[CUE_NAMES.index("V_w")] == pytest.approx(8.0 * math.exp(-2.0))
    assert isinstance(state, EnvState)
