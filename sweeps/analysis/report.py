"""report.md: each result of the run beside the paper's, and where they differ."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sweeps import airs
from sweeps.analysis import aggregate
from sweeps.analysis import paper_numbers as paper
from sweeps.analysis.provenance import provenance_lines
from sweeps.analysis.s4_report import s4_evidence_lines
from sweeps.spec import EVAL_STARTS, PRESETS, StudySpec, eval_start_index
from sweeps.stages.select import EVAL_MARGIN_DEG
from sweeps.storage.atomic import atomic_write_text
from sweeps.storage.results import read_csv
from sweeps.storage.schema import (
    AGENTS,
    FIGURES,
    OPTIMUM,
    OPTIMUM_CSV,
    REPORT,
    RESULTS_CSV,
    RESULTS_JSON,
    TRAJECTORIES,
    Manifest,
    Results,
)


def _table5(summary: dict) -> list[str]:
    ours = summary["table5"]
    lines = ["| cues | ours: mean R | ours: max R | paper: mean R | paper: max R |",
             "|---|---:|---:|---:|---:|"]
    for label, (p_mean, p_max) in paper.TABLE5.items():
        o_mean, o_max = ours.get(label, (np.nan, np.nan))
        lines.append(f"| {label} | {o_mean:.0f} | {o_max:.0f} | {p_mean:.0f} | "
                     f"{p_max:.0f} |")
    return lines


def _ranking(table: dict, reduce=np.nanmean, reverse=True) -> list[str]:
    scored = [(k, float(reduce(np.asarray(v, float)))) for k, v in table.items()]
    return [k for k, _ in sorted(scored, key=lambda kv: kv[1], reverse=reverse)]


def _s4_by_combo(summary: dict) -> dict[str, float]:
    by: dict[str, list[float]] = {}
    for key, g in summary["s4_groups"].items():
        by.setdefault(key.split("@")[0], []).append(g["best_mean"])
    return {k: float(np.nanmean(v)) for k, v in by.items()}


#: The order stage times are listed in (others follow, by name).
STAGE_ORDER = ("train", "train_first_chunk_incl_compile", "evaluate", "optimum",
               "figures", "animation", "s5", "report")


def seconds(s: float) -> str:
    """A duration for people: '7.5 s', '191 s', '1136 s (18.9 min)'."""
    if s < 10:
        return f"{s:.1f} s"
    if s < 120:
        return f"{s:.0f} s"
    return f"{s:.0f} s ({s / 60:.1f} min)"


def _stage_times(times: dict, peaks: dict | None = None) -> list[str]:
    """The stages' wall times and, where the run recorded them (``peaks``, MiB),
    the peak resident memory of the process that finished each (a run without
    them keeps the table it was drawn with)."""
    names = [n for n in STAGE_ORDER if n in times] + sorted(set(times) -
                                                           set(STAGE_ORDER))
    lines = (["| stage | wall time | peak memory (process, since its start) |",
              "|---|---:|---:|"] if peaks else ["| stage | wall time |", "|---|---:|"])
    for n in names:
        what = ("train, its first chunk (incl. compile)"
                if n == "train_first_chunk_incl_compile" else n)
        peak = (f" {peaks[n] / 1024:.1f} GiB |" if n in peaks else " - |"
                ) if peaks else ""
        lines.append(f"| {what} | {seconds(times[n])} |{peak}")
    return lines


def timed_steps(manifest: Manifest, spec: dict) -> tuple[int, int, int]:
    """Steps per agent that the train time covers, the chunks timed and the
    chunks (all of them where the run did not count, before chunk timing)."""
    n_chunks = spec["total_steps"] // spec["chunk_steps"]
    timed = manifest.timed_chunks.get("train", n_chunks)
    return timed * spec["chunk_steps"], timed, n_chunks


def untimed_chunks_note(timed: int, n_chunks: int) -> list[str]:
    """Where some training chunks have no time: which numbers that limits."""
    if timed >= n_chunks:
        return []
    return ["", f"Only {timed} of the {n_chunks} training chunks are timed (the "
            "others ran in processes whose code did not time chunks): the train "
            "row and the rate are those chunks', and the end-to-end time leaves "
            "the others out."]


def _mean_max(r) -> tuple[float, float]:
    r = np.asarray(r, float)
    return float(np.nanmean(r)), float(np.nanmax(r))


def _ranked_table(table: dict, baseline: str, head: str, paper_order, ascending,
                  spread: dict | None = None) -> list[str]:
    """The cue settings of ``table`` ranked by their mean R over the starts
    (lowest first if ``ascending``), the ``baseline`` row first, with the paper's
    order beside; ``spread``: per setting, every S0 seed's mean R (a column)."""
    spread = spread or {}
    lines = [f"| rank | {head} | mean R (J/kg) | max R (J/kg) | all seeds: mean R "
             "(min to max) | paper's order |", "|---:|---|---:|---:|---|---|"]
    if baseline in table:
        mean, top = _mean_max(table[baseline])
        lines.append(f"| - | {baseline} (baseline) | {mean:.0f} | {top:.0f} | "
                     f"{_spread(spread.get(baseline))} | |")
    rest = {k: v for k, v in table.items() if k != baseline}
    for i, k in enumerate(_ranking(rest, reverse=not ascending)):
        mean, top = _mean_max(rest[k])
        theirs = paper_order[i] if i < len(paper_order) else ""
        lines.append(f"| {i + 1} | {k} | {mean:.0f} | {top:.0f} | "
                     f"{_spread(spread.get(k))} | {theirs} |")
    return lines


