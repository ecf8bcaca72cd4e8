"""B1's figures from a run folder (matplotlib, Agg): the pair heat map, what each
cue adds, leave-one-out and the top 15. Each says what a cell, bar or line is."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from glider_jax import CUE_NAMES  # noqa: E402
from sweeps.analysis import combinatorial as b1  # noqa: E402
from sweeps.analysis import paper_numbers as paper  # noqa: E402
from sweeps.analysis.figures import _save  # noqa: E402
from sweeps.analysis.report import optimum_by_start  # noqa: E402
from sweeps.spec import S4_COMBOS  # noqa: E402
from sweeps.storage.results import read_csv, write_json  # noqa: E402
from sweeps.storage.schema import (  # noqa: E402
    FIGURES,
    RESULTS_CSV,
    SUMMARY,
    Manifest,
)

HEATMAP = "b1_pairs_heatmap.png"
GAINS = "b1_cue_gains.png"
LEAVE_ONE_OUT = "b1_leave_one_out.png"
TOP = "b1_top15.png"
TOP_N = 15


def _cells(ax, matrix: np.ndarray, fmt: str) -> None:
    """Write each finite cell's value (kJ/kg) in it."""
    for i in range(matrix.shape[0]):
        for j in range(matrix.shape[1]):
            if np.isfinite(matrix[i, j]):
                ax.text(j, i, fmt.format(matrix[i, j] / 1000.0), ha="center",
                        va="center", fontsize=6)


def _cue_axes(ax) -> None:
    ax.set_xticks(range(len(CUE_NAMES)), CUE_NAMES, rotation=60)
    ax.set_yticks(range(len(CUE_NAMES)), CUE_NAMES)


def _paper_marks(ax) -> None:
    """Outline the cells of the paper's nine S4 sets (both halves of a pair)."""
    for combo in S4_COMBOS:
        i, j = (CUE_NAMES.index(c) for c in (combo * 2)[:2])
        for a, b in {(i, j), (j, i)}:
            ax.add_patch(plt.Rectangle((b - 0.5, a - 0.5), 1, 1, fill=False,
                                       edgecolor="k", linewidth=1.6))


def fig_pairs(pairs: np.ndarray, folder: Path, who: str = "9 agents"):
    """12 x 12 mean R of each pair, the single cues on the diagonal; returns
    the figure's image (its array: the cells drawn)."""
    fig, ax = plt.subplots(figsize=(7.2, 6.4))
    image = ax.imshow(pairs, cmap="viridis")
    _cells(ax, pairs, "{:.1f}")
    _paper_marks(ax)
    _cue_axes(ax)
    fig.colorbar(image, ax=ax, label="mean R over agents and starts (J/kg)")
    ax.set_title("B1: every pair of live cues retrained (diagonal: one cue)")
    data = image.get_array()
    _save(fig, folder, HEATMAP,
          f"Cell (i, j): mean over {who} of each one's mean R over the starts, "
          "kJ/kg;\nthe matrix is symmetric. Black outline: the "
          "paper's nine S4 sets.")
    return data


def fig_gains(gains: np.ndarray, folder: Path) -> None:
    """What each cue adds to each other: R(pair) - the better single, J/kg."""
    fig, ax = plt.subplots(figsize=(7.2, 6.4))
    bound = float(np.nanmax(np.abs(gains))) if np.isfinite(gains).any() else 1.0
    image = ax.imshow(gains, cmap="RdBu", vmin=-bound, vmax=bound)
    _cells(ax, gains, "{:+.1f}")
    _cue_axes(ax)
    fig.colorbar(image, ax=ax, label="R(pair) - max(R(i alone), R(j alone)) (J/kg)")
    ax.set_title("B1: what two cues give together beyond the better one alone")
    _save(fig, folder, GAINS, "Cell (i, j), kJ/kg: blue, the pair soars better "
          "than either cue alone; red, worse than the better one. Means over "
          "each set's agents.")


