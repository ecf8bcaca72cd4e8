"""The study's summaries (Figs. 8, 10, 12, 13, 16 and Table 5) from tidy rows."""

from __future__ import annotations

from collections import defaultdict

import numpy as np

from glider_jax import CUE_NAMES
from sweeps.analysis import claims
from sweeps.analysis.intervals import (
    BOOTSTRAP_SEED,
    group_seed,
    mean_interval,
    rank_probabilities,
    ranked_intervals,
)
from sweeps.spec import EVAL_STARTS, cue_label, s3_pairs

N_STARTS = len(EVAL_STARTS)
MASKING_STAGES = ("S1", "S2", "S3")
#: The bootstrap's seed for the S4 intervals (every draw from an explicit seed).
INTERVAL_SEED = BOOTSTRAP_SEED


def _per_start(rows, reduce) -> dict[str, np.ndarray]:
    """Group rows by their key, then per start reduce R over fixed choices."""
    groups: dict[str, list[list[float]]] = defaultdict(
        lambda: [[] for _ in range(N_STARTS)])
    for key, row in rows:
        groups[key][row["eval_start"]].append(row["R"])
    return {k: np.array([reduce(v) if v else np.nan for v in per])
            for k, per in groups.items()}


def _validation_rank(row: dict) -> tuple[float, int]:
    """Sort key: higher validation R (sweeps.stages.select) first, then lower index."""
    return row["validation_R"], -row["agent"]


def best_s0_agent(rows: list[dict]) -> int:
    """Index of the S0 seed with the highest validation R (sweeps.stages.select)."""
    ref = [r for r in rows if r["stage"] == "S0"]
    return max(ref, key=_validation_rank)["agent"]


def s1_missing(rows: list[dict], baseline: np.ndarray) -> dict[str, np.ndarray]:
    """Fig. 8: R_avg over the five fixed values, per held cue and start."""
    out = {"all live": baseline}
    out.update(_per_start(((r["held_cue"], r) for r in rows if r["stage"] == "S1"),
                          np.mean))
    return {k: out[k] for k in ["all live", *CUE_NAMES] if k in out}


def s2_single(rows: list[dict]) -> dict[str, np.ndarray]:
    """Fig. 10: R with the best of the five fixed values, per live cue and start."""
    got = _per_start(((r["cues_live"], r) for r in rows if r["stage"] == "S2"),
                     np.max)
    return {k: got[k] for k in ["none", *CUE_NAMES] if k in got}


def s3_pairs_table(rows: list[dict]) -> dict[str, np.ndarray]:
    """Figs. 12-13: R (best fixed value) per live pair and start."""
    got = _per_start(((r["cues_live"], r) for r in rows if r["stage"] == "S3"),
                     np.max)
    labels = [cue_label(p) for p in s3_pairs()]
    return {label: got[label] for label in labels if label in got}


def table5(pairs: dict[str, np.ndarray], baseline: np.ndarray) -> dict:
    """Table 5: mean and max of R over the eight starts, tau pairs and 'all'."""
    out = {}
    for label, r in pairs.items():
        if "tau" in label.split("+"):
            other = [c for c in label.split("+") if c != "tau"][0]
            out[f"tau+{other}"] = (float(np.nanmean(r)), float(np.nanmax(r)))
    out["all"] = (float(np.nanmean(baseline)), float(np.nanmax(baseline)))
    return out


def s4_groups(rows: list[dict]) -> dict[tuple[str, tuple], dict]:
    """Fig. 16: per (combo, training start): the best seed's mean R over the
    eight starts (seed chosen by its validation R, as in S0), and the seeds'
    mean and spread."""
    by_agent: dict[int, dict] = {}
    for r in (r for r in rows if r["stage"] == "S4"):
        a = by_agent.setdefault(r["agent"], {"R": np.full(N_STARTS, np.nan),
                                             "row": r})
        a["R"][r["eval_start"]] = r["R"]
    groups: dict[tuple, list] = defaultdict(list)
    for a in by_agent.values():
        row = a["row"]
        key = (row["cues_live"], (row["train_start_x"], row["train_start_y"]))
        groups[key].append(a)
    out = {}
    for key, members in groups.items():
        best = max(members, key=lambda m: _validation_rank(m["row"]))
        means = np.array([np.nanmean(m["R"]) for m in members])
        mean, low, high = mean_interval(
            means, group_seed(INTERVAL_SEED, f"{key[0]} from {key[1]}"))
        out[key] = {"best_mean": float(np.nanmean(best["R"])), "best_R": best["R"],
                    "seed_means": means, "best_agent": best["row"]["agent"],
                    "seeds_mean": mean, "seeds_low": low, "seeds_high": high}
    return out