def _spread(values) -> str:
    """'5,120 to 6,010' (min to max of the seeds' values), or '-' for none."""
    if not values:
        return "-"
    v = np.asarray(values, float)
    return f"{np.nanmin(v):,.0f} to {np.nanmax(v):,.0f}"


def _seed_spread(summary: dict) -> list[str]:
    """Who the S0 seeds are and how their masking rankings agree."""
    by_seed = summary.get("masking_by_seed", {})
    seeds = by_seed.get("agents", [])
    if len(seeds) < 2:
        return []
    means = summary.get("s0_seed_means", {})
    own = ", ".join(f"agent {a}: {means.get(str(a), np.nan):,.0f}" for a in seeds)
    lines = [f"S1-S3 are flown on every S0 seed ({len(seeds)}; their own-cue mean "
             f"R over the starts, J/kg: {own}); the tables rank the kept seed and "
             "give the range of the seeds' means beside it. Each seed's three most "
             "harmful missing cues (S1) and two best single cues (S2):", ""]
    s1, s2 = by_seed["s1_missing"], by_seed["s2_single"]
    for j, a in enumerate(seeds):
        harm = sorted((k for k in s1 if k != "all live"), key=lambda k: s1[k][j])[:3]
        single = sorted((k for k in s2 if k != "none"), key=lambda k: -s2[k][j])[:2]
        lines.append(f"- agent {a}: S1 {', '.join(harm)}; S2 {', '.join(single)}")
    return lines


