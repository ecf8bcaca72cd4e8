"""Bootstrap intervals of the study's group means: nominal coverage on synthetic
data with a known mean, ranking separation and P(best) on constructed groups."""

from __future__ import annotations

import numpy as np
import pytest

from sweeps.analysis.intervals import (
    _t_quantile,
    mean_interval,
    probability_best,
    ranked_intervals,
)


@pytest.mark.parametrize(("dof", "exact"), [(2, 4.303), (8, 2.306), (26, 2.056)])
def test_t_quantile_against_the_table(dof, exact):
    """Student's t 0.975 quantiles from the published table, within 3 %."""
    assert _t_quantile(0.975, dof) == pytest.approx(exact, rel=0.03)


@pytest.mark.parametrize("n", [9, 27])
def test_intervals_cover_a_known_mean_at_the_nominal_rate(n):
    """1,000 samples of n agents from N(5, 2^2): the 95 % intervals cover 5 in
    92-97 % of them (binomial sd 0.7 %; the plain percentile interval gives
    about 90 % at n = 9)."""
    rng = np.random.default_rng(n)
    hits = sum(lo <= 5.0 <= hi for lo, hi in (
        mean_interval(rng.normal(5.0, 2.0, n), seed=i, resamples=2000)[1:]
        for i in range(1000)))
    assert 0.92 <= hits / 1000 <= 0.97


def test_ranking_separation_and_probability_best():
    rng = np.random.default_rng(0)
    spread = rng.normal(0.0, 100.0, 9)
    groups = {"low": 1000.0 + spread, "high": 5000.0 + spread,
              "near_high": 4990.0 + spread[::-1]}  # 10 J/kg below, same spread
    rows = ranked_intervals(groups, seed=1)
    assert [r["group"] for r in rows][2] == "low"
    assert rows[1]["separated_from_next"] is True  # the second from "low"
    assert rows[0]["separated_from_next"] is False  # high ~ near_high
    assert rows[2]["separated_from_next"] is None
    p = probability_best(groups, seed=2)
    assert p["low"] == 0.0 and sum(p.values()) == pytest.approx(1.0)
    assert 0.2 < p["high"] < 0.8
    same = probability_best({"a": np.arange(9.0), "b": np.arange(9.0)}, seed=3)
    assert same["a"] == pytest.approx(0.5, abs=0.1)


def test_interval_of_too_few_values_is_undefined():
    m, lo, hi = mean_interval([3.0], seed=0)
    assert m == 3.0 and np.isnan(lo) and np.isnan(hi)
