"""The headline numbers README.md and docs/study.md quote from docs/paper-run,
recomputed from its shipped CSVs with plain loops (independently of
sweeps.analysis), and the intervals and probabilities they quote found in the
shipped report.md.

A number that a rerun changes must change in the text too: this test fails
until it does.
"""

from __future__ import annotations

import csv
import json
import re
from collections import defaultdict
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
RUN = ROOT / "docs" / "paper-run"


def _rows() -> list[dict]:
    with (RUN / "results.csv").open() as f:
        return list(csv.DictReader(f))


def _mean(values) -> float:
    values = list(values)
    return sum(values) / len(values)


def _agent_means(rows, stage: str) -> dict[int, tuple[dict, float]]:
    by: dict[int, list] = {}
    for r in rows:
        if r["stage"] == stage:
            by.setdefault(int(r["agent"]), [r, []])[1].append(float(r["R"]))
    return {a: (row, _mean(rs)) for a, (row, rs) in by.items()}


def _numbers() -> dict[str, str]:
    """What the text quotes, formatted as it quotes it."""
    rows = _rows()
    s0 = _agent_means(rows, "S0")
    kept = max(s0, key=lambda a: (float(s0[a][0]["validation_R"]), -a))
    kept_r = [float(r["R"]) for r in rows if r["stage"] == "S0"
              and int(r["agent"]) == kept]
    with (RUN / "optimum" / "optimum.csv").open() as f:
        optimum = _mean(float(r["R"]) for r in csv.DictReader(f))
    pilot = _mean(float(r["R"]) for r in rows if r["stage"] == "B3")
    sets: dict[str, list[float]] = defaultdict(list)
    for row, mean in _agent_means(rows, "S4").values():
        sets[row["cues_live"]].append(mean)
    ranked = sorted(sets, key=lambda k: -_mean(sets[k]))
    seeds = sorted(m for _, m in s0.values())
    out = {"agents": f"{len(s0) + sum(len(v) for v in sets.values())} agents",
           "s0 mean": f"{_mean(kept_r):,.0f} J/kg", "s0 max": f"max {max(kept_r):,.0f}",
           "s0 seeds": f"{seeds[0]:,.0f}-{seeds[-1]:,.0f}",
           "optimum": f"{optimum:,.0f} J/kg", "kept / optimum":
           f"{_mean(kept_r) / optimum:.2f} of the optimum",
           "pilot": f"{pilot:,.0f} J/kg, {pilot / optimum:.2f}"}
    for k, name in enumerate(ranked):
        out[f"S4 {k + 1}"] = f"{name.replace('+', ' + ')} {_mean(sets[name]):,.0f}"
    return out


def _section(text: str, heading: str) -> str:
    start = text.index(heading)
    end = text.find("\n### ", start + len(heading))
    return text[start:end if end > 0 else None]


@pytest.fixture(scope="module")
def readme_study() -> str:
    """The README's study section, its whitespace runs made single spaces."""
    return " ".join(_section((ROOT / "README.md").read_text(),
                             "### The study (paper preset, docs/paper-run/report.md)"
                             ).split())


@pytest.mark.parametrize("what", sorted(_numbers()))
def test_readme_quotes_the_shipped_run(readme_study, what):
    number = _numbers()[what]
    assert number in readme_study, f"{what}: README should say {number!r}"


def test_quoted_intervals_and_probabilities_are_the_reports(readme_study):
    """Every bracketed interval the S0 and S4 bullets quote is in report.md, and
    so is every P they give."""
    report = (RUN / "report.md").read_text()
    bullets = readme_study[readme_study.index("- S0, the all-cue agent"):
                           readme_study.index("- S1-S3 (masking")]
    intervals = re.findall(r"\[[\d,]+, [\d,]+\]", bullets)
    assert intervals, "the section quotes no interval"
    for interval in intervals:
        assert interval in report, interval
    for p in re.findall(r"\(P (0\.\d\d)", bullets) + re.findall(
            r"\((0\.\d\d); it is", bullets):
        assert f"| {p} |" in report, p


def test_the_train_time_quoted_is_the_manifests(readme_study):
    seconds = json.loads((RUN / "manifest.json").read_text())["stage_seconds"]
    assert f"train {seconds['train']:,.0f} s" in (ROOT / "README.md").read_text()
    assert json.loads((RUN / "manifest.json").read_text())["git_dirty"] is False
