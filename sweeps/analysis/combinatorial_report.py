"""B1's report.md: the best pair and its margin, the paper's S4 order checked,
the top 15, single cues, leave-one-out and what each cue adds, in words and
tables with 95 % bootstrap intervals (analysis.combinatorial)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from glider_jax import CUE_NAMES
from sweeps.analysis import combinatorial_figures as figs
from sweeps.analysis import paper_numbers as paper
from sweeps.analysis.combinatorial import interval_text, set_label
from sweeps.analysis.combinatorial_beside import beside_lines
from sweeps.analysis.provenance import provenance_lines
from sweeps.analysis.report import (
    _stage_times,
    seconds,
    timed_steps,
    untimed_chunks_note,
)
from sweeps.spec import FULL_PRESETS
from sweeps.storage.atomic import atomic_write_text
from sweeps.storage.schema import BESIDE, REPORT, S5_FOLDER, Manifest, read_summary


def _fraction(value: float, optimum: float) -> str:
    return f"{value / optimum:.2f}" if math.isfinite(optimum) else "n/a"


def _ranked_table(ranked: list[dict], n_agents: dict, optimum: float) -> list[str]:
    lines = ["| rank | cues | agents | mean R (J/kg) [95 % interval] | / optimum |"
             " separated from the next |", "|---:|---|---:|---|---:|---|"]
    for k, r in enumerate(ranked):
        sep = {True: "yes", False: "no", None: "-"}[r.get("separated_from_next")]
        lines.append(f"| {k + 1} | {r['group']} | {n_agents[r['group']]} | "
                     f"{interval_text(r)} | {_fraction(r['mean'], optimum)} | {sep} |")
    return lines


def _answer(s: dict) -> list[str]:
    best, opt = s["best_pair"], s["optimum_mean"]
    line = (f"The best pair is **{best['pair']}**: mean R {interval_text(best)} J/kg, "
            f"{_fraction(best['mean'], opt)} of the optimum (B2, "
            f"{opt:,.0f} J/kg over the starts).")
    if best["runner_up"] is not None:
        line += (f" It leads the runner-up, {best['runner_up']}, by "
                 f"{best['margin']:,.0f} J/kg; the probability that it is truly the"
                 f" best of the 66 pairs (bootstrap over each pair's agents, i.e. "
                 f"its seeds and training starts) is {best['p_best']:.2f}.")
    top = sorted(best["p_best_by_pair"].items(), key=lambda kv: -kv[1])[:4]
    line += " P(best pair): " + ", ".join(f"{p} {v:.2f}" for p, v in top) + "."
    return [line]


def _paper_s4(s: dict) -> list[str]:
    checks = s["paper_s4"]
    lines = ["The paper ranks its nine retrained sets tau + V_w, then tau + a_w, "
             "then tau (section 3.3.2). Among the same nine sets retrained here:",
             "", "| set | paper's rank | B1 rank of 9 | P(B1 rank = paper's) | "
             "holds |", "|---|---:|---:|---:|---|"]
    for c in checks["claims"]:
        holds = "yes" if c["rank"] == c["paper_rank"] else "no"
        lines.append(f"| {c['set']} | {c['paper_rank']} | {c['rank']} | "
                     f"{c['p_rank']:.2f} | {holds} |")
    order = ", ".join(r["group"] for r in checks["ranked"])
    lines += ["", f"B1's order of the nine, best first: {order}. P is the share of "
              "bootstrap resamples (each set's agents drawn with replacement) in "
              "which the set holds the paper's rank."]
    return lines


def _leave_one_out(s: dict) -> list[str]:
    everything = s["set_means"].get("all", float("nan"))
    lines = [f"All 12 cues: {everything:,.0f} J/kg. Retrained without one cue, "
             "costliest loss first; the paper's S1 (masking one agent, Fig. 8) "
             f"names {', '.join(paper.S1_MOST_HARMFUL)} as the most harmful "
             "losses.", "",
             "| without | mean R (J/kg) [95 % interval] | loss vs all 12 | paper S1 "
             "rank |", "|---|---|---:|---:|"]
    for r in s["leave_one_out"]:
        rank = (paper.S1_MOST_HARMFUL.index(r["cue"]) + 1
                if r["cue"] in paper.S1_MOST_HARMFUL else "-")
        lines.append(f"| {r['cue']} | {interval_text(r)} | {r['loss']:+,.0f} | "
                     f"{rank} |")
    return lines


def _gains(s: dict) -> list[str]:
    gains = np.asarray(s["gain_matrix"], float)
    pairs = [(gains[i, j], set_label((CUE_NAMES[i], CUE_NAMES[j])))
             for i in range(len(CUE_NAMES)) for j in range(i + 1, len(CUE_NAMES))
             if np.isfinite(gains[i, j])]
    pairs.sort(reverse=True)
    best = ", ".join(f"{label} {g:+,.0f}" for g, label in pairs[:5])
    worst = ", ".join(f"{label} {g:+,.0f}" for g, label in pairs[-5:][::-1])
    added = np.nanmean(gains, axis=1)
    order = np.argsort(-added)
    per_cue = ", ".join(f"{CUE_NAMES[i]} {added[i]:+,.0f}" for i in order)
    return [f"R of the pair minus the better of its two cues alone (J/kg; "
            f"figures/{figs.GAINS}). Largest: {best}. Most negative: {worst}.",
            "", f"Mean over its 11 partners of what pairing adds, per cue: "
            f"{per_cue}."]


def _memory(frames: int) -> str:
    """The actors' memory, in words (StudySpec.memory_frames)."""
    return ("memoryless actors (the present observation only)" if frames == 0
            else f"actors that see {frames} past frames beside the present")