def agent_means(rows: list[dict], stage: str) -> dict[int, tuple[dict, float]]:
    """Per agent of ``stage``: (one of its rows, its mean R over the starts flown)."""
    by: dict[int, list] = {}
    for r in (r for r in rows if r["stage"] == stage):
        by.setdefault(r["agent"], [r, []])[1].append(r["R"])
    return {a: (row, float(np.mean(rs))) for a, (row, rs) in sorted(by.items())}


def s4_agent_values(rows: list[dict]) -> dict[str, np.ndarray]:
    """Per S4 combo: each of its agents' (seeds x training starts) mean R over
    the starts it flew, J/kg."""
    values: dict[str, list[float]] = defaultdict(list)
    for row, mean in agent_means(rows, "S4").values():
        values[row["cues_live"]].append(mean)
    return {k: np.array(v) for k, v in values.items()}


def s4_intervals(rows: list[dict]) -> list[dict]:
    """S4's combos ranked by the mean over all their agents (seeds x training
    starts) of each agent's mean R over the starts, with 95 % bootstrap intervals
    (analysis.intervals) and whether each is separated from the next rank."""
    return ranked_intervals(s4_agent_values(rows), INTERVAL_SEED)


def s4_evidence(rows: list[dict], masking: dict) -> dict:
    """S4's P(rank) per combo (rank 1 first), its adjacent pairs with the agents
    each would need to separate, and the paper's S1, S2 and S4 claims put to the
    bootstrap (analysis.claims)."""
    values = s4_agent_values(rows)
    if not values:
        return {}
    ranked = ranked_intervals(values, INTERVAL_SEED)
    probs = rank_probabilities(values, INTERVAL_SEED)
    return {"p_rank": {k: v.tolist() for k, v in probs.items()},
            "adjacent": claims.adjacent_pairs(ranked, values),
            "claims": (claims.s4_claims(values, INTERVAL_SEED)
                       + claims.masking_claims(masking, INTERVAL_SEED))}


def masking_by_seed(rows: list[dict]) -> dict[str, dict]:
    """S1-S3 of every S0 seed: per figure, per cue setting, each seed's mean R
    over the starts (in the order of ``agents``)."""
    seeds = sorted({r["agent"] for r in rows if r["stage"] in MASKING_STAGES})
    out: dict[str, dict] = {"agents": seeds, "s1_missing": {}, "s2_single": {},
                            "s3_pairs": {}}
    for a in seeds:
        own = [r for r in rows if r["agent"] == a]
        base = _per_start_R(own, lambda r: r["stage"] == "S0")
        for name, table in (("s1_missing", s1_missing(own, base)),
                            ("s2_single", s2_single(own)),
                            ("s3_pairs", s3_pairs_table(own))):
            for k, v in table.items():
                out[name].setdefault(k, []).append(float(np.nanmean(v)))
    return out


def _per_start_R(rows: list[dict], keep) -> np.ndarray:
    """R per evaluation start (8,) of the rows ``keep(row)`` picks; NaN elsewhere."""
    out = np.full(N_STARTS, np.nan)
    for r in rows:
        if keep(r):
            out[r["eval_start"]] = r["R"]
    return out


def summaries(rows: list[dict]) -> dict:
    """Every aggregate the figures and the report use (JSON-ready)."""
    best = best_s0_agent(rows)
    baseline = _per_start_R(rows, lambda r: r["stage"] == "S0" and r["agent"] == best)
    kept = [r for r in rows if r["stage"] not in MASKING_STAGES or r["agent"] == best]
    pairs = s3_pairs_table(kept)
    groups = s4_groups(rows)
    masking = masking_by_seed(rows)
    return {
        "baseline_all_live": baseline,
        "classical_pilot": _per_start_R(rows, lambda r: r["stage"] == "B3"),
        "s1_missing": s1_missing(kept, baseline),
        "s2_single": s2_single(kept),
        "s3_pairs": pairs,
        "masking_by_seed": masking,
        "s0_seed_means": {a: m for a, (_, m) in agent_means(rows, "S0").items()},
        "s4_intervals": s4_intervals(rows),
        "s4_evidence": s4_evidence(rows, masking),
        "table5": table5(pairs, baseline),
        "s4_groups": {f"{k[0]}@{k[1][0]:g},{k[1][1]:g}": v
                      for k, v in groups.items()},
    }
