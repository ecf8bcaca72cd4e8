"""Uncertainty of the study's numbers: bootstrap intervals over agents.

A group's values are one number per agent (e.g. the eight-start mean R of each
seed x training start). The interval is the expanded percentile bootstrap
(Hesterberg 2015, "What teachers should know about the bootstrap", section 4.1):
the plain percentile interval is too narrow for the few agents a group has (about
0.90 coverage at n = 9 for a nominal 0.95), so its tail probability is widened to
Phi(-sqrt(n / (n - 1)) t_{n-1}(1 - alpha / 2)), which restores the nominal rate
for means of small samples. Every draw flows from an explicit seed.
"""

from __future__ import annotations

import functools
import math
import zlib
from statistics import NormalDist

import numpy as np

#: Resamples per interval: the percentiles' Monte Carlo error is then ~0.5 %.
RESAMPLES = 10_000


def _t_cdf(x: float, dof: int, steps: int = 2000) -> float:
    """Student's t CDF at x >= 0 by Simpson's rule on the density."""
    c = math.gamma((dof + 1) / 2) / (math.sqrt(dof * math.pi) * math.gamma(dof / 2))
    h = x / steps
    ys = [c * (1 + (i * h) ** 2 / dof) ** (-(dof + 1) / 2) for i in range(steps + 1)]
    area = h / 3 * (ys[0] + ys[-1] + 4 * sum(ys[1:-1:2]) + 2 * sum(ys[2:-1:2]))
    return 0.5 + area


def _t_quantile(p: float, dof: int) -> float:
    """Student's t quantile for p > 0.5, by bisection on _t_cdf."""
    low, high = 0.0, 1.0
    while _t_cdf(high, dof) < p:
        high *= 2.0
    for _ in range(60):
        mid = 0.5 * (low + high)
        low, high = (mid, high) if _t_cdf(mid, dof) < p else (low, mid)
    return 0.5 * (low + high)


@functools.lru_cache(maxsize=256)
def expanded_tail(n: int, level: float = 0.95) -> float:
    """The lower tail probability the expanded percentile interval uses."""
    if n < 2:
        return (1.0 - level) / 2.0
    t = _t_quantile(1.0 - (1.0 - level) / 2.0, n - 1)
    return NormalDist().cdf(-math.sqrt(n / (n - 1)) * t)


#: The bootstrap's seed of every interval and probability a run's analysis gives.
BOOTSTRAP_SEED = 0


def group_seed(seed: int, name: str) -> int:
    """The resampling seed of the group called ``name``: the same for one set of
    agents in every table of a run, whatever else the table ranks (a stable hash
    of the name, not its position)."""
    return seed + zlib.crc32(name.encode())


def bootstrap_means(values, seed: int, resamples: int = RESAMPLES) -> np.ndarray:
    """Means of ``resamples`` resamples (with replacement) of values (n,)."""
    values = np.asarray(values, np.float64)
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, len(values), size=(resamples, len(values)))
    return values[idx].mean(axis=1)


def mean_interval(values, seed: int, level: float = 0.95,
                  resamples: int = RESAMPLES) -> tuple[float, float, float]:
    """(mean, low, high): the mean of values (n,) and its expanded percentile
    bootstrap interval at ``level``; (mean, nan, nan) for fewer than 2 values."""
    values = np.asarray(values, np.float64)
    values = values[np.isfinite(values)]
    if len(values) < 2:
        m = float(values.mean()) if len(values) else math.nan
        return m, math.nan, math.nan
    tail = expanded_tail(len(values), level)
    means = bootstrap_means(values, seed, resamples)
    low, high = np.quantile(means, [tail, 1.0 - tail])
    return float(values.mean()), float(low), float(high)


def ranked_intervals(groups: dict[str, np.ndarray], seed: int,
                     level: float = 0.95) -> list[dict]:
    """Groups ranked by mean (best first), each with its interval and whether it
    is separated from the next one down (its low above the next one's high;
    None for the last and where an interval is undefined, fewer than 2 values)."""
    rows = [{"group": g, "n": int(np.isfinite(np.asarray(v, float)).sum()),
             **dict(zip(("mean", "low", "high"),
                        mean_interval(v, group_seed(seed, g), level),
                        strict=True))}
            for g, v in groups.items()]
    rows.sort(key=lambda r: -r["mean"])
    for above, below in zip(rows, rows[1:], strict=False):
        defined = math.isfinite(above["low"]) and math.isfinite(below["high"])
        above["separated_from_next"] = (bool(above["low"] > below["high"])
                                        if defined else None)
    if rows:
        rows[-1]["separated_from_next"] = None
    return rows


def independent_draws(groups: dict[str, np.ndarray], seed: int,
                      resamples: int = RESAMPLES) -> dict[str, np.ndarray]:
    """Each group's bootstrap means (resamples,), its finite values resampled
    on their own from group_seed(seed, name): the draws of S4's probabilities
    here and of the paper's claims (sweeps.analysis.claims)."""
    out = {}
    for name, values in groups.items():
        v = np.asarray(values, float)
        out[name] = bootstrap_means(v[np.isfinite(v)], group_seed(seed, name),
                                    resamples)
    return out


def rank_probabilities(groups: dict[str, np.ndarray], seed: int,
                       resamples: int = RESAMPLES) -> dict[str, np.ndarray]:
    """P(group ranks k-th by mean), k = 0 the best, (n_groups,) per group, by
    resampling every group's agents independently ``resamples`` times."""
    names = list(groups)
    draws = independent_draws(groups, seed, resamples)
    order = np.argsort(-np.stack([draws[g] for g in names]), axis=0,
                       kind="stable")  # (rank, resample) -> group
    counts = np.stack([np.bincount(order[k], minlength=len(names))
                       for k in range(len(names))], axis=1)
    return {g: counts[i] / resamples for i, g in enumerate(names)}


def probability_best(groups: dict[str, np.ndarray], seed: int,
                     resamples: int = RESAMPLES) -> dict[str, float]:
    """P(each group has the highest mean), by resampling every group's agents
    independently ``resamples`` times."""
    probs = rank_probabilities(groups, seed, resamples)
    return {g: float(p[0]) for g, p in probs.items()}
