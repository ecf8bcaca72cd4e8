"""B1's numbers from results.csv: per cue set the agents' eight-start mean R, the
pair matrix, leave-one-out, the ranking with intervals, P(best) and what each cue
adds. Every interval and probability is a bootstrap over a set's agents (its
training starts x seeds), from an explicit seed (analysis.intervals)."""

from __future__ import annotations

import math
from collections import defaultdict

import numpy as np

from glider_jax import CUE_NAMES
from sweeps.analysis.intervals import (
    BOOTSTRAP_SEED,
    group_seed,
    mean_interval,
    rank_probabilities,
    ranked_intervals,
)
from sweeps.spec import S4_COMBOS, cue_label, full_cue_sets

#: The bootstrap's seed for every B1 interval and probability (the run's one).
SEED = BOOTSTRAP_SEED
N_CUES = len(CUE_NAMES)


#: Pairs and single cues name these first (the paper's tau + X and a_w + X).
ANCHORS = ("tau", "a_w")


def cues_of(label: str) -> frozenset[str]:
    """The cues of a results.csv label ('all', 'none' or names joined by '+')."""
    if label == "all":
        return frozenset(CUE_NAMES)
    return frozenset() if label == "none" else frozenset(label.split("+"))


def set_label(cues) -> str:
    """A cue set's name in B1's tables, whatever the order given: 'all', 'all
    but X' for eleven cues, else the names joined by '+', tau and a_w first (as
    the paper writes its pairs), the rest in CUE_NAMES order."""
    cues = frozenset(cues)
    if cues == frozenset(CUE_NAMES):
        return "all"
    if len(cues) == N_CUES - 1:
        return f"all but {next(iter(frozenset(CUE_NAMES) - cues))}"
    def key(c):
        return (ANCHORS.index(c) if c in ANCHORS else len(ANCHORS),
                CUE_NAMES.index(c))

    return cue_label(tuple(sorted(cues, key=key)))


def interval_text(r: dict) -> str:
    """A ranking entry's mean R with its 95 % interval, as the reports write it
    (J/kg; '[n < 2]' where a set has one agent)."""
    if not math.isfinite(r["low"]):
        return f"{r['mean']:,.0f} [n < 2]"
    return f"{r['mean']:,.0f} [{r['low']:,.0f}, {r['high']:,.0f}]"


def agent_means(rows: list[dict]) -> dict[str, np.ndarray]:
    """Cue set (set_label) -> each agent's mean R (J/kg) over the starts it
    flew, the agents in index order."""
    flights: dict[str, dict[int, list[float]]] = defaultdict(lambda: defaultdict(list))
    for r in rows:
        flights[set_label(cues_of(r["cues_live"]))][r["agent"]].append(r["R"])
    return {label: np.array([np.mean(per[a]) for a in sorted(per)])
            for label, per in flights.items()}


def pair_matrix(means: dict[str, np.ndarray]) -> np.ndarray:
    """(12, 12) mean R of the pair (i, j); the diagonal: cue i alone; NaN where a
    set was not trained. Rows and columns in CUE_NAMES order."""
    out = np.full((N_CUES, N_CUES), np.nan)
    for i, a in enumerate(CUE_NAMES):
        for j, b in enumerate(CUE_NAMES):
            values = means.get(set_label({a, b}))
            if values is not None:
                out[i, j] = float(np.mean(values))
    return out


def gain_matrix(pairs: np.ndarray) -> np.ndarray:
    """(12, 12) what the two cues give together beyond the better alone: R(i, j)
    minus max(R(i), R(j)), J/kg; NaN on the diagonal."""
    single = np.diag(pairs)
    out = pairs - np.maximum(single[:, None], single[None, :])
    np.fill_diagonal(out, np.nan)
    return out


def ranking(means: dict[str, np.ndarray], labels=None) -> list[dict]:
    """The sets (default: all) ranked by mean R, each with its 95 % interval."""
    labels = [set_label(s) for s in full_cue_sets()] if labels is None else labels
    return ranked_intervals({g: means[g] for g in labels if g in means}, SEED)


def leave_one_out(means: dict[str, np.ndarray]) -> list[dict]:
    """Per cue: the mean R and interval of all cues but it, lowest first (the
    cue whose loss costs most first), with the loss against all 12 (J/kg)."""
    everything = float(np.mean(means["all"])) if "all" in means else np.nan
    out = []
    for cue in CUE_NAMES:
        label = set_label(set(CUE_NAMES) - {cue})
        if label not in means:
            continue
        mean, low, high = mean_interval(means[label], group_seed(SEED, label))
        out.append({"cue": cue, "mean": mean, "low": low, "high": high,
                    "loss": everything - mean})
    return sorted(out, key=lambda r: r["mean"])


def pair_labels() -> list[str]:
    """The 66 pairs' labels."""
    return [set_label(s) for s in full_cue_sets() if len(s) == 2]


def best_pair(means: dict[str, np.ndarray]) -> dict:
    """The pair with the highest mean R, the runner-up, the margin (J/kg) and
    P(best among the pairs)."""
    pairs = {p: means[p] for p in pair_labels() if p in means}
    ranked = ranking(pairs, list(pairs))
    probs = rank_probabilities(pairs, SEED)
    first, second = ranked[0], ranked[1] if len(ranked) > 1 else None
    return {"pair": first["group"], "mean": first["mean"], "low": first["low"],
            "high": first["high"], "p_best": float(probs[first["group"]][0]),
            "runner_up": second and second["group"],
            "margin": second and first["mean"] - second["mean"],
            "p_best_by_pair": {p: float(v[0]) for p, v in probs.items()}}


def paper_s4_checks(means: dict[str, np.ndarray]) -> dict:
    """The paper's S4 order (tau + V_w, then tau + a_w, then tau) among its nine
    retrained sets in B1's agents: each set's rank and P(it holds that rank)."""
    nine = {set_label(c): means[set_label(c)] for c in S4_COMBOS
            if set_label(c) in means}
    probs = rank_probabilities(nine, SEED)
    ranked = ranking(nine, list(nine))
    order = [r["group"] for r in ranked]
    claims = []
    for k, label in enumerate(("tau+V_w", "tau+a_w", "tau")):
        if label in nine and k < len(nine):
            claims.append({"set": label, "paper_rank": k + 1,
                           "rank": order.index(label) + 1,
                           "p_rank": float(probs[label][k])})
    return {"ranked": ranked, "claims": claims}


def summary(rows: list[dict], optimum_mean: float) -> dict:
    """Everything the report and figures show, JSON-ready."""
    means = agent_means(rows)
    pairs = pair_matrix(means)
    return {"n_agents": {g: int(len(v)) for g, v in means.items()},
            "set_means": {g: float(np.mean(v)) for g, v in means.items()},
            "ranking": ranking(means),
            "singles": ranking(means, [c for c in CUE_NAMES if c in means]),
            "pair_matrix": pairs.tolist(),
            "gain_matrix": gain_matrix(pairs).tolist(),
            "leave_one_out": leave_one_out(means), "best_pair": best_pair(means),
            "paper_s4": paper_s4_checks(means), "optimum_mean": optimum_mean}
