"""The study's numbers recomputed from the tiny run's results.csv (and
optimum/optimum.csv), independently of sweeps.analysis (aggregate, report).

The reduction rules are the study's (docs/study.md): S0's reference agent is the
seed with the highest validation R (ties: the lowest index); S1 (one cue held)
averages R over the five fixed values, S2 and S3 (cues live, the rest held)
take the best of them; Table 5 is the mean and the max over the flown starts;
S4's best seed per (combination, training start) is again the one with the
highest validation R; R / optimum divides by B2's R at the same start. They are
written here with plain loops over the CSV rows and compared with results.json's
summary and with the numbers printed in report.md.
"""

from __future__ import annotations

import json
import re
from collections import defaultdict

import numpy as np
import pytest

from glider_jax import CUE_NAMES
from sweeps.spec import EVAL_STARTS, FIXED_CHOICES, preset
from sweeps.storage.results import read_csv

N = len(EVAL_STARTS)


@pytest.fixture(scope="module")
def study(tiny_run):
    rows = read_csv(tiny_run / "results.csv")
    summary = json.loads((tiny_run / "results.json").read_text())["summary"]
    optimum = read_csv(tiny_run / "optimum" / "optimum.csv")
    report = (tiny_run / "report.md").read_text()
    return rows, summary, optimum, report


def _flown() -> list[int]:
    return sorted(preset("tiny").eval_starts)


def _best_by_validation(candidates: dict[int, float]) -> int:
    """The agent index with the highest validation R; ties: the lowest index."""
    best = None
    for agent in sorted(candidates):
        if best is None or candidates[agent] > candidates[best]:
            best = agent
    return best


def _baseline(rows) -> tuple[int, np.ndarray]:
    val = {r["agent"]: r["validation_R"] for r in rows if r["stage"] == "S0"}
    best = _best_by_validation(val)
    out = np.full(N, np.nan)
    for r in rows:
        if r["stage"] == "S0" and r["agent"] == best:
            out[r["eval_start"]] = r["R"]
    return best, out


def _by_choice(rows, stage: str, key: str, agent: int | None = None
               ) -> dict[str, dict[int, dict]]:
    """{label: {start: {fixed_choice: R}}} for one masking stage, of ``agent``
    (default: the kept S0 seed, whose flights the figures show)."""
    agent = _baseline(rows)[0] if agent is None else agent
    out: dict[str, dict[int, dict]] = defaultdict(lambda: defaultdict(dict))
    for r in rows:
        if r["stage"] == stage and r["agent"] == agent:
            label = r[key]
            assert r["fixed_choice"] not in out[label][r["eval_start"]]
            out[label][r["eval_start"]][r["fixed_choice"]] = r["R"]
    return out


def _reduce(table, how) -> dict[str, np.ndarray]:
    out = {}
    for label, per_start in table.items():
        values = np.full(N, np.nan)
        for s, by_choice in per_start.items():
            assert sorted(by_choice) == sorted(FIXED_CHOICES), (label, s)
            r = [by_choice[c] for c in FIXED_CHOICES]
            values[s] = sum(r) / len(r) if how == "mean" else max(r)
        out[label] = values
    return out


def _close(got, expected, what: str) -> None:
    np.testing.assert_allclose(np.asarray(got, float), np.asarray(expected, float),
                               rtol=1e-12, atol=1e-9, err_msg=what)


def test_baseline_and_pilot(study):
    rows, summary, _, _ = study
    best, baseline = _baseline(rows)
    _close(summary["baseline_all_live"], baseline, "baseline")
    assert np.isfinite(baseline[_flown()]).all()
    pilot = np.full(N, np.nan)
    for r in rows:
        if r["stage"] == "B3":
            pilot[r["eval_start"]] = r["R"]
    _close(summary["classical_pilot"], pilot, "B3")


def test_s1_is_the_mean_over_the_five_fixed_values(study):
    rows, summary, _, _ = study
    table = _by_choice(rows, "S1", "held_cue")
    assert sorted(table) == sorted(CUE_NAMES)
    expected = _reduce(table, "mean")
    got = summary["s1_missing"]
    assert set(got) == {"all live", *CUE_NAMES}
    _close(got["all live"], _baseline(rows)[1], "S1 all live")
    for cue in CUE_NAMES:
        _close(got[cue], expected[cue], f"S1 {cue}")
    # Control: the five fixed values do give different R, so a max (or a median)
    # in place of the mean would not agree.
    spread = [max(v.values()) - min(v.values()) for per in table.values()
              for v in per.values()]
    assert max(spread) > 1.0