def _s4_table(summary: dict, optimum: np.ndarray) -> list[str]:
    """S4 ranked by the mean over every agent, with 95 % intervals, beside the
    paper's statistic (the best seed per training start, by validation R) and
    the rank that statistic gives."""
    best_seed = _s4_by_combo(summary)
    best_rank = {g: k + 1 for k, g in enumerate(_ranking(best_seed))}
    frac = _s4_fraction(summary, optimum)
    opt = float(np.nanmean(optimum))
    lines = ["| rank | cues | agents | mean R (J/kg) [95 % interval] | mean / optimum"
             " | best seeds: mean R | best seeds / optimum | rank by best seeds | "
             "separated from the next | paper's order |",
             "|---:|---|---:|---|---:|---:|---:|---:|---|---|"]
    ranked = summary["s4_intervals"]
    for i, g in enumerate(ranked):
        theirs = paper.S4_RANKING_TOP[i] if i < len(paper.S4_RANKING_TOP) else ""
        sep = {True: "yes", False: "no", None: "-"}[g["separated_from_next"]]
        interval = (f"[{g['low']:,.0f}, {g['high']:,.0f}]" if g["n"] >= 2
                    else "(one agent: no interval)")
        lines.append(f"| {i + 1} | {g['group']} | {g['n']} | {g['mean']:,.0f} "
                     f"{interval} | {g['mean'] / opt:.2f} | "
                     f"{best_seed[g['group']]:,.0f} | {frac[g['group']]:.2f} | "
                     f"{best_rank[g['group']]} | {sep} | {theirs} |")
    pairs = list(zip(ranked, ranked[1:], strict=False))
    apart = [f"{a['group']} > {b['group']}" for a, b in pairs
             if a["separated_from_next"]]
    close = [f"{a['group']} ~ {b['group']}" for a, b in pairs
             if a["separated_from_next"] is False]
    lines += ["", "Adjacent ranks whose intervals do not overlap (told apart): "
              + ("; ".join(apart) or "none") + ". Adjacent ranks whose intervals "
              "overlap (not told apart at this number of agents): "
              + ("; ".join(close) or "none") + "."]
    return lines


def _files(run_path: Path) -> list[str]:
    """What this run folder holds, as written, and what a copy may lack."""
    rows = [(RESULTS_CSV, "every rollout, one row per flight"),
            (RESULTS_JSON, "the rows and every summary of this report"),
            (TRAJECTORIES, "the reference, S4 and B3 flights, per step"),
            (f"{OPTIMUM}/{OPTIMUM_CSV}", "B2 per evaluation start"),
            (f"{AGENTS}/", "the kept policies (`glider-sweep evaluate`, "
                        "`sweeps.load_agents`)"),
            (f"{FIGURES}/", "the figures")]
    lines = []
    for name, what in rows:
        path = run_path / name.rstrip("/")
        if name == RESULTS_CSV and path.is_file():
            n = sum(1 for _ in path.open()) - 1
            what += f" ({n} rows)"
        if name == f"{FIGURES}/" and path.is_dir():
            made = sorted(p.name for p in path.iterdir() if p.suffix in (".png",
                                                                        ".gif"))
            what += f": {', '.join(made)}"
        where = "here" if path.exists() else "not in this folder"
        lines.append(f"- `{name}`: {what}; {where}.")
    lines.append("- Paths are relative to the run folder that wrote this report; a "
                 "copy of the report elsewhere (such as docs/paper-run/) may ship "
                 "without some of them, and `glider-sweep paper` with the same "
                 "preset writes them all again.")
    return lines


def _verdicts(summary: dict) -> list[str]:
    s1 = {k: v for k, v in summary["s1_missing"].items() if k != "all live"}
    s2 = {k: v for k, v in summary["s2_single"].items() if k != "none"}
    harmful = _ranking(s1, reverse=False)[:3]
    single = _ranking(s2)[:2]
    s4_rank = [g["group"] for g in summary["s4_intervals"]]
    t5 = summary["table5"]
    out = []
    checks = [
        ("S1: the missing cues that hurt most", harmful, paper.S1_MOST_HARMFUL),
        ("S2: the best single live cues", single, paper.S2_EFFECTIVE),
        ("S4: the best retrained combinations (mean of all agents)", s4_rank[:3],
         paper.S4_RANKING_TOP),
        ("S4: the best retrained combinations (the paper's statistic: the best "
         "seed per training start)", _ranking(_s4_by_combo(summary))[:3],
         paper.S4_RANKING_TOP),
    ]
    for what, ours, theirs in checks:
        same = set(ours) == set(theirs[: len(ours)])
        word = "agrees" if same else "differs"
        out.append(f"- {what}: ours {', '.join(ours)}; paper {', '.join(theirs)} "
                   f"-> {word}.")
    all_mean = t5["all"][0]
    word = "above" if all_mean > paper.TABLE5["all"][0] else "below"
    out.append(f"- The all-cue agent's mean R over the eight starts is {all_mean:.0f} "
               f"J/kg, {word} the paper's {paper.TABLE5['all'][0]:.0f} J/kg.")
    return out