def _interval_dots(ax, table: list[dict], labels: list[str], colours) -> None:
    """One row per set, first at the top: a dot at the mean, whiskers to the
    interval (an axis that fits them, not from zero: the differences show)."""
    y = np.arange(len(table))[::-1]
    mean = np.array([r["mean"] for r in table])
    low = np.array([r["low"] for r in table])
    high = np.array([r["high"] for r in table])
    err = np.nan_to_num(np.stack([mean - low, high - mean]), nan=0.0)
    for k, colour in enumerate(colours):
        ax.errorbar(mean[k], y[k], xerr=err[:, k:k + 1], fmt="o", color=colour,
                    capsize=3)
    ax.set_yticks(y, labels)
    ax.grid(axis="x", alpha=0.3)


def fig_leave_one_out(table: list[dict], everything: float, folder: Path,
                      who: str = "9 agents") -> None:
    """Mean R without each cue, intervals, beside the paper's S1 ranking."""
    fig, ax = plt.subplots(figsize=(7.0, 5.0))
    labels = []
    for r in table:
        mark = (f"  (paper S1 #{paper.S1_MOST_HARMFUL.index(r['cue']) + 1})"
                if r["cue"] in paper.S1_MOST_HARMFUL else "")
        labels.append(f"all but {r['cue']}{mark}")
    _interval_dots(ax, table, labels, ["C0"] * len(table))
    ax.axvline(everything, color="k", linestyle="--", label="all 12 cues")
    ax.set_xlabel("mean R over agents and starts (J/kg)")
    ax.legend(loc="lower left")
    ax.set_title("B1: leave one cue out, retrained (the costliest loss at the top)")
    _save(fig, folder, LEAVE_ONE_OUT,
          f"Dot: mean over {who}; whisker: 95 % expanded-percentile bootstrap "
          "interval over the agents.\n'paper S1 #k': the paper's k-th most harmful "
          "missing cue (Fig. 8, masking one agent, not retraining).")


def fig_top(ranked: list[dict], optimum: float, folder: Path,
            who: str = "9 agents") -> None:
    """The best TOP_N cue sets with intervals, the optimum as a line."""
    top = ranked[:TOP_N]
    fig, ax = plt.subplots(figsize=(7.0, 5.6))
    paper_sets = {b1.set_label(c) for c in S4_COMBOS}
    colours = ["C1" if r["group"] in paper_sets else "C0" for r in top]
    _interval_dots(ax, top, [r["group"] for r in top], colours)
    if np.isfinite(optimum):
        ax.axvline(optimum, color="k", linestyle="--", label="optimum (B2)")
        ax.legend(loc="upper left")
    ax.set_xlabel("mean R over agents and starts (J/kg)")
    ax.set_title(f"B1: the {len(top)} best cue sets of 91")
    _save(fig, folder, TOP, f"Dot: mean over {who}; whisker: 95 % bootstrap "
          "interval;\norange: one of the paper's nine S4 sets. Dashed: B2's mean "
          "over the evaluation starts.")


def agents_text(summary: dict) -> str:
    """'9 agents (3 training starts x 3 seeds)': who a set's mean is over."""
    n = max(summary["n_agents"].values())
    return (f"{n} agents ({summary['train_starts']} training starts x "
            f"{summary['seeds']} seeds)")


def make_all(run_path: Path) -> list[Path]:
    """summary.json and every B1 figure into run_path/figures/."""
    folder = run_path / FIGURES
    folder.mkdir(exist_ok=True)
    rows = read_csv(run_path / RESULTS_CSV)
    optimum = float(np.nanmean(optimum_by_start(run_path)))
    summary = b1.summary(rows, optimum)
    spec = Manifest.read(run_path).spec
    summary.update(train_starts=len(spec["s4_train_starts"]), seeds=spec["s4_seeds"])
    write_json(run_path / SUMMARY, summary)
    who = agents_text(summary)
    fig_pairs(np.asarray(summary["pair_matrix"], float), folder, who)
    fig_gains(np.asarray(summary["gain_matrix"], float), folder)
    everything = summary["set_means"].get("all", np.nan)
    fig_leave_one_out(summary["leave_one_out"], everything, folder, who)
    fig_top(summary["ranking"], optimum, folder, who)
    return [folder / n for n in (HEATMAP, GAINS, LEAVE_ONE_OUT, TOP)]