@pytest.mark.parametrize(("stage", "field", "labels"), [
    ("S2", "s2_single", ["none", *CUE_NAMES]),
    ("S3", "s3_pairs", None),
])
def test_s2_s3_take_the_best_fixed_value(study, stage, field, labels):
    rows, summary, _, _ = study
    table = _by_choice(rows, stage, "cues_live")
    expected = _reduce(table, "max")
    got = summary[field]
    if labels is None:  # S3: tau + X and a_w + X for every other cue X, 21 pairs
        assert len(got) == 2 * (len(CUE_NAMES) - 1) - 1
        assert all("tau" in k.split("+") or "a_w" in k.split("+") for k in got)
    else:
        assert set(got) == set(labels)
    assert set(got) == set(expected)
    for label in got:
        _close(got[label], expected[label], f"{stage} {label}")
    assert max(np.nanmax(v) - np.nanmin(v) for v in expected.values()) > 1.0


def test_table5_is_mean_and_max_over_the_starts(study):
    rows, summary, _, _ = study
    pairs = _reduce(_by_choice(rows, "S3", "cues_live"), "max")
    flown = _flown()
    expected = {}
    for label, r in pairs.items():
        cues = label.split("+")
        if "tau" in cues:
            other = cues[0] if cues[1] == "tau" else cues[1]
            vals = [r[s] for s in flown]
            expected[f"tau+{other}"] = (sum(vals) / len(vals), max(vals))
    base = _baseline(rows)[1]
    vals = [base[s] for s in flown]
    expected["all"] = (sum(vals) / len(vals), max(vals))
    got = summary["table5"]
    assert set(got) == set(expected) and len(got) == (len(CUE_NAMES) - 1) + 1
    for label, (mean, top) in expected.items():
        assert got[label][0] == pytest.approx(mean, rel=1e-12), label
        assert got[label][1] == pytest.approx(top, rel=1e-12), label
    assert any(abs(m - t) > 1.0 for m, t in expected.values())  # mean != max


def _s4_best(rows) -> dict[str, np.ndarray]:
    """{'combo@x,y': R per start of its best-validated seed}."""
    per_agent: dict[int, dict] = {}
    for r in rows:
        if r["stage"] == "S4":
            a = per_agent.setdefault(r["agent"], {"R": np.full(N, np.nan),
                                                  "row": r})
            a["R"][r["eval_start"]] = r["R"]
    groups: dict[str, dict[int, float]] = defaultdict(dict)
    for agent, a in per_agent.items():
        row = a["row"]
        key = (f"{row['cues_live']}@{row['train_start_x']:g},"
               f"{row['train_start_y']:g}")
        groups[key][agent] = row["validation_R"]
    return {k: per_agent[_best_by_validation(v)]["R"] for k, v in groups.items()}


def test_s4_best_seed_means(study):
    rows, summary, _, _ = study
    best = _s4_best(rows)
    got = summary["s4_groups"]
    assert set(got) == set(best)
    for key, r in best.items():
        vals = [r[s] for s in _flown()]
        assert got[key]["best_mean"] == pytest.approx(sum(vals) / len(vals),
                                                      rel=1e-12), key
        _close(got[key]["best_R"], r, key)


def _optimum(opt_rows) -> np.ndarray:
    out = np.full(N, np.nan)
    for r in opt_rows:
        x0, y0 = float(r["start_x"]), float(r["start_y"])
        hits = [i for i, (x, y) in enumerate(EVAL_STARTS)
                if abs(x - x0) + abs(y - y0) < 1e-3]
        assert len(hits) == 1
        out[hits[0]] = r["R"]
    return out


def _table_rows(report: str, header_start: str) -> list[list[str]]:
    """Cells of the markdown table whose header line starts with header_start."""
    lines = report.splitlines()
    i = next(k for k, line in enumerate(lines) if line.startswith(header_start))
    out = []
    for line in lines[i + 2:]:
        if not line.startswith("|"):
            break
        out.append([c.strip() for c in line.strip("|").split("|")])
    return out


def _near(text: str, value: float, decimals: int) -> None:
    """A number printed with `decimals` decimals is `value` rounded."""
    assert float(text) == pytest.approx(value, abs=0.5 * 10 ** -decimals + 1e-9), (
        text, value)


def test_r_over_optimum_in_the_report(study):
    """The yardstick table: per flown start the optimum R, the all-cue agent's
    R and their ratio, and the classical pilot's; then the means."""
    rows, _, opt_rows, report = study
    optimum = _optimum(opt_rows)
    agent = _baseline(rows)[1]
    pilot = {r["eval_start"]: r["R"] for r in rows if r["stage"] == "B3"}
    table = _table_rows(report, "| start (m) | optimum R |")
    flown = _flown()
    assert len(table) == len(flown) + 1
    for cells, s in zip(table, flown, strict=False):
        x, y = (float(v) for v in re.findall(r"-?\d+\.\d", cells[0]))
        assert (x, y) == pytest.approx(EVAL_STARTS[s], abs=0.05)
        _near(cells[1], optimum[s], 0)
        _near(cells[2], agent[s], 0)
        _near(cells[3], agent[s] / optimum[s], 2)
        _near(cells[4], pilot[s], 0)
        _near(cells[5], pilot[s] / optimum[s], 2)
    mean = table[-1]
    assert mean[0] == "mean"
    _near(mean[1], sum(optimum[s] for s in flown) / len(flown), 0)
    _near(mean[2], sum(agent[s] for s in flown) / len(flown), 0)
    _near(mean[3], sum(agent[s] / optimum[s] for s in flown) / len(flown), 2)
    _near(mean[5], sum(pilot[s] / optimum[s] for s in flown) / len(flown), 2)


