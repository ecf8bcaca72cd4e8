"""Pairs by family of S5's conditions (sweeps.analysis.cue_families) on hand-made
fractions: a family's score is the lowest median over its judged conditions, the
grid is symmetric with single cues on the diagonal, and a robust report draws the
section only where every single cue and pair was flown."""

import itertools

import numpy as np

from glider_jax import CUE_NAMES
from sweeps.airs import AIR_CONDITIONS
from sweeps.analysis import cue_families as families
from sweeps.analysis import robust
from sweeps.spec import cue_label


def _medians(flown) -> dict[str, dict[str, float]]:
    """Every set 0.7 everywhere, but tau+V_w (results.csv order: V_w+tau) 0.9
    with 0.5 in Gedeon and V_w alone 0.2 in Allen from 100 m."""
    out = {}
    for cues in flown:
        label = cue_label(cues)
        out[label] = {c: 0.7 for c in AIR_CONDITIONS}
        if set(cues) == {"tau", "V_w"}:
            out[label] = {c: 0.9 for c in AIR_CONDITIONS} | {"gedeon": 0.5}
        if cues == ("V_w",):
            out[label]["allen-100m"] = 0.2
    return out


def _every_pair():
    return [s for n in (1, 2) for s in itertools.combinations(CUE_NAMES, n)]


def test_family_scores_grid_and_section():
    judged = [c for c in AIR_CONDITIONS if c not in robust.STRESS_CONDITIONS]
    medians = families.by_set(_medians(_every_pair()))
    assert families.has_every_pair(medians)
    scores = families.family_scores(medians, judged)
    assert scores["tau+V_w"]["smooth thermals"] == 0.5  # min(paper 0.9, gedeon 0.5)
    assert scores["tau+V_w"]["wind"] == 0.9
    assert scores["V_w"]["Allen"] == 0.2
    grid = families.pair_grid(scores, "smooth thermals")
    t, v = CUE_NAMES.index("tau"), CUE_NAMES.index("V_w")
    assert np.array_equal(grid, grid.T) and np.isfinite(grid).all()
    assert grid[t, v] == 0.5 and grid[v, v] == 0.7
    text = "\n".join(families.section(scores, robust.SOARS))
    assert "| wind | lean-power, shear-log | tau+V_w (0.90) |" in text
    assert "65 of 66 |" in text.split("| smooth thermals |")[1].split("\n")[0]


def test_a_missing_pair_leaves_the_section_out(tmp_path):
    medians = families.by_set(_medians(_every_pair()[:-1]))
    assert not families.has_every_pair(medians)
    fractions = {label: {c: np.array([f]) for c, f in by.items()}
                 for label, by in _medians(_every_pair()[:-1]).items()}
    assert robust._families(tmp_path, fractions, AIR_CONDITIONS) == []
    assert not (tmp_path / families.FIGURE).exists()
    full = {label: {c: np.array([f]) for c, f in by.items()}
            for label, by in _medians(_every_pair()).items()}
    assert robust._families(tmp_path, full, AIR_CONDITIONS)[0].startswith("### Pairs")
    assert (tmp_path / families.FIGURE).read_bytes()[:4] == b"\x89PNG"
