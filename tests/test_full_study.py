"""B1, the full combinatorial study: its 91 cue sets, its numbers against results.csv
computed here independently, its bootstrap ranks, and the tiny preset end to end."""

from __future__ import annotations

import csv
import itertools
import json
from collections import defaultdict

import numpy as np
import pytest

from glider_jax import CUE_NAMES
from sweeps.analysis import combinatorial as b1
from sweeps.analysis import combinatorial_figures as figs
from sweeps.analysis.intervals import probability_best, rank_probabilities
from sweeps.spec import FULL_PRESETS, full_cue_sets
from sweeps.stages.train import padded_size
from sweeps.storage.schema import RUN_LOCK, read_summary


def test_the_91_sets_are_the_singles_pairs_leave_one_outs_and_all():
    sets = [frozenset(s) for s in full_cue_sets()]
    assert len(sets) == len(set(sets)) == 91
    by_size = defaultdict(set)
    for s in sets:
        by_size[len(s)].add(s)
    assert by_size[1] == {frozenset([c]) for c in CUE_NAMES}
    assert by_size[2] == {frozenset(p) for p in itertools.combinations(CUE_NAMES, 2)}
    assert by_size[11] == {frozenset(CUE_NAMES) - {c} for c in CUE_NAMES}
    assert by_size[12] == {frozenset(CUE_NAMES)}
    assert sorted(by_size) == [1, 2, 11, 12]
    full = FULL_PRESETS["full"]
    assert len(full.agents()) == 91 * 3 * 3 == 819


def test_set_labels_ignore_order_and_name_pairs_as_the_paper_does():
    assert b1.set_label(("V_w", "tau")) == b1.set_label(("tau", "V_w")) == "tau+V_w"
    assert b1.set_label(("a_w", "tau")) == "tau+a_w"
    assert b1.set_label(("q", "a_w")) == "a_w+q"
    assert b1.set_label(CUE_NAMES) == "all"
    assert b1.set_label(set(CUE_NAMES) - {"p"}) == "all but p"
    assert b1.cues_of("all") == frozenset(CUE_NAMES)


def test_padding_fills_every_device():
    assert padded_size(819, 2) == 820
    assert padded_size(6, 4) == 8 and padded_size(6, 3) == 6
    assert padded_size(1, 1) == 1


def test_rank_probabilities_are_distributions_and_agree_with_p_best():
    rng = np.random.default_rng(4)
    groups = {g: m + rng.normal(0.0, 300.0, 9) for g, m in
              (("a", 5000.0), ("b", 4900.0), ("c", 1000.0))}
    probs = rank_probabilities(groups, seed=7, resamples=4000)
    table = np.stack(list(probs.values()))
    np.testing.assert_allclose(table.sum(axis=0), 1.0)
    np.testing.assert_allclose(table.sum(axis=1), 1.0)
    best = probability_best(groups, seed=7, resamples=4000)
    for g in groups:
        assert probs[g][0] == pytest.approx(best[g])
    assert probs["c"][2] == 1.0  # 4,000 J/kg below the others: always last


def test_gains_are_the_pair_minus_the_better_single():
    pairs = np.array([[10.0, 30.0], [30.0, 20.0]])
    gains = b1.gain_matrix(pairs)
    assert gains[0, 1] == gains[1, 0] == 10.0
    assert np.isnan(gains[0, 0])


@pytest.fixture
def synthetic_csv(tmp_path):
    """results.csv as B1 writes it (labels in full_cue_sets' order), 3 agents a
    set from 2 starts, R drawn at random."""
    from sweeps.spec import cue_label
    from sweeps.storage.results import write_csv

    rng = np.random.default_rng(5)
    rows, agent = [], 0
    for cues in full_cue_sets():
        for _ in range(3):
            for start in (0, 4):
                rows.append({"stage": "B1", "cues_live": cue_label(cues),
                             "agent": agent, "eval_start": start,
                             "R": float(rng.normal(3000.0, 1500.0))})
            agent += 1
    path = tmp_path / "results.csv"
    write_csv(path, rows)
    return path