def optimum_by_start(run_path: Path) -> np.ndarray:
    """B2's R per evaluation start (8,), NaN where it was not computed."""
    out = np.full(len(EVAL_STARTS), np.nan)
    path = run_path / OPTIMUM / OPTIMUM_CSV
    if path.is_file():
        for row in read_csv(path):
            i = eval_start_index((row["start_x"], row["start_y"]))
            if i is not None:
                out[i] = float(row["R"])
    return out


def _yardsticks(summary: dict, optimum: np.ndarray) -> list[str]:
    agent = np.asarray(summary["baseline_all_live"], float)
    pilot = np.asarray(summary["classical_pilot"], float)
    lines = ["| start (m) | optimum R | all-cue agent R | fraction | classical pilot R"
             " | fraction |", "|---|---:|---:|---:|---:|---:|"]
    for i, (x, y) in enumerate(EVAL_STARTS):
        if np.isnan(agent[i]):
            continue
        lines.append(f"| ({x:.1f}, {y:.1f}) | {optimum[i]:.0f} | {agent[i]:.0f} | "
                     f"{agent[i] / optimum[i]:.2f} | {pilot[i]:.0f} | "
                     f"{pilot[i] / optimum[i]:.2f} |")
    lines.append(f"| mean | {np.nanmean(optimum):.0f} | {np.nanmean(agent):.0f} | "
                 f"{np.nanmean(agent / optimum):.2f} | {np.nanmean(pilot):.0f} | "
                 f"{np.nanmean(pilot / optimum):.2f} |")
    return lines


def _s4_fraction(summary: dict, optimum: np.ndarray) -> dict[str, float]:
    """Mean over training starts of the best seed's mean R / optimum."""
    by: dict[str, list[float]] = {}
    for key, g in summary["s4_groups"].items():
        frac = np.nanmean(np.asarray(g["best_R"], float) / optimum)
        by.setdefault(key.split("@")[0], []).append(frac)
    return {k: float(np.mean(v)) for k, v in by.items()}


def _air(spec: StudySpec) -> str:
    """The training air in a sentence ('' for the paper's air)."""
    if spec.air == "paper":
        return ""
    drawn = {"real": "real air (glider_jax.real_air: 40 % the paper's air, else "
             "Allen, Gaussian or Gedeon thermals with wind, von Karman turbulence "
             "and cue noise, harder as training goes on; the critics also see the "
             "drawn air; docs/study.md, Training in real air)",
             "varied": "varied air (glider_jax.varied_air, drawn anew each episode)"}
    what = drawn.get(spec.air) or (f"S5's air {spec.air!r} ({airs.air(spec.air).what};"
                                   " random air drawn anew each episode)")
    return (f"Trained in {what}, the critics updated every {spec.update_every} s; "
            "validation and evaluation fly the paper's air. ")


