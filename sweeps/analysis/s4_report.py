"""report.md's S4 evidence: P(rank), what separating each adjacent pair would
take, and the paper's claims with their bootstrap verdicts (analysis.claims)."""

from __future__ import annotations

from sweeps.analysis.claims import HOLDS_AT


def _rank_table(evidence: dict, order: list[str]) -> list[str]:
    """P(rank k) per set, in percent, the sets in the report's order."""
    probs = evidence["p_rank"]
    n = len(order)
    head = " | ".join(str(k + 1) for k in range(n))
    lines = [f"| cues | {head} |", "|---|" + "---:|" * n]
    for g in order:
        cells = " | ".join(f"{100 * p:.0f}" if p >= 0.005 else "."
                           for p in probs[g])
        lines.append(f"| {g} | {cells} |")
    return lines


def _adjacent_table(evidence: dict) -> list[str]:
    lines = ["| pair | difference (J/kg) | between-agent std (J/kg) | separated | "
             "agents per set to separate |", "|---|---:|---|---|---:|"]
    for a in evidence["adjacent"]:
        need = "never (equal means)" if a["agents_needed"] is None else (
            f"{a['agents_needed']:,}")
        sep = {True: "yes", False: "no", None: "-"}[a["separated"]]
        lines.append(f"| {a['above']} > {a['below']} | {a['difference']:,.0f} | "
                     f"{a['std_above']:,.0f}, {a['std_below']:,.0f} | {sep} | "
                     f"{need} |")
    return lines


def _claims_table(evidence: dict) -> list[str]:
    lines = ["| the paper's claim | where | P(holds) | verdict |",
             "|---|---|---:|---|"]
    for c in evidence["claims"]:
        lines.append(f"| {c['claim']} | {c['source']} | {c['probability']:.2f} | "
                     f"{c['verdict']} |")
    return lines


def s4_evidence_lines(summary: dict) -> list[str]:
    """The S4 section's evidence, or nothing for a summary without it (a run
    written before it was recorded)."""
    evidence = summary.get("s4_evidence") or {}
    if not evidence:
        return []
    order = [g["group"] for g in summary["s4_intervals"]]
    return [
        "### P(rank): how often each set takes each rank", "",
        "Percent of 10,000 bootstrap resamples (each set's agents resampled on "
        "their own) in which the set's mean takes that rank; '.' below 0.5 %.", "",
        *_rank_table(evidence, order), "",
        "### Adjacent ranks: what separating them would take", "",
        "The agents per set at which the two 95 % intervals would stop "
        "overlapping if the difference and the spreads stayed as measured "
        "(normal approximation: 1.96 (s_a + s_b) / sqrt(n) < difference).", "",
        *_adjacent_table(evidence), "",
        "### The paper's claims", "",
        f"P(holds): the share of resamples in which the claim holds (S4: each "
        "set's agents resampled; S1, S2: the S0 seeds resampled together, every "
        f"cue flown on each). Holds at {HOLDS_AT:.2f} or more, fails at "
        f"{1 - HOLDS_AT:.2f} or less, unresolved between.", "",
        *_claims_table(evidence), "",
    ]
