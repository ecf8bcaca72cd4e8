"""The paper's figures from a run folder (matplotlib, Agg). Degrees at this edge.

Every figure has a title saying what it shows and a caption line saying what each
mark is. Colours mean the same in every figure that has them: one colour per
evaluation start (START_COLOURS, paper Fig. 6; docs/study.md, Starts).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from glider_jax import GaussianUpdraft  # noqa: E402
from sweeps.analysis import paper_numbers as paper  # noqa: E402
from sweeps.spec import EVAL_STARTS, cue_label  # noqa: E402
from sweeps.storage.checkpoints import load_metrics  # noqa: E402
from sweeps.storage.schema import (  # noqa: E402
    AGENTS,
    FIGURES,
    OPTIMUM,
    OPTIMUM_TRAJECTORIES,
    TRAJECTORIES,
    Flights,
    Results,
    Trajectories,
    read_agent_table,
)

#: One colour per evaluation start (index into EVAL_STARTS).
START_COLOURS = tuple(plt.get_cmap("tab10").colors[:len(EVAL_STARTS)])
#: The reference category of Figs. 8-13 (all cues live) and the one with none.
BASELINE, NONE = "all live", "none"
#: The updraft every study flight flies in (paper eq. 5), for the maps.
UPDRAFT = GaussianUpdraft()


def _start_name(s: int) -> str:
    x, y = EVAL_STARTS[s]
    return f"start {s} ({x:.0f}, {y:.0f})"


def _save(fig, folder: Path, name: str, caption: str) -> None:
    """Caption line(s) under the axes, then write the PNG."""
    lines = caption.count("\n") + 1
    fig.tight_layout(rect=(0, 0.035 * lines + 0.01, 1, 1))
    fig.text(0.5, 0.008, caption, ha="center", va="bottom", fontsize=8,
             color="0.25")
    fig.savefig(folder / name, dpi=110)
    plt.close(fig)


def _valid(flights: Flights, key: str, i: int) -> np.ndarray:
    """Array ``key`` of flight i over the steps that belong to its episode."""
    return flights.arrays()[key][i][flights.valid[i].astype(bool)]


def _ref(traj: Trajectories, start: int) -> int:
    """Row of the reference flights that flew evaluation start ``start``."""
    return int(np.flatnonzero(traj.reference_start == start)[0])


def _updraft_map(ax, half: float, levels=(1, 2, 4, 6), **kw) -> None:
    """Faint contours of V_w (m/s) on a top view (east right, north up)."""
    e = np.linspace(-half, half, 121)
    east, north = np.meshgrid(e, e)
    w = UPDRAFT.w0 * np.exp(-((north - UPDRAFT.x_c) ** 2 + (east - UPDRAFT.y_c) ** 2)
                            / UPDRAFT.spread)
    ax.contour(east, north, w, levels=levels, colors="0.6", linewidths=0.6, **kw)


def _top_view(ax, half: float, title: str) -> None:
    """Equal-scale top view with the thermal centre marked."""
    _updraft_map(ax, half)
    ax.plot(UPDRAFT.y_c, UPDRAFT.x_c, "k+", ms=12, mew=1.5, label="thermal centre")
    ax.set(xlim=(-half, half), ylim=(-half, half), xlabel="y east (m)",
           ylabel="x north (m)", title=title)
    ax.set_aspect("equal", adjustable="box")


def _half_width(*positions) -> float:
    """Half the side of a square top view centred on the updraft that holds all."""
    reach = max([float(np.abs(p[..., :2]).max()) for p in positions if p.size]
                + [80.0])
    return 10.0 * np.ceil(1.08 * reach / 10.0)


def fig07_reference(traj, folder: Path) -> None:
    """The all-cue agent from (-50, -50): a 3-D view and an equal-scale top view,
    coloured by airspeed, with the start and the thermal centre marked."""
    i = _ref(traj, 0)
    pos, v = _valid(traj.reference, "pos_ned", i), _valid(traj.reference, "airspeed",
                                                         i)
    start = EVAL_STARTS[0]
    half = _half_width(pos)
    fig = plt.figure(figsize=(12, 5.6))
    grid = fig.add_gridspec(1, 3, width_ratios=[1.3, 1, 0.04], left=0.02,
                            right=0.93, bottom=0.14, top=0.88, wspace=0.18)
    ax3 = fig.add_subplot(grid[0], projection="3d")
    top = fig.add_subplot(grid[1])
    norm = plt.Normalize(float(v.min()), float(v.max()))
    h = -pos[:, 2]
    ax3.plot(pos[:, 1], pos[:, 0], h, color="0.7", lw=0.6)
    sc = ax3.scatter(pos[:, 1], pos[:, 0], h, c=v, norm=norm, s=7, cmap="viridis",
                     depthshade=False)
    ax3.plot(pos[:, 1], pos[:, 0], np.zeros_like(h), color="0.75", lw=0.6, ls=":")
    ax3.plot([UPDRAFT.y_c] * 2, [UPDRAFT.x_c] * 2, [0, 1.05 * h.max()], "k-", lw=1.2)
    ax3.scatter([start[1]], [start[0]], [100.0], marker="o", s=50, facecolor="none",
                edgecolor="r", lw=1.5, depthshade=False)
    ax3.set(xlim=(-half, half), ylim=(-half, half), zlim=(0, 1.05 * h.max()),
            xlabel="y east (m)", ylabel="x north (m)", title="(a) 3-D view")
    ax3.set_zlabel("altitude (m)", labelpad=8)
    ax3.set_box_aspect((1, 1, 0.75))
    ax3.tick_params(labelsize=7)
    ax3.view_init(elev=20, azim=-60)
    _top_view(top, half, "(b) top view, equal scale")
    top.plot(pos[:, 1], pos[:, 0], color="0.7", lw=0.6)
    top.scatter(pos[:, 1], pos[:, 0], c=v, norm=norm, s=7, cmap="viridis")
    top.plot(start[1], start[0], "o", mfc="none", mec="r", ms=9, mew=1.5,
             label="start (-50, -50) m, heading north")
    top.legend(fontsize=7, loc="upper right")
    fig.colorbar(sc, cax=fig.add_subplot(grid[2]), label="airspeed V_a (m/s)")
    fig.suptitle("Fig. 7: the all-cue agent (S0) from evaluation start 0 "
                 "(-50, -50) m, 100 s", fontsize=11)
    fig.text(0.5, 0.01, "dots: the glider at the end of each 1 s step, coloured by "
             "airspeed; red circle: start; black line / +: thermal centre (0, 0); "
             "dotted: ground track; grey contours: updraft V_w = 1, 2, 4, 6 m/s",
             ha="center", fontsize=8, color="0.25")
    fig.savefig(folder / "fig07_reference_flight.png", dpi=110)
    plt.close(fig)


def category_order(table: dict) -> list[str]:
    """The categories of a strip figure in the order drawn: BASELINE first, then
    by mean R over the starts (highest first), NONE last."""
    middle = [k for k in table if k not in (BASELINE, NONE)]
    middle.sort(key=lambda k: -np.nan_to_num(np.nanmean(np.asarray(table[k], float)),
                                             nan=-np.inf))
    return ([BASELINE] if BASELINE in table else []) + middle + (
        [NONE] if NONE in table else [])


def _strip(ax, table: dict) -> None:
    """R per category: one dot per evaluation start (its colour), a black bar at
    the mean over the starts; the baseline's mean as a dashed line."""
    labels = category_order(table)
    n = len(EVAL_STARTS)
    drawn = set()
    for i, k in enumerate(labels):
        r = np.asarray(table[k], float)
        for s in np.flatnonzero(np.isfinite(r)):
            offset = 0.5 * (s - (n - 1) / 2) / n
            ax.scatter(i + offset, r[s], s=16, color=START_COLOURS[s],
                       label=_start_name(s) if s not in drawn else None, zorder=3)
            drawn.add(s)
        ax.plot([i - 0.32, i + 0.32], [np.nanmean(r)] * 2, "k-", lw=1.6, zorder=2,
                label="mean over the starts" if i == 0 else None)
    if BASELINE in table:
        ax.axhline(np.nanmean(np.asarray(table[BASELINE], float)), color="k",
                   ls="--", lw=0.7, alpha=0.6, label="all-live mean")
    ax.set_xticks(range(len(labels)), labels, rotation=60, fontsize=8)
    ax.set_xlim(-0.6, len(labels) - 0.4)
    ax.set(ylabel="R (J/kg)")
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.0, 0.5))