def _protocol(saved: dict) -> str:
    """One paragraph: how the agents were trained and chosen (``saved``: the
    manifest's spec; fields it lacks read as the runs that lacked them used)."""
    spec = StudySpec.from_dict(saved)
    spread = spec.train_heading_spread_deg
    heading = ("with the heading along +x, as in the paper" if spread == 0.0 else
               f"with a heading drawn uniformly within +-{spread:g} deg of +x "
               "(beyond the paper, whose starts head along +x)")
    critic = ("TD3 with a privileged critic: in training the critics see all 12 "
              "cues and the altitude while each actor, the policy that flies, sees "
              "only its own cues (an asymmetric actor-critic, beyond the paper; "
              "`--critic symmetric` trains the paper's)"
              if spec.critic == "privileged" else
              "TD3 with symmetric critics (they see the actor's cues), as in the "
              "paper")
    frames = spec.memory_frames
    memory = ("Each actor sees its own cues now only, as in the paper" if frames == 0
              else f"Each actor sees its own cues now and at the {frames} agent "
              "step(s) before (frame stacking, glider_jax.memory.CueMemory; beyond the "
              "paper, whose actor sees the present only: `--memory-frames 0`)")
    if spec.actor == "gru":
        memory += (", read by a GRU over the frames, oldest first, before its MLP "
                   "(agents.networks.RecurrentActor, `--actor gru`)")
    margin = (f"{EVAL_MARGIN_DEG:g} deg or more from any heading that would make "
              "it an evaluation flight")
    along = (f" along the pair +-{EVAL_MARGIN_DEG:g} deg about +x ({margin})"
             if spread == 0.0 else f" along {spec.validation_headings} headings "
             f"spread evenly over the drawn range, each {margin}")
    kept = ("its last chunk's snapshot (its validation R is recorded, not used to "
            f"choose: flights from its training start{along})"
            if spec.snapshot == "last" else "its chunk snapshot with the highest R "
            f"on validation flights from its training start{along}")
    return (f"{_air(spec)}{critic}. {memory}. {spec.total_steps} steps per agent; "
            f"training episodes start {heading}; each agent keeps {kept}, "
            f"and S0 keeps the one of its {spec.s0_seeds} seeds with the highest "
            "validation R (sweeps/stages/select.py). Evaluation flights start along "
            "+x from the eight starts.")


def _preview(spec: dict) -> list[str]:
    """A warning line for the presets smaller than the paper's (none for a
    preset of the paper's scale: its agents, starts and steps)."""
    n = spec["s0_seeds"] + len(spec["s4_combos"]) * len(
        spec["s4_train_starts"]) * spec["s4_seeds"]
    paper = PRESETS["paper"]
    if spec["preset"] == "paper" or (
            n == len(paper.agents()) and spec["total_steps"] == paper.total_steps
            and len(spec["eval_starts"]) == len(paper.eval_starts)):
        return []
    per_set = len(spec["s4_train_starts"]) * spec["s4_seeds"]
    if (spec["total_steps"] >= paper.total_steps
            and len(spec["s4_train_starts"]) == len(paper.s4_train_starts)
            and len(spec["eval_starts"]) == len(paper.eval_starts)):
        return [f"{per_set} agents per S4 cue set, against the paper preset's "
                f"{len(paper.s4_train_starts) * paper.s4_seeds}: its S4 intervals "
                "are wider.", ""]
    return [f"**A preview, not the study:** {n} agents ({spec['s0_seeds']} all-cue, "
            f"{len(spec['s4_combos'])} retrained cue sets from "
            f"{len(spec['s4_train_starts'])} training start(s)) of the paper "
            f"preset's {len(PRESETS['paper'].agents())}; its rankings rest on few "
            "agents. The study: "
            "`glider-sweep paper --preset paper`.", ""]


#: S1 and S2 (Figs. 8 and 10): heading, what a row is, the baseline row, the
#: column's name, the paper's named cues, and whether the table ranks up.
MASKING_SECTIONS = {
    "s1_missing": (
        "Fig. 8: one cue missing (S1)",
        "The all-cue agent with one cue held at each of the five fixed values; "
        "R_avg = mean over the five, then mean (and max) over the starts. Ranked "
        "from the most harmful loss (lowest R) down; the paper names its three "
        "most harmful (section 3.1).", "all live", "cue held",
        paper.S1_MOST_HARMFUL, True),
    "s2_single": (
        "Fig. 10: one cue live (S2)",
        "The all-cue agent with only this cue live, the other 11 held at one fixed "
        "value; R = the best of the five, then mean (and max) over the starts. "
        "Baseline: all 12 held. Ranked best first; the paper names the two single "
        "cues that guide soaring (section 3.2).", "none", "cue live",
        paper.S2_EFFECTIVE, False),
}


