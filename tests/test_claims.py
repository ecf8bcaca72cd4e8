"""The paper's claims put to the bootstrap (sweeps.analysis.claims): verdicts on
constructed groups whose truth is known, the paired bootstrap's pairing, and
the agents-to-separate rule against simulated intervals."""

from __future__ import annotations

import numpy as np
import pytest

from sweeps.analysis import claims
from sweeps.analysis.intervals import mean_interval, rank_probabilities

NINE = ("tau+V_w", "tau+a_w", "tau", "a_w", "tau+p", "tau+theta", "a_w+V_a",
        "a_w+q", "a_w+roll")


def _groups(means: dict[str, float], n: int = 24, sd: float = 100.0, seed=0):
    rng = np.random.default_rng(seed)
    return {g: m + rng.normal(0.0, sd, n) for g, m in means.items()}


def test_the_papers_order_holds_when_the_sets_are_far_apart():
    means = {g: 5000.0 - 300.0 * k for k, g in enumerate(NINE)}
    verdicts = {c["claim"]: c["verdict"]
                for c in claims.s4_claims(_groups(means), seed=1)}
    assert all(v == "holds" for v in verdicts.values()), verdicts


def test_the_papers_order_fails_when_reversed_and_is_unresolved_when_tied():
    reversed_means = {g: 3000.0 + 300.0 * k for k, g in enumerate(NINE)}
    out = claims.s4_claims(_groups(reversed_means), seed=1)
    assert out[0]["verdict"] == "fails" and out[0]["probability"] == 0.0
    same = np.random.default_rng(2).normal(5000.0, 100.0, 9)
    tied = claims.s4_claims(dict.fromkeys(NINE, same), seed=2)
    first = tied[0]  # the same agents in every set: 1 in 9 by symmetry
    assert first["verdict"] == "unresolved"
    assert first["probability"] == pytest.approx(1 / 9, abs=0.08)


def test_ranks_are_a_permutation_and_agree_with_rank_probabilities():
    groups = _groups({g: 5000.0 + 10.0 * k for k, g in enumerate(NINE)}, n=9)
    draws = claims.independent_draws(groups, seed=3)
    r = np.stack(list(claims.ranks(draws).values()))
    assert (np.sort(r, axis=0) == np.arange(1, 10)[:, None]).all()
    probs = rank_probabilities(groups, seed=3)
    for g, rank in claims.ranks(draws).items():
        share = np.bincount(rank - 1, minlength=9) / rank.size
        np.testing.assert_allclose(share, probs[g], atol=1e-12)


def test_paired_draws_resample_the_seeds_together():
    """Two settings that differ by a constant on every seed keep that order in
    every resample, however wide the seeds spread; unpaired they would not."""
    base = [100.0, 9000.0, 3000.0, 6000.0, 50.0]
    draws = claims.paired_draws({"a": base, "b": [v + 1.0 for v in base]}, seed=4)
    np.testing.assert_allclose(draws["b"] - draws["a"], 1.0)


def test_masking_claims_name_the_most_harmful_losses():
    cues = ("a_w", "p", "tau", "q", "r", "V_h")
    s1 = {"all live": [6000.0] * 5}
    s1.update({c: [1000.0 + 500 * k + j for j in range(5)]
               for k, c in enumerate(cues)})
    s2 = {"none": [500.0] * 5, "a_w": [4000.0] * 5, "tau": [3900.0] * 5,
          "q": [1000.0] * 5}
    out = claims.masking_claims({"agents": list(range(5)), "s1_missing": s1,
                                 "s2_single": s2}, seed=5)
    assert [c["verdict"] for c in out] == ["holds"] * 5


def test_agents_to_separate_is_where_simulated_intervals_part():
    """At the rule's n, 95 % intervals of two normal sets d apart mostly do not
    overlap; at a quarter of it they mostly do."""
    d, s = 100.0, 150.0
    n = claims.agents_to_separate(d, s, s)
    assert n == int(np.ceil((1.959964 * 2 * s / d) ** 2))
    rng = np.random.default_rng(6)

    def parted(k: int) -> float:
        hits = 0
        for i in range(200):
            a = mean_interval(rng.normal(d, s, k), seed=i, resamples=1000)
            b = mean_interval(rng.normal(0.0, s, k), seed=i + 1, resamples=1000)
            hits += a[1] > b[2]
        return hits / 200

    assert parted(n) > 0.35 and parted(max(2, n // 4)) < 0.1
    assert claims.agents_to_separate(0.0, s, s) == float("inf")


def test_verdict_thresholds():
    assert claims.verdict(0.95) == "holds" and claims.verdict(0.05) == "fails"
    assert claims.verdict(0.5) == "unresolved"
