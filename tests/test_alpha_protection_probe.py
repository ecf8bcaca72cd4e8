"""research/alpha_protection_probe.py wraps closed_loop's derivative to
add its protection: below the threshold it must be the original exactly, and
above it the original with the pitch setpoint lowered by the gain times the
excess (alpha from the body velocity in still air, independent of the probe's)."""

import importlib.util
import math
from pathlib import Path

import jax.numpy as jnp
import numpy as np

import glider_jax.closed_loop as closed_loop
from glider_jax import GaussianUpdraft
from glider_jax.airframe import Airframe
from glider_jax.state import flight_to_components
from glider_jax.trim import trim_glide

PROBE = (Path(__file__).resolve().parents[1]
         / "research/alpha_protection_probe.py")
DEG = math.pi / 180.0


def _probe():
    spec = importlib.util.spec_from_file_location("alpha_protection_probe", PROBE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _state(airspeed):
    flight, _ = trim_glide(airspeed)
    return (*flight_to_components(flight), jnp.asarray(0.01), jnp.asarray(-0.02))


def test_protection_is_the_paper_controller_below_its_threshold():
    af, field = Airframe(), GaussianUpdraft(w0=2.0)  # alpha far below 30 deg
    y, sp, t = _state(12.0), (jnp.asarray(5 * DEG), jnp.asarray(20 * DEG)), 0.3
    original = closed_loop._closed_loop_derivative_components(af, field, y, sp, t)
    protected = _probe().protected_derivative(30 * DEG, 3.0)(af, field, y, sp, t)
    np.testing.assert_array_equal(np.stack(protected), np.stack(original))


def test_protection_lowers_the_pitch_setpoint_by_gain_times_excess():
    af, field = Airframe(), GaussianUpdraft(w0=0.0)  # still air
    y, t = _state(8.0), 0.0  # a slow glide: alpha well above 2 deg
    alpha = float(jnp.arctan2(y[5], y[3]))  # vel_body (u, v, w) in still air
    gain, alpha_p = 2.0, 2 * DEG
    sp = (jnp.asarray(5 * DEG), jnp.asarray(0.0))
    lowered = (sp[0] - gain * (alpha - alpha_p), sp[1])
    expected = closed_loop._closed_loop_derivative_components(af, field, y, lowered, t)
    protected = _probe().protected_derivative(alpha_p, gain)(af, field, y, sp, t)
    np.testing.assert_allclose(np.stack(protected), np.stack(expected), rtol=1e-5,
                               atol=1e-7)