def test_masking_is_flown_on_every_s0_seed(study):
    """S1-S3 on each S0 seed, the same flights each; the seeds' spread in the
    summary is each seed's own reduction, mean over the flown starts."""
    rows, summary, _, _ = study
    s0 = sorted({r["agent"] for r in rows if r["stage"] == "S0"})
    assert len(s0) == preset("tiny").s0_seeds >= 2
    counts = {a: sum(1 for r in rows if r["agent"] == a and r["stage"] in
                     ("S1", "S2", "S3")) for a in s0}
    assert len(set(counts.values())) == 1 and counts[s0[0]] > 0
    spread = summary["masking_by_seed"]
    assert spread["agents"] == s0
    flown = _flown()
    for j, agent in enumerate(s0):
        for stage, field, key, how in (("S1", "s1_missing", "held_cue", "mean"),
                                       ("S2", "s2_single", "cues_live", "max"),
                                       ("S3", "s3_pairs", "cues_live", "max")):
            table = _reduce(_by_choice(rows, stage, key, agent), how)
            for label, r in table.items():
                expected = sum(r[s] for s in flown) / len(flown)
                assert spread[field][label][j] == pytest.approx(expected,
                                                                rel=1e-12)
    # the seeds differ, so a spread of one seed copied would not agree
    assert any(len(set(v)) > 1 for v in spread["s1_missing"].values())


def _s4_agent_means(rows) -> dict[str, list[float]]:
    """{combo: every S4 agent's mean R over the flown starts}."""
    per_agent: dict[int, list] = {}
    for r in rows:
        if r["stage"] == "S4":
            per_agent.setdefault(r["agent"], [r["cues_live"], []])[1].append(r["R"])
    out: dict[str, list[float]] = defaultdict(list)
    for _, (combo, rs) in sorted(per_agent.items()):  # combos in agent order
        assert len(rs) == len(_flown())
        out[combo].append(sum(rs) / len(rs))
    return out


def test_s4_ranking_intervals_and_r_over_optimum_in_the_report(study):
    """Fig. 16's table: combos ranked by the mean over all their agents of each
    agent's mean R, its 95 % bootstrap interval, mean / optimum, and the paper's
    figure: the mean over training starts of the best seed's mean R, with the
    mean of its R / optimum over the starts."""
    from sweeps.analysis.intervals import BOOTSTRAP_SEED, group_seed, mean_interval

    rows, summary, opt_rows, report = study
    optimum = _optimum(opt_rows)
    flown = _flown()
    opt_mean = sum(optimum[s] for s in flown) / len(flown)
    by_combo: dict[str, list[np.ndarray]] = defaultdict(list)
    for key, r in _s4_best(rows).items():
        by_combo[key.split("@")[0]].append(r)
    agents_means = _s4_agent_means(rows)
    # each combo's bootstrap draws from the run's seed hashed with its name
    seed = {combo: group_seed(BOOTSTRAP_SEED, combo) for combo in agents_means}
    best_of = {c: sum(sum(r[s] for s in flown) / len(flown) for r in runs)
               / len(runs) for c, runs in by_combo.items()}
    best_rank = {c: k for k, c in enumerate(sorted(best_of, key=lambda c:
                                                   -best_of[c]), start=1)}
    table = _table_rows(report, "| rank | cues | agents |")
    assert [c[1] for c in table] == sorted(
        agents_means, key=lambda k: -sum(agents_means[k]) / len(agents_means[k]))
    for rank, cells in enumerate(table, start=1):
        assert int(cells[0]) == rank
        values = agents_means[cells[1]]
        assert int(cells[2]) == len(values) >= 2
        mean, low, high = mean_interval(values, seed[cells[1]])
        assert mean == pytest.approx(sum(values) / len(values), rel=1e-12)
        assert low <= mean <= high
        got = [float(v.replace(",", "")) for v in re.findall(r"-?[\d,]+",
                                                             cells[3])]
        for text, value in zip(got, (mean, low, high), strict=True):
            assert text == pytest.approx(value, abs=0.5 + 1e-9)
        _near(cells[4], mean / opt_mean, 2)
        runs = by_combo[cells[1]]
        best = sum(sum(r[s] for s in flown) / len(flown) for r in runs) / len(runs)
        frac = sum(sum(r[s] / optimum[s] for s in flown) / len(flown)
                   for r in runs) / len(runs)
        _near(cells[5].replace(",", ""), best, 0)
        _near(cells[6], frac, 2)
        assert int(cells[7]) == best_rank[cells[1]]  # the paper's statistic's rank
        below = table[rank] if rank < len(table) else None
        if below is None:
            assert cells[8] == "-"
        else:
            high_next = mean_interval(agents_means[below[1]], seed[below[1]])[2]
            assert cells[8] == ("yes" if low > high_next else "no")