def _masking_section(summary: dict, key: str) -> list[str]:
    """The heading and introduction of S1's or S2's section."""
    title, intro, *_ = MASKING_SECTIONS[key]
    return [f"## {title}, R in J/kg over the evaluation starts", "", intro, ""]


def _masking_table(summary: dict, key: str) -> list[str]:
    """S1's or S2's ranked table, with the spread over the S0 seeds."""
    _, _, baseline, column, named, ascending = MASKING_SECTIONS[key]
    return _ranked_table(summary[key], baseline, column, named, ascending=ascending,
                         spread=summary.get("masking_by_seed", {}).get(key))


def read_results(run_path: Path) -> Results:
    """results.json, or, where a copy ships without it (docs/paper-run), the
    same record rebuilt from results.csv (the rows it was computed from)."""
    if (run_path / RESULTS_JSON).is_file():
        return Results.read(run_path)
    rows = read_csv(run_path / RESULTS_CSV)
    return Results(rows, aggregate.best_s0_agent(rows),
                   aggregate.summaries(rows)).as_written()


def write_report(run_path: Path, out: Path | None = None) -> Path:
    """Write report.md from run_path's results and manifest into ``out``
    (default run_path; its Files section lists what ``out`` holds)."""
    out = run_path if out is None else out
    summary = read_results(run_path).summary
    manifest = Manifest.read(run_path)
    optimum = optimum_by_start(run_path)
    lines = [
        f"# Study report ({manifest.spec['preset']} preset)", "",
        *_preview(manifest.spec),
        *provenance_lines(manifest), "",
        *_stage_times(manifest.stage_seconds, manifest.stage_peak_memory_mib),
        *untimed_chunks_note(*timed_steps(manifest, manifest.spec)[1:]), "",
        "## Protocol", "", _protocol(manifest.spec), "",
        "## Frames", "", paper.FRAME_NOTE, "",
        *_masking_section(summary, "s1_missing"), *_seed_spread(summary), "",
        *_masking_table(summary, "s1_missing"), "",
        *_masking_section(summary, "s2_single"),
        *_masking_table(summary, "s2_single"), "",
        "## Table 5: pairs by masking (S3), R in J/kg over the eight starts", "",
        *_table5(summary), "",
        "## Fig. 16: retrained combinations (S4), R in J/kg over the eight starts",
        "",
        "Each agent's mean R over the eight starts; per cue set the mean over all "
        "its agents (seeds x training starts) with a 95 % expanded-percentile "
        "bootstrap interval (sweeps/analysis/intervals.py), ranked by that mean. "
        "'Best seeds' is the paper's figure: per training start the seed with the "
        "highest validation R, then the mean over the training starts.", "",
        *_s4_table(summary, optimum), "",
        *s4_evidence_lines(summary),
    ]
    lines += ["", "## Yardsticks: the optimum (B2) and a classical pilot (B3)", "",
              "R in J/kg per evaluation start; fraction = R / optimum at that "
              "start. The optimum is the best R that gradient ascent on the 100 "
              "setpoints finds (run/optimum/): a lower bound on what the glider "
              "can reach, as tight as the preset's restarts and iterations allow. "
              "The pilot is pilots.thermalling (ArduPilot's EKF and circling, "
              "measured inputs only).", "",
              *_yardsticks(summary, optimum), "",
              "## Where we agree and where we differ", "", *_verdicts(summary),
              "", "## Files", "", *_files(out), ""]
    path = out / REPORT
    atomic_write_text(path, "\n".join(lines))
    return path