def strip_tables(summary: dict) -> dict[str, tuple[dict, str, str, str]]:
    """Figs. 8, 10, 12, 13: file name -> (category -> R per start, title, x-axis
    label, caption), each with the all-live baseline."""
    pairs = summary["s3_pairs"]
    base = {BASELINE: summary["baseline_all_live"]}
    dots = ("dot: one evaluation start (colour); black bar: mean over the starts; "
            "dashed: the all-live mean")
    best = "R with the best of the five fixed values"
    return {
        "fig08_missing_cue.png": (
            {**base, **summary["s1_missing"]},
            "Fig. 8 (S1): the all-cue agent with one cue missing",
            "cue held at a fixed value (R_avg: mean over the five fixed values)",
            dots + ".\nPaper's most harmful to lose (section 3.1): "
            f"{', '.join(paper.S1_MOST_HARMFUL)}."),
        "fig10_single_cue.png": (
            {**base, **summary["s2_single"]},
            "Fig. 10 (S2): the all-cue agent with only one cue live",
            f"the only live cue, the other 11 held ('none': all 12 held; {best})",
            dots + ".\nPaper's single cues that guide soaring (section 3.2): "
            f"{', '.join(paper.S2_EFFECTIVE)}."),
        "fig12_tau_pairs.png": (
            {**base, **{k: v for k, v in pairs.items() if "tau" in k.split("+")}},
            "Fig. 12 (S3): the all-cue agent with only tau + X live",
            f"the live pair, the other 10 cues held ({best})",
            dots + ".\nThe paper's means and maxima: Table 5 in report.md."),
        "fig13_aw_pairs.png": (
            {**base, **{k: v for k, v in pairs.items() if "a_w" in k.split("+")}},
            "Fig. 13 (S3): the all-cue agent with only a_w + X live",
            f"the live pair, the other 10 cues held ({best})",
            dots + "."),
    }


