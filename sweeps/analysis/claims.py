"""The paper's claims about its study, each put to the bootstrap.

A claim is a statement about the groups' means ("tau + V_w has the highest mean
of the nine S4 sets"). Its probability is the share of bootstrap resamples in
which it holds: S4's agents are resampled per set, independently (every agent
belongs to one set); S1's and S2's values are the S0 seeds' and every cue
setting is flown on every seed, so their seeds are resampled together (a
paired bootstrap). The verdict: "holds" at 0.95 or more, "fails" at 0.05 or
less, "unresolved" between: more agents would settle it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from statistics import NormalDist

import numpy as np

from sweeps.analysis import paper_numbers as paper
from sweeps.analysis.intervals import RESAMPLES, independent_draws

#: A claim's probability at or above which it holds (at or below 1 - this: fails).
HOLDS_AT = 0.95
#: The draws of every group: name -> (resamples,) means.
Draws = dict[str, np.ndarray]


def paired_draws(table: dict[str, list[float]], seed: int,
                 resamples: int = RESAMPLES) -> Draws:
    """Bootstrap means of per-seed values, (n_seeds,) per setting, the seeds
    resampled together for every setting."""
    names = list(table)
    values = np.array([table[n] for n in names], float)  # (settings, seeds)
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, values.shape[1], size=(resamples, values.shape[1]))
    means = np.nanmean(values[:, idx], axis=2)  # (settings, resamples)
    return dict(zip(names, means, strict=True))


def ranks(draws: Draws) -> dict[str, np.ndarray]:
    """Each group's rank (1 = the highest mean) in every resample."""
    names = list(draws)
    stacked = np.stack([draws[n] for n in names])
    order = np.argsort(-stacked, axis=0, kind="stable")
    rank = np.empty_like(order)
    np.put_along_axis(rank, order, np.arange(len(names))[:, None], axis=0)
    return {n: rank[i] + 1 for i, n in enumerate(names)}


def verdict(probability: float) -> str:
    """'holds', 'fails' or 'unresolved' (module docstring)."""
    if probability >= HOLDS_AT:
        return "holds"
    return "fails" if probability <= 1.0 - HOLDS_AT else "unresolved"


def _claim(text: str, source: str, draws: Draws,
           test: Callable[[dict[str, np.ndarray]], np.ndarray]) -> dict:
    """One claim: its text, where the paper makes it, P and the verdict."""
    p = float(np.mean(test(ranks(draws))))
    return {"claim": text, "source": source, "probability": p, "verdict": verdict(p)}


def _updraft_only(label: str) -> bool:
    return set(label.split("+")) <= {"tau", "V_w", "a_w"}


def s4_claims(groups: dict[str, np.ndarray], seed: int) -> list[dict]:
    """The paper's S4 claims (section 3.3.2) on the retrained sets' agents."""
    draws = independent_draws(groups, seed)
    first, second, third = paper.S4_RANKING_TOP
    needed = {first, second, third}
    if not needed <= set(draws):
        return []
    top3 = lambda r: np.sum([r[n] <= 3 for n in r if _updraft_only(n)],  # noqa: E731
                            axis=0) == 3
    src = "section 3.3.2, Fig. 16"
    return [
        _claim(f"{first} has the highest mean of the {len(draws)} sets", src, draws,
               lambda r: r[first] == 1),
        _claim(f"{second} ranks second", src, draws, lambda r: r[second] == 2),
        _claim(f"{third} ranks third", src, draws, lambda r: r[third] == 3),
        _claim(f"{third} alone ranks below {first} and {second}", src, draws,
               lambda r: (r[third] > r[first]) & (r[third] > r[second])),
        _claim("the three best sets hold updraft cues only (tau, V_w, a_w)", src,
               draws, top3),
    ]


def masking_claims(by_seed: dict, seed: int) -> list[dict]:
    """The paper's S1 and S2 claims (sections 3.1, 3.2) on every S0 seed's
    masking R: a_w, p and tau the most harmful to lose; a_w and tau the two
    single cues that guide soaring."""
    if len(by_seed.get("agents", [])) < 2:
        return []
    s1 = {k: v for k, v in by_seed["s1_missing"].items() if k != "all live"}
    s2 = {k: v for k, v in by_seed["s2_single"].items() if k != "none"}
    lost = {k: -np.asarray(v) for k, v in paired_draws(s1, seed).items()}
    single = paired_draws(s2, seed)
    out = []
    for cue in paper.S1_MOST_HARMFUL:
        out.append(_claim(f"losing {cue} is among the three most harmful losses "
                          "(S1)", "section 3.1, Fig. 8", lost,
                          lambda r, c=cue: r[c] <= 3))
    for cue in paper.S2_EFFECTIVE:
        out.append(_claim(f"{cue} alone is among the two best single cues (S2)",
                          "section 3.2, Fig. 10", single,
                          lambda r, c=cue: r[c] <= 2))
    return out


def agents_to_separate(difference: float, spread_a: float, spread_b: float,
                       level: float = 0.95) -> float:
    """Agents per set at which two sets' intervals would stop overlapping, given
    their difference in mean and between-agent standard deviations (J/kg):
    the normal approximation z (s_a + s_b) / sqrt(n) < difference. inf when the
    difference is zero."""
    if difference <= 0.0:
        return math.inf
    z = NormalDist().inv_cdf(1.0 - (1.0 - level) / 2.0)
    return math.ceil((z * (spread_a + spread_b) / difference) ** 2)


def adjacent_pairs(ranked: list[dict], groups: dict[str, np.ndarray]) -> list[dict]:
    """Adjacent ranks of ``ranked`` (intervals.ranked_intervals): the
    difference, each set's between-agent std and the agents a set would need."""
    out = []
    for above, below in zip(ranked, ranked[1:], strict=False):
        sa, sb = (float(np.nanstd(groups[g["group"]], ddof=1))
                  for g in (above, below))
        diff = above["mean"] - below["mean"]
        needed = agents_to_separate(diff, sa, sb)
        out.append({"above": above["group"], "below": below["group"],
                    "difference": diff, "std_above": sa, "std_below": sb,
                    "separated": above["separated_from_next"],
                    "agents_needed": needed if math.isfinite(needed) else None})
    return out
