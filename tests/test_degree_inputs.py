"""Degrees at the edge: make_env_params's ``*_deg`` inputs are checked, and named
in the error, in degrees (the unit the caller used), before anything runs."""

from __future__ import annotations

import math

import pytest

from glider_jax import make_env_params
from glider_jax.env_params import DEGREE_RANGES


@pytest.mark.parametrize(("name", "bad", "shown"), [
    ("start_heading_deg", 400.0, "[-360, 360]"),
    ("start_heading_spread_deg", 190.0, "[0, 180]"),
    ("roll_limit_deg", 75.0, "(0, 60]"),
    ("pitch_limit_deg", 0.0, "(0, 10]"),
    ("max_alpha_deg", 25.0, "(0, 20]"),
])
def test_bad_degrees_are_named_in_degrees(name, bad, shown):
    with pytest.raises(ValueError) as err:
        make_env_params(**{name: bad})
    text = str(err.value)
    assert f"EnvParams.{name} = {bad:g}" in text and shown in text, text


def test_every_degree_range_converts_to_the_radian_field():
    for name, (_low, high, _) in DEGREE_RANGES.items():
        params = make_env_params(**{f"{name}_deg": high})
        assert getattr(params, name) == pytest.approx(math.radians(high))