def test_heat_map_cells_match_a_synthetic_results_csv(synthetic_csv, tmp_path):
    from sweeps.storage.results import read_csv

    means = _csv_means(synthetic_csv)
    want = np.array([[means[frozenset({a, b})] for b in CUE_NAMES]
                     for a in CUE_NAMES])
    summary = b1.summary(read_csv(synthetic_csv), optimum_mean=6000.0)
    drawn = figs.fig_pairs(np.asarray(summary["pair_matrix"], float), tmp_path)
    np.testing.assert_allclose(np.asarray(drawn), want, rtol=1e-12)
    gains = np.asarray(summary["gain_matrix"])
    i, j = CUE_NAMES.index("tau"), CUE_NAMES.index("V_w")
    assert gains[i, j] == pytest.approx(want[i, j] - max(want[i, i], want[j, j]))
    assert summary["n_agents"]["tau+V_w"] == 3


@pytest.fixture(scope="module")
def full_tiny(full_tiny_process):
    """B1's tiny preset end to end (conftest's, made once per session)."""
    return full_tiny_process


def _csv_means(path) -> dict[frozenset, float]:
    """Per cue set: the mean over agents of each agent's mean R over its starts,
    straight from the CSV text."""
    per_agent = defaultdict(list)
    with path.open() as f:
        for r in csv.DictReader(f):
            cues = (frozenset(CUE_NAMES) if r["cues_live"] == "all"
                    else frozenset(r["cues_live"].split("+")))
            per_agent[(cues, int(r["agent"]))].append(float(r["R"]))
    by_set = defaultdict(list)
    for (cues, _), values in per_agent.items():
        by_set[cues].append(sum(values) / len(values))
    return {s: sum(v) / len(v) for s, v in by_set.items()}


@pytest.mark.slow  # the tiny preset end to end: about 90 s
def test_results_have_every_agent_from_every_start(full_tiny):
    spec = FULL_PRESETS["tiny"]
    with (full_tiny / "results.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 91 * spec.s4_seeds * len(spec.eval_starts)
    assert {r["stage"] for r in rows} == {"B1"}
    assert {int(r["eval_start"]) for r in rows} == set(spec.eval_starts)
    n_chunks = spec.total_steps // spec.chunk_steps
    assert {int(r["kept_chunk"]) for r in rows} <= set(range(n_chunks))
    for name in (figs.HEATMAP, figs.GAINS, figs.LEAVE_ONE_OUT, figs.TOP):
        assert (full_tiny / "figures" / name).stat().st_size > 10_000
    report = (full_tiny / "report.md").read_text()
    for heading in ("## The best pair", "## The paper's S4 conclusions",
                    "## Leave one out", "## What each cue adds"):
        assert heading in report


@pytest.mark.slow  # the tiny preset end to end: about 90 s
def test_heat_map_cells_match_results_csv(full_tiny, tmp_path):
    means = _csv_means(full_tiny / "results.csv")
    want = np.array([[means[frozenset({a, b})] for b in CUE_NAMES]
                     for a in CUE_NAMES])
    summary = read_summary(full_tiny)
    drawn = figs.fig_pairs(np.asarray(summary["pair_matrix"], float), tmp_path)
    np.testing.assert_allclose(np.asarray(drawn), want, rtol=1e-9)
    loo = {r["cue"]: r["mean"] for r in summary["leave_one_out"]}
    for cue in CUE_NAMES:
        assert loo[cue] == pytest.approx(means[frozenset(CUE_NAMES) - {cue}])
    ranked = [r["mean"] for r in summary["ranking"]]
    assert ranked == sorted(ranked, reverse=True) and len(ranked) == 91


@pytest.mark.slow  # the tiny preset end to end: about 90 s
def test_resume_of_a_finished_run_rewrites_nothing(full_tiny):
    from sweeps.cli import main

    def listing():  # the manifest records the devices of every attempt, and
        # the lock file names its last holder (this process)
        return sorted((str(p.relative_to(full_tiny)), p.stat().st_mtime_ns)
                      for p in full_tiny.rglob("*")
                      if p.name not in ("manifest.json", RUN_LOCK))

    before = listing()
    assert main(["full", "--resume", str(full_tiny)]) == 0
    assert listing() == before  # nothing retrained, flown or drawn again
    manifest = json.loads((full_tiny / "manifest.json").read_text())
    assert manifest["stages_done"] == ["train", "evaluate", "optimum", "figures",
                                       "report"]
