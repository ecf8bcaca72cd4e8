"""Step responses of the attitude controller (paper eq. 4, Table 3 gains).

From the still-air wings-level trim at 10 m/s (controller integrals zero), the
setpoints jump to a 45 deg roll (pitch held at the trim pitch) or to the trim
pitch + 5 deg (wings level); closed_loop.hold_setpoints flies 30 s at the
default 0.02 s RK4 step, sampled every 0.1 s. Settling time: the time after which
the angle stays within 2 % of the step of the setpoint (0.9 deg for the roll step,
0.1 deg for the pitch step); the +-1 deg figure is printed too. Overshoot: the
peak beyond the setpoint, in % of the step. docs/controller.md tabulates the
figures printed here; the tests pin them within 10 % (or one 0.1 s sample, where
10 % is less), and the gains to the paper's Table 3 (Zheng et al.).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import glider_jax
from glider_jax.airframe import Airframe
from glider_jax.closed_loop import hold_setpoints
from glider_jax.controller import attitude_control
from glider_jax.env_params import DEFAULT_PHYSICS_STEP
from glider_jax.updraft import StillAir

pytestmark = pytest.mark.usefixtures("x64_module")

DEG = math.pi / 180.0
SAMPLE = 0.1  # s
DURATION = 30.0  # s
BAND = 0.02  # settling band, fraction of the step

#: Paper Table 3 (Zheng et al.): (Kp, Ki, Kf) of the pitch (theta) and roll loops.
TABLE3 = {"pitch": (2.00, 1.50, 0.30), "roll": (0.80, 0.60, 0.15)}
#: docs/controller.md, step responses: 90 % rise (s), overshoot (%), 2 % settling
#: (s).
DOC_ROLL = {"rise_90pct_s": 2.5, "overshoot_pct": 29.6, "settle_2pct_s": 13.1}
DOC_PITCH = {"rise_90pct_s": 0.5, "overshoot_pct": 17.0, "settle_2pct_s": 3.4}


def assert_near_doc(m: dict[str, float], doc: dict[str, float]) -> None:
    """Each figure within 10 % of docs/controller.md; times also within one
    sample, where 10 % of the figure is less than the 0.1 s sampling."""
    for name, value in doc.items():
        tol = 0.10 * value
        if name.endswith("_s"):
            tol = max(tol, SAMPLE + 1e-9)
        assert abs(m[name] - value) <= tol, (name, m[name], value, tol)


def _respond(setpoints):
    """Euler angles (N + 1, 3) and airspeed (N + 1,) every SAMPLE s from trim."""
    af, field = Airframe(), StillAir()
    start, _ = glider_jax.trim_glide(10.0)
    substeps = int(round(SAMPLE / DEFAULT_PHYSICS_STEP))

    def chunk(carry, i):
        flight, integral = carry
        flight, integral = hold_setpoints(
            af, field, flight, integral, i * SAMPLE, setpoints,
            dt=SAMPLE / substeps, substeps=substeps)
        return (flight, integral), (flight.euler, jnp.linalg.norm(flight.vel_body))

    n = int(round(DURATION / SAMPLE))
    _, (euler, speed) = jax.lax.scan(chunk, (start, jnp.zeros(2)), jnp.arange(n))
    euler = jnp.concatenate([start.euler[None], euler])
    speed = jnp.concatenate([jnp.linalg.norm(start.vel_body)[None], speed])
    return euler, speed


respond = jax.jit(_respond)


def step_metrics(y: np.ndarray, y0: float, target: float) -> dict[str, float]:
    """Overshoot (%), 2 % and +-1 deg settling times (s), final error (deg)."""
    step = target - y0
    t = np.arange(len(y)) * SAMPLE
    peak = np.max((y - target) * np.sign(step))

    def settling(band: float) -> float:
        outside = np.nonzero(np.abs(y - target) > band)[0]
        return 0.0 if outside.size == 0 else float(t[outside[-1]] + SAMPLE)

    rise = np.nonzero((y - y0) / step >= 0.9)[0]
    return {
        "overshoot_pct": float(max(peak, 0.0) / abs(step) * 100.0),
        "settle_2pct_s": settling(BAND * abs(step)),
        "settle_1deg_s": settling(1.0),
        "rise_90pct_s": float(t[rise[0]]) if rise.size else math.inf,
        "final_error_deg": float(abs(y[-1] - target)),
    }


@pytest.fixture(scope="module")
def trim_pitch(x64_module):
    """Pitch of the 10 m/s trim, deg."""
    return float(glider_jax.trim_glide(10.0)[0].euler[1]) / DEG


@pytest.fixture(scope="module")
def roll_step(trim_pitch):
    """Response to a 45 deg roll setpoint, pitch held at the trim pitch."""
    euler, speed = respond(jnp.array([trim_pitch * DEG, 45.0 * DEG]))
    return np.degrees(np.asarray(euler)), np.asarray(speed)


@pytest.fixture(scope="module")
def pitch_step(trim_pitch):
    """Response to the trim pitch + 5 deg, wings level."""
    euler, speed = respond(jnp.array([(trim_pitch + 5.0) * DEG, 0.0]))
    return np.degrees(np.asarray(euler)), np.asarray(speed)


def _report(name, m, extra=""):
    print(f"{name}: overshoot {m['overshoot_pct']:.1f} %, 90 % rise "
          f"{m['rise_90pct_s']:.1f} s, settling {m['settle_2pct_s']:.1f} s (2 %), "
          f"{m['settle_1deg_s']:.1f} s (+-1 deg), final error "
          f"{m['final_error_deg']:.3f} deg{extra}")


def test_roll_step_45_deg(roll_step, trim_pitch):
    """The roll settles to 45 deg with bounded overshoot and no offset."""
    euler, speed = roll_step
    m = step_metrics(euler[:, 0], 0.0, 45.0)
    pitch_dip = np.max(np.abs(euler[:, 1] - trim_pitch))
    _report("roll 45 deg", m, f"; pitch excursion {pitch_dip:.1f} deg, airspeed "
            f"{speed.min():.1f}-{speed.max():.1f} m/s")
    assert_near_doc(m, DOC_ROLL)
    assert m["final_error_deg"] < 0.1
    # The pitch loop holds the pitch through the turn entry, back to trim.
    assert abs(euler[-1, 1] - trim_pitch) < 0.1
    assert pitch_dip < 15.0


def test_pitch_step_5_deg(pitch_step, trim_pitch):
    """The pitch settles 5 deg up within 10 s; the wings stay level."""
    euler, speed = pitch_step
    m = step_metrics(euler[:, 1], trim_pitch, trim_pitch + 5.0)
    _report("pitch +5 deg", m, f"; airspeed {speed[0]:.1f} -> {speed[-1]:.2f} m/s")
    assert_near_doc(m, DOC_PITCH)
    assert m["final_error_deg"] < 0.02
    assert np.max(np.abs(euler[:, 0])) < 1e-6
    # Holding a higher pitch slows the glide (the phugoid is held off).
    assert 7.5 < speed[-1] < 9.0


def test_gains_are_the_papers_table_3():
    af = Airframe()
    assert (af.pitch_kp, af.pitch_ki, af.pitch_kf) == TABLE3["pitch"]
    assert (af.roll_kp, af.roll_ki, af.roll_kf) == TABLE3["roll"]


def test_control_law_uses_table_3():
    """Eq. 4 by hand with Table 3's gains: u = Kp e + Ki int(e) - Kf omega, the
    aileron da = u_phi and the elevator de = de_trim - u_theta, each term alone
    (errors, integrals and rates small enough that nothing saturates)."""
    af = Airframe()
    (pkp, pki, pkf), (rkp, rki, rkf) = TABLE3["pitch"], TABLE3["roll"]
    euler = jnp.array([0.0, 0.05, 0.0])
    v = jnp.asarray(12.0)

    def surfaces(e_theta=0.0, e_phi=0.0, i_theta=0.0, i_phi=0.0, p=0.0, q=0.0):
        setpoints = jnp.array([0.05 + e_theta, e_phi])
        rates = jnp.array([p, q, 0.0])
        out = attitude_control(af, euler, rates, v, setpoints,
                               jnp.array([i_theta, i_phi]))
        return np.asarray(out)

    de_trim = surfaces()[0]
    assert surfaces()[1] == 0.0 and surfaces()[2] == 0.0
    x = 0.02
    cases = [({"e_phi": x}, 1, rkp * x), ({"i_phi": x}, 1, rki * x),
             ({"p": x}, 1, -rkf * x), ({"e_theta": x}, 0, de_trim - pkp * x),
             ({"i_theta": x}, 0, de_trim - pki * x), ({"q": x}, 0,
                                                      de_trim + pkf * x)]
    for kwargs, axis, expected in cases:
        assert surfaces(**kwargs)[axis] == pytest.approx(expected, rel=1e-12,
                                                         abs=1e-15), kwargs


def test_metrics_helper_on_a_known_response():
    """step_metrics on a first-order lag: no overshoot, 2 % settling at 4 tau."""
    t = np.arange(0.0, 30.0 + SAMPLE / 2, SAMPLE)
    y = 10.0 * (1.0 - np.exp(-t / 2.0))
    m = step_metrics(y, 0.0, 10.0)
    assert m["overshoot_pct"] == 0.0
    assert m["settle_2pct_s"] == pytest.approx(2.0 * math.log(50.0), abs=SAMPLE)
    assert m["rise_90pct_s"] == pytest.approx(2.0 * math.log(10.0), abs=SAMPLE)
