"""Which cues a glider needs in real air, per family of S5's conditions (issue 35):
the median agent's R / optimum of every single cue and pair, its worst over each
family's conditions, as a 12 x 12 map per family (matplotlib, Agg).

A family's score for a cue set is the lowest median fraction over the family's
conditions, the stress case left out (STRESS_CONDITIONS): a set soars in a
family where that score is SOARS or more.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np

from glider_jax import CUE_NAMES
from sweeps.analysis.combinatorial import cues_of, set_label

#: S5's stress case (issue 35): in every table, but no verdict on where a cue set
#: soars depends on it (MIL-F-8785C's moderate level assumes a wind of 1.5 times
#: the glider's airspeed at low altitude).
STRESS_CONDITIONS: tuple[str, ...] = ("turbulence-moderate",)
#: A cue set soars in a condition where its median agent keeps at least this
#: R / optimum (issue 35's bar).
SOARS = 0.6
#: S5's conditions by family (issue 35's six), the paper's air first.
FAMILIES: dict[str, tuple[str, ...]] = {
    "smooth thermals": ("paper", "gedeon"),
    "Allen": ("allen-300m", "allen-100m"),
    "several thermals": ("two-thermals", "four-thermals"),
    "wind": ("lean-power", "shear-log"),
    "turbulence": ("turbulence-light", "turbulence-moderate"),
    "noise": ("noise-low", "noise-high"),
}
#: robust.png's companion in a folder that flew every single cue and pair.
FIGURE = "pairs_by_family.png"


def by_set(medians: dict[str, dict[str, float]]) -> dict[str, dict[str, float]]:
    """``medians`` keyed by B1's set labels (sweeps.analysis.combinatorial.set_label:
    tau and a_w first), whatever order results.csv wrote the cues in."""
    return {set_label(cues_of(label)): by for label, by in medians.items()}


def has_every_pair(medians: dict[str, dict[str, float]]) -> bool:
    """Whether the cue sets flown include all 12 single cues and all 66 pairs."""
    return all(set_label(s) in medians for n in (1, 2)
               for s in itertools.combinations(CUE_NAMES, n))


def judged(family: str) -> tuple[str, ...]:
    """The family's conditions that its score is taken over (no stress case)."""
    return tuple(c for c in FAMILIES[family] if c not in STRESS_CONDITIONS)


def family_scores(medians: dict[str, dict[str, float]], flown
                  ) -> dict[str, dict[str, float]]:
    """{cue set: {family: its lowest median fraction over the family's judged
    conditions among ``flown``}} (``medians``: {cue set: {condition: median
    agent's fraction}}; a family with none of them flown is left out)."""
    out: dict[str, dict[str, float]] = {}
    for cue_set, by in medians.items():
        out[cue_set] = {}
        for family in FAMILIES:
            conds = [c for c in judged(family) if c in flown and c in by]
            if conds:
                out[cue_set][family] = min(by[c] for c in conds)
    return out


def pair_grid(scores: dict[str, dict[str, float]], family: str) -> np.ndarray:
    """12 x 12: cell (i, j) the pair of cues i and j's score in ``family``, the
    single cues on the diagonal; NaN where a set was not flown."""
    n = len(CUE_NAMES)
    grid = np.full((n, n), np.nan)
    for i, j in itertools.product(range(n), repeat=2):
        label = set_label({CUE_NAMES[i], CUE_NAMES[j]})
        grid[i, j] = scores.get(label, {}).get(family, np.nan)
    return grid


def section(scores: dict[str, dict[str, float]], soars: float) -> list[str]:
    """The report's lines: per family the best pair and single cue, how many
    pairs soar there, and the figure."""
    families = [f for f in FAMILIES if any(f in s for s in scores.values())]
    lines = ["### Pairs by family of conditions", "",
             f"Per family, a cue set's score is its median agent's lowest R / "
             f"optimum over the family's conditions (the stress case left out); "
             f"it soars there at {soars} or more ({FIGURE}).", "",
             "| family | conditions | best pair | best single cue | pairs that soar |",
             "|---|---|---|---|---:|"]
    for f in families:
        pairs = {p: s[f] for p, s in scores.items()
                 if len(cues_of(p)) == 2 and f in s}
        singles = {c: scores[c][f] for c in CUE_NAMES if f in scores.get(c, {})}
        best, one = max(pairs, key=pairs.get), max(singles, key=singles.get)
        lines.append(f"| {f} | {', '.join(judged(f))} | {best} ({pairs[best]:.2f})"
                     f" | {one} ({singles[one]:.2f}) | "
                     f"{sum(v >= soars for v in pairs.values())} of {len(pairs)} |")
    return lines + [""]


def figure(scores: dict[str, dict[str, float]], folder: Path, soars: float
           ) -> None:
    """Six 12 x 12 maps, one per family: each pair's score, singles on the
    diagonal, cells below ``soars`` in white text."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    families = [f for f in FAMILIES if any(f in s for s in scores.values())]
    fig, axes = plt.subplots(2, 3, figsize=(15, 10.5), squeeze=False)
    for ax, family in itertools.zip_longest(axes.flat, families):
        if family is None:
            ax.axis("off")
            continue
        grid = pair_grid(scores, family)
        image = ax.imshow(grid, cmap="viridis", vmin=0.0, vmax=1.0)
        for i, j in itertools.product(range(len(CUE_NAMES)), repeat=2):
            if np.isfinite(grid[i, j]):
                ax.text(j, i, f"{grid[i, j]:.2f}"[1:] if 0 <= grid[i, j] < 1
                        else f"{grid[i, j]:.1f}", ha="center", va="center",
                        fontsize=5, color="w" if grid[i, j] < soars else "k")
        ax.set_xticks(range(len(CUE_NAMES)), CUE_NAMES, rotation=60, fontsize=7)
        ax.set_yticks(range(len(CUE_NAMES)), CUE_NAMES, fontsize=7)
        ax.set_title(f"{family}: {', '.join(judged(family))}", fontsize=9)
    fig.colorbar(image, ax=axes, shrink=0.6, label="lowest median R / optimum")
    fig.suptitle("Every pair of live cues in real air, per family of conditions "
                 "(diagonal: one cue)")
    fig.text(0.5, 0.01, f"cell (i, j): the median agent of the pair's lowest R / "
             f"optimum over the family's conditions (the stress case left out); "
             f"white text: below {soars}", ha="center", fontsize=8, color="0.25")
    fig.savefig(folder / FIGURE, dpi=110)
    plt.close(fig)