def _throughput(manifest: Manifest, spec: dict, n_agents: int) -> list[str]:
    times = manifest.stage_seconds
    lines = _stage_times(times, manifest.stage_peak_memory_mib)
    if "train" in times:
        steps, timed, n_chunks = timed_steps(manifest, spec)
        rate = n_agents * steps / times["train"]
        # every stage the table lists (s5 included), the first chunk once
        total = sum(v for k, v in times.items()
                    if k != "train_first_chunk_incl_compile")
        lines += ["", f"End to end (the stages above): {seconds(total)}. "
                  f"Training: {n_agents} agents x {steps:,} steps "
                  f"in {times['train']:,.0f} s: {rate:,.0f} agent-steps/s "
                  "(validation flights and checkpoints included), on "
                  f"{', '.join(manifest.devices or [])}."]
        lines += untimed_chunks_note(timed, n_chunks)
    return lines


#: The saved names of B1's presets at the study's scale: every other one is a
#: preview.
STUDY_SCALE = tuple(FULL_PRESETS[k].preset for k in ("full", "real-air"))


def _preview(spec: dict) -> list[str]:
    """A warning line for the small presets: their numbers are not the study's."""
    if spec["preset"] in STUDY_SCALE:
        return []
    return [f"**A preview** ({spec['preset']}): the whole pipeline at a small budget"
            " (fewer agents and steps than the full preset); its rankings and "
            "intervals show the outputs' shape, not the study's answer.", ""]


def _beside(run_path: Path, s: dict, spec: dict) -> list[str]:
    """The earlier B1 this one is put beside (beside.json), where given."""
    if not (run_path / BESIDE).is_file():
        return []
    beside = json.loads((run_path / BESIDE).read_text())
    return ["## Beside the earlier B1", "", *beside_lines(s, spec, beside), ""]


def _title(spec: dict, s: dict) -> str:
    """The report's title: the air trained in and the kinds of sets retrained."""
    kinds = "every single cue, pair and leave-one-out" if s["leave_one_out"] else \
        "every single cue and pair"
    air = " in real air" if spec.get("air") == "real" else ""
    return f"B1{air}: {kinds} retrained"


def _snapshot(spec: dict) -> str:
    """Which snapshot each agent keeps, in words (StudySpec.snapshot)."""
    return ("last snapshot" if spec.get("snapshot") == "last"
            else "best validated snapshot")


def _s5(run_path: Path) -> list[str]:
    """A real-air run's S5 (robust/, sweeps.full_study.s5_stage): its report's
    sections on where each cue set soars and on pairs by family; else nothing."""
    report = run_path / S5_FOLDER / REPORT
    if not report.is_file():
        return []
    wanted = ("### Where each cue set soars", "### Pairs by family of conditions")
    lines, keep = ["## S5: which cues a glider needs in real air", "",
                   f"Every agent in S5's conditions ({S5_FOLDER}/{REPORT}, its "
                   "reference "
                   "taken whole from the real-air preset's S5):", ""], False
    for line in report.read_text().splitlines():
        if line.startswith("#"):
            keep = line in wanted
        if keep:
            lines.append(line)
    return lines + [""]


def write_report(run_path: Path, out: Path | None = None) -> Path:
    """report.md from results.csv's summary (figures/ and summary.json first)."""
    s = read_summary(run_path)
    manifest = Manifest.read(run_path)
    spec = manifest.spec
    n_agents = sum(s["n_agents"].values())
    per_set = max(s["n_agents"].values())
    lines = [
        f"# {_title(spec, s)}", "",
        f"Preset {spec['preset']}: {len(s['n_agents'])} cue sets x {per_set} agents "
        f"({len(spec['s4_train_starts'])} training starts x {spec['s4_seeds']} "
        f"seeds), {spec['total_steps']:,} steps each, a critic update every "
        f"{spec['update_every']} s, critic {spec['critic']}, "
        f"{_memory(spec['memory_frames'])}, a replay buffer of "
        f"{spec['buffer_size']:,} transitions, {spec['validation_headings']} "
        f"validation headings; each agent's {_snapshot(spec)} flown from the "
        "evaluation starts "
        f"{', '.join(str(k) for k in spec['eval_starts'])}. Mean R: over a set's "
        "agents of each agent's mean over the starts. Intervals: 95 % expanded "
        "percentile bootstrap over the agents (docs/study.md, B1).", "",
        *_preview(spec), *provenance_lines(manifest), "",
        "## The best pair", "", *_answer(s), "",
        "## The paper's S4 conclusions", "", *_paper_s4(s), "",
        f"## The top {figs.TOP_N} of the {len(s['n_agents'])} sets", "",
        *_ranked_table(s["ranking"][:figs.TOP_N], s["n_agents"], s["optimum_mean"]),
        "", "## Single cues", "",
        *_ranked_table(s["singles"], s["n_agents"], s["optimum_mean"]), "",
        "## Leave one out", "", *_leave_one_out(s), "",
        "## What each cue adds", "", *_gains(s), "",
        "## Figures", "",
        f"- figures/{figs.HEATMAP}: mean R of every pair, single cues on the "
        "diagonal, the paper's S4 sets outlined",
        f"- figures/{figs.GAINS}: what each cue adds to each other",
        f"- figures/{figs.LEAVE_ONE_OUT}: leave-one-out with intervals",
        f"- figures/{figs.TOP}: the top {figs.TOP_N} with intervals", "",
        "## Time", "", *_throughput(manifest, spec, n_agents), "",
        *_s5(run_path), *_beside(run_path, s, spec)]
    path = out or run_path / REPORT
    atomic_write_text(path, "\n".join(lines))
    return path
