"""S5's summary, figure and report section from robust.csv (sweeps.stages.robust):
per air condition and pilot (each cue set's agents, the classical pilot), the
mean R over agents and starts against the optimum's, and whether each cue set
keeps the rank it has in the paper's air."""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path

import numpy as np

from sweeps.analysis import cue_families
from sweeps.analysis.combinatorial import cues_of
from sweeps.analysis.cue_families import SOARS, STRESS_CONDITIONS
from sweeps.analysis.intervals import BOOTSTRAP_SEED, group_seed, mean_interval
from sweeps.analysis.paper_numbers import S4_RANKING_TOP
from sweeps.analysis.provenance import provenance_lines
from sweeps.storage.atomic import atomic_write_text
from sweeps.storage.results import read_csv, write_json
from sweeps.storage.schema import (
    BESIDE,
    NOTES,
    OPTIMUM_CSV,
    REPORT,
    ROBUST_CSV,
    ROBUST_FIGURE,
    SUMMARY,
    Manifest,
)

CLASSICAL = "classical (B3)"
#: A cue set collapses in a condition where its R / optimum falls below this
#: fraction of its R / optimum in the paper's air.
COLLAPSE = 0.5


def agent_means(rows: list[dict]) -> dict[str, dict[str, list[float]]]:
    """{pilot: {condition: each agent's mean R over the starts}} (J/kg, agents in
    the rows' order); the classical pilot's rows as CLASSICAL."""
    per_agent: dict[tuple, list[float]] = defaultdict(list)
    for r in rows:
        pilot = CLASSICAL if r["agent_group"] == "B3" else r["agent_cues"]
        per_agent[(pilot, r["stage"], r["agent"])].append(r["R"])
    by: dict[str, dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
    for (pilot, cond, _), rs in per_agent.items():
        by[pilot][cond].append(float(np.mean(rs)))
    return by


def table(rows: list[dict], optimum: dict[str, np.ndarray], conditions
          ) -> dict[str, dict[str, dict]]:
    """{pilot: {condition: {"R", "low", "high", "fraction"}}}: mean over the
    pilot's agents of each agent's mean R over the starts, its 95 % interval,
    and that mean over the optimum's mean over the same starts."""
    out: dict[str, dict[str, dict]] = {}
    for pilot, conds in agent_means(rows).items():
        out[pilot] = {}
        for cond in (c for c in conditions if c in conds):
            mean, low, high = mean_interval(
                conds[cond], seed=group_seed(BOOTSTRAP_SEED, f"{pilot} in {cond}"))
            opt = float(np.mean(optimum[cond]))
            out[pilot][cond] = {"R": mean, "low": low, "high": high,
                                "fraction": mean / opt, "optimum": opt}
    return out


def ranks(summary: dict, conditions) -> dict[str, dict[str, int]]:
    """{condition: {cue set: rank by mean R, 1 = best}} over the agents' cue sets."""
    out = {}
    for cond in conditions:
        scored = [(p, v[cond]["R"]) for p, v in summary.items()
                  if p != CLASSICAL and cond in v]
        scored.sort(key=lambda pv: -pv[1])
        out[cond] = {p: i + 1 for i, (p, _) in enumerate(scored)}
    return out


def verdicts(summary: dict, conditions) -> list[str]:
    """Per cue set: its paper rank, the conditions where its rank changes, and
    where it collapses (R / optimum below COLLAPSE of its paper value)."""
    rk = ranks(summary, conditions)
    base = conditions[0]
    lines = []
    for pilot in sorted(rk[base], key=rk[base].get):
        moved = [f"{c} {rk[c][pilot]}" for c in conditions[1:]
                 if rk[c].get(pilot) != rk[base][pilot]]
        frac0 = summary[pilot][base]["fraction"]
        fell = [c for c in conditions[1:] if c in summary[pilot]
                and summary[pilot][c]["fraction"] < COLLAPSE * frac0]
        lines.append(
            f"- {pilot}: rank {rk[base][pilot]} in the paper's air "
            f"({frac0:.2f} of the optimum); "
            + (f"rank elsewhere: {', '.join(moved)}" if moved else
               "the same rank in every condition")
            + "; " + (f"collapses (below {COLLAPSE:.0%} of its paper fraction) in "
                      f"{', '.join(fell)}" if fell else "collapses nowhere") + ".")
    return lines


def report_section(summary: dict, conditions, descriptions: dict[str, str],
                   random_optimum: dict[str, np.ndarray] | None = None
                   ) -> list[str]:
    """The markdown of S5: conditions, the table (with B2 from random restarts
    alone beside the reference, where given), and the verdicts."""
    pilots = sorted((p for p in summary if p != CLASSICAL),
                    key=lambda p: -summary[p][conditions[0]]["R"]) + [CLASSICAL]
    lines = ["## S5: robustness in real air", "",
             "Each pilot flies the eight evaluation starts in each condition; a "
             "cue set's cell is the mean over its agents (all seeds and training "
             "starts) of each agent's mean R over the starts, J/kg, and that "
             "over the optimum's (B2) mean R over the same starts and air; the "
             "classical pilot (B3) flies once per start.", "",
             "| condition | what |", "|---|---|"]
    lines += [f"| {c} | {descriptions[c]} |" for c in conditions]
    lines += ["", "| pilot | " + " | ".join(conditions) + " |",
              "|---|" + "---:|" * len(conditions)]
    for p in pilots:
        cells = [f"{summary[p][c]['R']:,.0f} ({summary[p][c]['fraction']:.2f})"
                 if c in summary[p] else "-" for c in conditions]
        lines.append(f"| {p} | " + " | ".join(cells) + " |")
    any_pilot = next(iter(summary.values()))
    lines.append("| optimum (B2) | " + " | ".join(
        f"{any_pilot[c]['optimum']:,.0f}" for c in conditions) + " |")
    if random_optimum is not None:
        lines.append("| B2, random restarts alone | " + " | ".join(
            f"{float(np.mean(random_optimum[c])):,.0f}" for c in conditions) + " |")
    lines += ["", "R in J/kg (R / optimum)."]
    if random_optimum is not None:
        lines += ["", "The optimum is, per start, the best of B2 from random "
                  "restarts, B2 warm-started from the flights flown there (B3's "
                  "and the best agents'), and the best flight itself, so no pilot "
                  "beats it; it is an open-loop bound that knows the air ahead, "
                  "every gust included. Its row beside it: B2 from the random "
                  "restarts alone, the reference before."]
    lines += ["", "Ranks and collapses (a cue set "
              f"collapses where its R / optimum falls below {COLLAPSE:.0%} of its "
              "value in the paper's air):", "", *verdicts(summary, conditions), ""]
    return lines


def endings_section(rows: list[dict], conditions) -> list[str]:
    """How the flights end per condition: the agents' share that fly all 100 s
    and how the others end (sweeps.stages.fly.END_REASONS), and B3's share.
    Rows written before the column end give the share alone (from survived)."""
    reasons = ("low", "slow", "fast", "stall", "nonfinite", "other")
    lines = ["### How the flights end", "",
             "Agents' flights per condition (every agent from every start): the "
             "share that flies all 100 s, and how many end in each break "
             "condition; B3's share beside it.", "",
             "| condition | agents' flights | all 100 s | " + " | ".join(reasons)
             + " | B3: all 100 s |", "|---|---:|---:|" + "---:|" * len(reasons)
             + "---:|"]
    for c in conditions:
        own = [r for r in rows if r["stage"] == c and r["agent_group"] != "B3"]
        pilot = [r for r in rows if r["stage"] == c and r["agent_group"] == "B3"]
        if not own:
            continue
        ends = [r.get("end") or ("full" if r["survived"] else "") for r in own]
        known = all(e for e in ends)
        counts = [str(ends.count(k)) if known else "-" for k in reasons]
        full = sum(e == "full" for e in ends) / len(own)
        b3 = (f"{sum(r['survived'] for r in pilot)}/{len(pilot)}" if pilot
              else "-")
        lines.append(f"| {c} | {len(own)} | {full:.2f} | " + " | ".join(counts)
                     + f" | {b3} |")
    return lines + [""]


def median_fractions(fractions: dict[str, dict[str, np.ndarray]], conditions
                     ) -> dict[str, dict[str, float]]:
    """{cue set: {condition: its median agent's R / optimum}} in every condition
    but the stress case, for the cue sets flown in all of them (``fractions``:
    agent_fractions)."""
    judged = [c for c in conditions if c not in STRESS_CONDITIONS]
    return {p: {c: float(np.median(v[c])) for c in judged}
            for p, v in fractions.items() if all(c in v for c in judged)}


def soaring_section(fractions: dict[str, dict[str, np.ndarray]], conditions
                    ) -> list[str]:
    """Where each cue set soars: its median agent's R / optimum (``fractions``:
    agent_fractions) in every condition but the stress case, the worst and the
    mean of them, and the smallest cue sets whose median agent keeps SOARS in
    every one of them."""
    judged = [c for c in conditions if c not in STRESS_CONDITIONS]
    medians = median_fractions(fractions, conditions)
    if not medians or len(judged) < 2:
        return []

    def worst(p: str) -> str:
        return min(medians[p], key=medians[p].get)

    order = sorted(medians, key=lambda p: (len(cues_of(p)), -medians[p][worst(p)]))
    lines = ["### Where each cue set soars", "",
             f"The median agent's R / optimum in each condition but the stress case"
             f" ({', '.join(c for c in conditions if c in STRESS_CONDITIONS)}): "
             f"its worst, where, and the mean over the {len(judged)}; a cue set "
             f"soars everywhere where its worst is {SOARS} or more.", "",
             "| cue set | cues | worst | in | mean | soars everywhere |",
             "|---|---:|---:|---|---:|---|"]
    lines += [f"| {p} | {len(cues_of(p))} | {medians[p][worst(p)]:.3f} | {worst(p)} "
              f"| {np.mean(list(medians[p].values())):.3f} | "
              f"{'yes' if medians[p][worst(p)] >= SOARS else 'no'} |" for p in order]
    soar = [p for p in order if medians[p][worst(p)] >= SOARS]
    fewest = [p for p in soar if len(cues_of(p)) == len(cues_of(soar[0]))] if soar \
        else []
    size = len(cues_of(fewest[0])) if fewest else 0
    lines += ["", (f"The smallest cue sets that soar everywhere ({size} "
                   f"{'cue' if size == 1 else 'cues'}): {', '.join(fewest)}."
                   if fewest else "No cue set soars everywhere; the closest is "
                   f"{max(order, key=lambda p: medians[p][worst(p)])}."), ""]
    return lines + _papers_answer(medians, worst)


def _papers_answer(medians: dict[str, dict[str, float]], worst) -> list[str]:
    """The paper's answer for its own air (S4_RANKING_TOP, section 3.3.2) here:
    each of its sets' worst median fraction and where, for the sets flown."""
    by_cues = {frozenset(cues_of(p)): p for p in medians}
    flown = [by_cues[k] for k in (frozenset(cues_of(t)) for t in S4_RANKING_TOP)
             if k in by_cues]
    if not flown:
        return []
    said = "; ".join(f"{p} {medians[p][worst(p)]:.3f} in {worst(p)}" for p in flown)
    return [f"The paper's answer for its own air ({', '.join(S4_RANKING_TOP)}, "
            f"best first, section 3.3.2), here: worst {said}.", ""]


def _families(run_path: Path, fractions: dict, conditions) -> list[str]:
    """Pairs by family of conditions (sweeps.analysis.cue_families: section and
    figure), where every single cue and pair was flown; else nothing."""
    medians = cue_families.by_set(median_fractions(fractions, conditions))
    if not cue_families.has_every_pair(medians):
        return []
    scores = cue_families.family_scores(medians, conditions)  # judged per family
    cue_families.figure(scores, run_path, SOARS)
    return cue_families.section(scores, SOARS)


def stress_section(rows: list[dict], summary: dict, conditions) -> list[str]:
    """The stress case per cue set: its agents' flights that fly all 100 s, and
    its mean R against the classical pilot's (B3)."""
    stress = [c for c in conditions if c in STRESS_CONDITIONS]
    lines = []
    for c in stress:
        b3 = summary.get(CLASSICAL, {}).get(c, {}).get("R")
        lines += [f"### The stress case: {c}", "",
                  "| cue set | flights that fly all 100 s | R, J/kg | B3's R |",
                  "|---|---:|---:|---:|"]
        for p in sorted((p for p in summary if p != CLASSICAL and c in summary[p]),
                        key=lambda p: -summary[p][c]["R"]):
            own = [r for r in rows if r["stage"] == c and r["agent_cues"] == p
                   and r["agent_group"] != "B3"]
            lines.append(f"| {p} | {sum(bool(r['survived']) for r in own)} of "
                         f"{len(own)} | {summary[p][c]['R']:,.0f} | "
                         + ("-" if b3 is None else f"{b3:,.0f}") + " |")
        lines.append("")
    return lines


def agent_fractions(rows: list[dict], optimum: dict[str, np.ndarray], conditions
                    ) -> dict[str, dict[str, np.ndarray]]:
    """{cue set: {condition: each agent's mean R over the starts / the optimum's
    mean over the same starts}} (agent_means over B2; no B3)."""
    return {p: {c: np.asarray(v) / float(np.mean(optimum[c]))
                for c, v in conds.items() if c in conditions}
            for p, conds in agent_means(rows).items() if p != CLASSICAL}


def beside_section(summary: dict, fractions: dict, other: dict, other_name: str,
                   conditions) -> list[str]:
    """The markdown that puts these agents beside another robust folder's in the
    same conditions (``other``: its summary.json): R / optimum here and there,
    the rank of each cue set here and there, and the median agent here."""
    pilots = sorted((p for p in summary if p != CLASSICAL and p in other),
                    key=lambda p: -summary[p][conditions[0]]["R"])
    here, there = ranks(summary, conditions), ranks(other, conditions)

    def grid(cell) -> list[str]:  # a table: a row per cue set, cell(p, c)
        return ["| cue set | " + " | ".join(conditions) + " |",
                "|---|" + "---:|" * len(conditions),
                *(f"| {p} | " + " | ".join(cell(p, c) for c in conditions) + " |"
                  for p in pilots)]

    lines = [f"## Beside {other_name}'s agents", "",
             f"R / optimum of each cue set's agents here, then of {other_name}'s "
             "agents in the same air (the same conditions and seed, so the same "
             "draws and B2):", "",
             *grid(lambda p, c: f"{summary[p][c]['fraction']:.2f} / "
                   f"{other[p][c]['fraction']:.2f}"
                   if c in summary[p] and c in other[p] else "-"),
             "", "Rank by mean R among the cue sets here / there (1 = best):", "",
             *grid(lambda p, c: f"{here[c].get(p, '-')} / {there[c].get(p, '-')}"),
             "", "The median agent here (R / optimum of the agent in the middle "
             "of its cue set's agents; minimum in brackets):", "",
             *grid(lambda p, c: f"{np.median(fractions[p][c]):.2f} "
                   f"({np.min(fractions[p][c]):.2f})"
                   if c in fractions.get(p, {}) else "-")]
    keep = {p: [c for c in conditions[1:] if here[c].get(p) == here[conditions[0]][p]]
            for p in pilots}
    lines += ["", "Where each cue set keeps its rank of the paper's air, here:", ""]
    lines += [f"- {p} (rank {here[conditions[0]][p]}): "
              + (", ".join(keep[p]) if keep[p] else "nowhere else") + "."
              for p in pilots]
    return lines + [""]


def figure(summary: dict, conditions, path: Path) -> None:
    """A heat map: R / optimum per pilot (rows) and condition (columns)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pilots = sorted((p for p in summary if p != CLASSICAL),
                    key=lambda p: -summary[p][conditions[0]]["R"]) + [CLASSICAL]
    grid = np.array([[summary[p].get(c, {}).get("fraction", np.nan)
                      for c in conditions] for p in pilots])
    fig, ax = plt.subplots(figsize=(1.0 * len(conditions) + 3, 0.42 * len(pilots)
                                    + 2.2))
    im = ax.imshow(grid, cmap="viridis", vmin=min(0.0, np.nanmin(grid)), vmax=1.0,
                   aspect="auto")
    for i in range(len(pilots)):
        for j in range(len(conditions)):
            if np.isfinite(grid[i, j]):
                ax.text(j, i, f"{grid[i, j]:.2f}", ha="center", va="center",
                        fontsize=7, color="w" if grid[i, j] < 0.6 else "k")
    ax.set_xticks(range(len(conditions)), conditions, rotation=40, ha="right",
                  fontsize=8)
    ax.set_yticks(range(len(pilots)), pilots, fontsize=8)
    fig.colorbar(im, ax=ax, label="R / optimum (B2)")
    ax.set_title("S5: mean R over agents and the eight starts / the optimum's, per "
                 "air condition", fontsize=10)
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    fig.text(0.5, 0.01, "cell: a cue set's agents (rows sorted by R in the paper's "
             "air) or the classical pilot; colour and number: R / optimum",
             ha="center", fontsize=8, color="0.25")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _reference_line(spec: dict) -> str:
    """The report's line on where the reference came from."""
    if spec.get("reference_from"):
        return (f"The reference per start is taken whole from "
                f"{spec['reference_from']} (its fair optimum: B2 warm-started from "
                "that folder's pilots and refined), raised to the best flight flown"
                " here; no B2 is searched here, so a flight here better than that "
                "folder's is not refined further.")
    return (f"B2 with {spec['restarts']} restarts per start"
            f"{_optimum_source(spec)}.{_windows(spec)}")


def _optimum_source(spec: dict) -> str:
    """Where B2 came from, for the report's first line ('' when optimised here)."""
    if not spec.get("optimum_from"):
        return ""
    own = spec.get("own_optimum") or []
    mine = f"; optimised here for {', '.join(own)}" if own else ""
    return f", taken from {spec['optimum_from']}{mine}"


def _windows(spec: dict) -> str:
    """The receding windows of the warm-started B2, for the report's first line
    ('' for folders made without them)."""
    n = spec.get("refine_windows", 0)
    return (f" The warm-started B2 is refined in receding windows of {n} s, "
            f"moving {max(1, n // 2)} s at a time (pilots.receding)." if n else "")


def random_section(rows: list[dict], random_optimum: dict[str, np.ndarray],
                   conditions) -> list[str]:
    """The fractions against B2 from random restarts alone (the reference before
    the warm start), for one report beside the new ones."""
    old = table(rows, random_optimum, conditions)
    pilots = sorted((p for p in old if p != CLASSICAL),
                    key=lambda p: -old[p][conditions[0]]["R"]) + [CLASSICAL]
    lines = ["### Against B2 from random restarts alone", "",
             "R / (B2 from random restarts alone), the reference before; above "
             "1 where a pilot beat it.", "",
             "| pilot | " + " | ".join(conditions) + " |",
             "|---|" + "---:|" * len(conditions)]
    lines += [f"| {p} | " + " | ".join(
        f"{old[p][c]['fraction']:.2f}" if c in old[p] else "-" for c in conditions)
        + " |" for p in pilots]
    return lines + [""]


def write_summary_and_report(run_path: Path, manifest: Manifest, rows: list[dict],
                             optimum: dict[str, np.ndarray],
                             what: dict[str, str],
                             random_optimum: dict[str, np.ndarray] | None = None
                             ) -> None:
    """summary.json, robust.png and report.md of a robust folder from its rows
    and its reference per condition (``what``: each condition in words;
    ``random_optimum``: B2 from random restarts alone, where the reference
    differs); the folder's hand-written notes.md, if any, ends the report."""
    spec, names = manifest.spec, manifest.spec["conditions"]
    summary = table(rows, optimum, names)
    fractions = agent_fractions(rows, optimum, names)
    write_json(run_path / SUMMARY, summary)
    figure(summary, names, run_path / ROBUST_FIGURE)
    text = [f"# Robustness of {spec['run']}", "", *provenance_lines(manifest),
            _reference_line(spec), "",
            *report_section(summary, names, what, random_optimum),
            *endings_section(rows, names),
            *soaring_section(fractions, names),
            *_families(run_path, fractions, names),
            *stress_section(rows, summary, names)]
    if random_optimum is not None:
        text += random_section(rows, random_optimum, names)
    if (run_path / BESIDE).is_file():  # copied from --beside's folder
        other = json.loads((run_path / BESIDE).read_text())
        text += beside_section(summary, fractions, other["summary"], other["agents"],
                               names)
    notes = run_path / NOTES  # written by hand, kept through re-renders
    if notes.is_file():
        text += ["", "## Notes", "", notes.read_text().strip(), ""]
    atomic_write_text(run_path / REPORT, "\n".join(text))


def redraw(run_path: Path, what: dict[str, str]) -> None:
    """Draw a finished robust folder's summary, figure and report again from its
    robust.csv and optimum.csv (what a committed copy ships)."""
    manifest = Manifest.read(run_path)
    rows = read_csv(run_path / ROBUST_CSV)
    optimum: dict[str, list[float]] = defaultdict(list)
    random: dict[str, list[float]] = defaultdict(list)
    for r in sorted(read_csv(run_path / OPTIMUM_CSV), key=lambda r: r["eval_start"]):
        optimum[r["condition"]].append(float(r["R"]))
        if r.get("R_random") not in (None, ""):
            random[r["condition"]].append(float(r["R_random"]))
    write_summary_and_report(run_path, manifest, rows,
                             {k: np.asarray(v) for k, v in optimum.items()}, what,
                             random_optimum=({k: np.asarray(v)
                                              for k, v in random.items()}
                                             if random else None))