def fig_strips(summary: dict, folder: Path) -> None:
    """Figs. 8, 10, 12, 13: R over the evaluation starts per cue setting."""
    for name, (table, title, xlabel, caption) in strip_tables(summary).items():
        fig, ax = plt.subplots(figsize=(10, 4.6))
        _strip(ax, table)
        ax.set_title(title + ", ordered by mean R", fontsize=10)
        ax.set_xlabel(xlabel, fontsize=8)
        _save(fig, folder, name, caption)


def fig14_attitude(traj, folder: Path) -> None:
    """Pitch and roll over time from (-50, -50) and (50, 50)."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
    roll = abs(paper.CIRCLING_ROLL_DEG)
    for ax, s in zip(axes, (0, 4), strict=True):
        e = np.degrees(_valid(traj.reference, "euler", _ref(traj, s)))
        t = np.arange(1, len(e) + 1)
        ax.plot(t, e[:, 1], label="pitch theta")
        ax.plot(t, e[:, 0], label="roll phi")
        ax.axhline(roll, color="0.5", ls="--", lw=0.8,
                   label=f"paper's circling roll, {roll:.0f} deg (mirrored)")
        ax.set(title=_start_name(s) + " m", xlabel="t (s)", ylabel="angle (deg)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle("Fig. 14: attitude of the all-cue agent (S0) from two evaluation "
                 "starts", fontsize=10)
    _save(fig, folder, "fig14_attitude.png",
          "lines: pitch and roll at the end of each 1 s step; dashed: the paper's "
          f"circling roll of {paper.CIRCLING_ROLL_DEG:.0f} deg, sign flipped for our "
          "NED frame (report, Frames)")


def fig16_retrained(summary: dict, folder: Path) -> None:
    """Per combo and training start: the seeds' mean R with its 95 % interval,
    every seed, the kept seed; per combo the mean over all its agents."""
    groups = summary["s4_groups"]
    order = [g["group"] for g in summary["s4_intervals"]]  # best first
    combos = sorted(dict.fromkeys(k.split("@")[0] for k in groups),
                    key=lambda c: order.index(c) if c in order else len(order))
    starts = list(dict.fromkeys(k.split("@")[1] for k in groups))
    width = 0.8 / (len(starts) + 1)
    fig, ax = plt.subplots(figsize=(11, 4.6))
    for j, s in enumerate(starts):
        x = np.arange(len(combos)) + j * width
        g = [groups.get(f"{c}@{s}", {}) for c in combos]
        mean = np.array([v.get("seeds_mean", np.nan) for v in g], float)
        err = _error_bars(mean, [v.get("seeds_low", np.nan) for v in g],
                          [v.get("seeds_high", np.nan) for v in g])
        ax.bar(x, mean, width, yerr=err, capsize=2, label=f"trained from ({s}) m",
               color=f"C{j}", alpha=0.75, error_kw={"lw": 0.8})
        for xi, v in zip(x, g, strict=True):
            seeds = np.asarray(v.get("seed_means", []), float)
            ax.plot(np.full(seeds.shape, xi), seeds, "k.", ms=3,
                    label="each seed" if j == 0 and xi == x[0] else None)
            ax.plot(xi, v.get("best_mean", np.nan), "w*", ms=7, mec="k", mew=0.6,
                    label="kept seed (by validation R)" if j == 0 and xi == x[0]
                    else None)
    by = {g["group"]: g for g in summary["s4_intervals"]}
    x = np.arange(len(combos)) + len(starts) * width
    mean = np.array([by[c]["mean"] for c in combos], float)
    ax.errorbar(x, mean, yerr=_error_bars(mean, [by[c]["low"] for c in combos],
                                          [by[c]["high"] for c in combos]),
                fmt="kD", ms=4, capsize=3, label="all agents of the cue set")
    ax.set_xticks(np.arange(len(combos)) + 0.4 - width / 2, combos, rotation=30)
    ax.axhline(0, color="k", lw=0.5)
    ax.set(ylabel="mean R over the eight starts (J/kg)")
    ax.set_title("Fig. 16 (S4): agents retrained with only these cues, best cue set "
                 "first", fontsize=10)
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.0, 0.5))
    _save(fig, folder, "fig16_retrained.png",
          "bar: mean over a training start's seeds, with its 95 % bootstrap "
          "interval; dot: one seed; star: the seed kept by validation R (the "
          "paper's figure);\ndiamond: mean over all the cue set's agents with its "
          "95 % interval. Paper's best: " + ", ".join(paper.S4_RANKING_TOP))


def _error_bars(mean, low, high) -> np.ndarray:
    """(2, n) distances below and above ``mean`` (0 where an interval is NaN)."""
    mean = np.asarray(mean, float)
    return np.nan_to_num(np.stack([mean - np.asarray(low, float),
                                   np.asarray(high, float) - mean]), nan=0.0)


def _start_marks(ax, starts) -> None:
    for s in starts:
        x, y = EVAL_STARTS[s]
        ax.plot(y, x, "o", mfc="none", mec=START_COLOURS[s], ms=8, mew=1.5)


def fig17_trajectories(summary: dict, traj, folder: Path) -> None:
    """Top views of the best tau+V_w and tau+a_w agents from the eight starts,
    on one equal scale, one colour per start."""
    agents = traj.s4_agent
    s4_starts = traj.reference_start
    half = _half_width(traj.s4.pos_ned[traj.s4.valid.astype(bool)])
    fig, axes = plt.subplots(1, 2, figsize=(11.5, 5.4), sharex=True, sharey=True)
    for ax, combo in zip(axes, ("tau+V_w", "tau+a_w"), strict=True):
        best = [v for k, v in summary["s4_groups"].items() if k.startswith(combo + "@")]
        if not best:
            _top_view(ax, half, f"{combo}: not retrained in this run")
            continue
        agent = max(best, key=lambda g: g["best_mean"])["best_agent"]
        _top_view(ax, half, f"{combo}: agent {agent}, the best group's best seed")
        for i, s in zip(np.flatnonzero(agents == agent), s4_starts, strict=True):
            p = traj.s4.flown(i)
            ax.plot(p[:, 1], p[:, 0], lw=0.9, color=START_COLOURS[s],
                    label=_start_name(s))
        _start_marks(ax, s4_starts)
    handles, labels = axes[0].get_legend_handles_labels()
    h1, l1 = axes[1].get_legend_handles_labels()
    by_label = dict(zip(labels + l1, handles + h1, strict=True))
    fig.legend(by_label.values(), by_label.keys(), fontsize=7, loc="center right")
    fig.suptitle("Fig. 17 (S4): top views of the best retrained tau + V_w and "
                 "tau + a_w agents from the evaluation starts", fontsize=10)
    fig.tight_layout(rect=(0, 0.05, 0.84, 1))
    fig.text(0.5, 0.01, "line: one flight (100 s or until a break condition), "
             "colour = its evaluation start; circle: the start (heading north); "
             "+: thermal centre; grey: V_w = 1, 2, 4, 6 m/s", ha="center", fontsize=8,
             color="0.25")
    fig.savefig(folder / "fig17_trajectories.png", dpi=110)
    plt.close(fig)


def fig_yardsticks(run_path: Path, traj, folder: Path) -> None:
    """Top views from two starts: the optimum (B2), the best all-cue agent and
    the classical pilot (B3)."""
    opt_file = run_path / OPTIMUM / OPTIMUM_TRAJECTORIES
    opt = dict(np.load(opt_file)) if opt_file.is_file() else None
    flights = {}
    for s in (0, 4):
        flights[s] = [traj.reference.flown(_ref(traj, s))]
        b = int(np.flatnonzero(traj.b3_start == s)[0])
        flights[s].append(traj.b3.flown(b))
        if opt is not None:
            i = int(np.argmin(np.abs(opt["start_xy"] - EVAL_STARTS[s]).sum(axis=1)))
            flights[s].append(opt["pos_ned"][i])
    half = _half_width(*[p for f in flights.values() for p in f])
    fig, axes = plt.subplots(1, 2, figsize=(11, 5.4), sharex=True, sharey=True)
    styles = [("best all-cue agent (S0)", "C0", "-"),
              ("classical pilot (B3)", "C1", "-"), ("optimum (B2)", "k", "--")]
    for ax, s in zip(axes, (0, 4), strict=True):
        _top_view(ax, half, _start_name(s) + " m")
        for p, (label, colour, ls) in zip(flights[s], styles, strict=False):
            ax.plot(p[:, 1], p[:, 0], color=colour, ls=ls, lw=1, label=label)
        x, y = EVAL_STARTS[s]
        ax.plot(y, x, "o", mfc="none", mec="r", ms=9, mew=1.5, label="start")
        ax.legend(fontsize=7, loc="upper right")
    fig.suptitle("Yardsticks: the all-cue agent beside the optimum (B2) and the "
                 "classical pilot (B3), top views", fontsize=10)
    _save(fig, folder, "fig_yardsticks.png",
          "lines: one 100 s flight each from the same start (heading north); "
          "+: thermal centre; grey: V_w = 1, 2, 4, 6 m/s; R of each: report.md, "
          "Yardsticks")


def training_curves(run_path: Path, folder: Path) -> None:
    metrics = load_metrics(run_path)
    meta = read_agent_table(run_path / AGENTS)
    fig, ax = plt.subplots(figsize=(10, 4.4))
    labels = [f"{a['group']} {cue_label(a['cues'])}" for a in meta.agents]
    for label in dict.fromkeys(labels):
        rows = [i for i, lab in enumerate(labels) if lab == label]
        curve = np.nanmean(metrics["mean_return"][rows], axis=0)
        steps = np.arange(1, len(curve) + 1) * meta.config["log_interval"]
        ax.plot(steps, curve, label=f"{label} ({len(rows)} agent"
                                    f"{'s' if len(rows) > 1 else ''})")
    ax.set(xlabel="environment steps per agent (1 s each)",
           ylabel="mean training-episode R (J/kg)")
    ax.set_title("Training curves of the S0 and S4 agents, per cue set", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.0, 0.5))
    _save(fig, folder, "training_curves.png",
          "line: mean over the group's agents (seeds and training starts) of the "
          "R of the training episodes ending in each logging interval")


def make_all(run_path: Path) -> list[Path]:
    """Write every figure into run_path/figures; returns their paths."""
    folder = run_path / FIGURES
    folder.mkdir(exist_ok=True)
    summary = Results.read(run_path).summary
    traj = Trajectories.load(run_path / TRAJECTORIES)
    fig07_reference(traj, folder)
    fig_strips(summary, folder)
    fig14_attitude(traj, folder)
    fig16_retrained(summary, folder)
    fig17_trajectories(summary, traj, folder)
    fig_yardsticks(run_path, traj, folder)
    training_curves(run_path, folder)
    return sorted(folder.glob("*.png"))
