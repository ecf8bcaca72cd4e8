"""The numbers README.md quotes from docs/full-run (B1), recomputed from its
shipped CSVs with plain loops (independently of sweeps.analysis), and the
intervals and probabilities it quotes found in the shipped report.md.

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
RUN = ROOT / "docs" / "full-run"
HEADING = "### The full combinatorial study (B1, docs/full-run/report.md)"
CUES = ("p", "q", "r", "V_h", "V_a", "alpha", "beta", "theta", "roll", "a_w",
        "V_w", "tau")


def _mean(values) -> float:
    values = list(values)
    return sum(values) / len(values)


def _set_means() -> dict[frozenset, float]:
    """Cue set -> the mean over its agents of each agent's mean R."""
    flights: dict[int, list] = {}
    with (RUN / "results.csv").open() as f:
        for r in csv.DictReader(f):
            flights.setdefault(int(r["agent"]), [r["cues_live"], []])[1].append(
                float(r["R"]))
    per_set: dict[frozenset, list[float]] = defaultdict(list)
    for label, rs in flights.values():
        cues = frozenset(CUES) if label == "all" else frozenset(label.split("+"))
        per_set[cues].append(_mean(rs))
    return {k: _mean(v) for k, v in per_set.items()}


def _name(cues: frozenset) -> str:
    """As the README writes a set: tau and a_w first, then the paper's order."""
    first = [c for c in ("tau", "a_w") if c in cues]
    return " + ".join(first + [c for c in CUES if c in cues and c not in first])


def _numbers() -> dict[str, str]:
    means = _set_means()
    with (RUN / "optimum" / "optimum.csv").open() as f:
        optimum = _mean(float(r["R"]) for r in csv.DictReader(f))
    pairs = sorted((k for k in means if len(k) == 2), key=lambda k: -means[k])
    singles = sorted((k for k in means if len(k) == 1), key=lambda k: -means[k])
    everything = means[frozenset(CUES)]
    loo = {next(iter(frozenset(CUES) - k)): means[k] - everything
           for k in means if len(k) == len(CUES) - 1}
    best, second = pairs[0], pairs[1]
    out = {
        "agents": f"{len(means)} sets",
        "best pair": f"The best pair is {_name(best)}",
        "best mean": f": {means[best]:,.0f} [",
        "best / optimum": f"{means[best] / optimum:.2f} of the optimum",
        "runner-up": f"{means[best] - means[second]:,.0f} J/kg above {_name(second)} "
                     f"({means[second]:,.0f} [",
        "all": f"All 12 cues: {everything:,.0f} [",
        "all / optimum": f"{everything / optimum:.2f} of the optimum with all 12",
        "loo range": f"{min(loo.values()) + everything:,.0f}-"
                     f"{max(loo.values()) + everything:,.0f}",
        "optimum": f"optimum {optimum:,.0f} J/kg",
    }
    for cue, loss in sorted(loo.items(), key=lambda kv: kv[1])[:2]:
        out[f"without {cue}"] = f"{cue} ({loss:+,.0f})"
    for k in singles[:4]:
        out[f"single {_name(k)}"] = f"{_name(k)} {means[k]:,.0f}"
    return out


@pytest.fixture(scope="module")
def readme_b1() -> str:
    """The README's B1 section, its whitespace runs made single spaces."""
    text = (ROOT / "README.md").read_text()
    start = text.index(HEADING)
    end = text.find("\n### ", start + len(HEADING))
    return " ".join(text[start:end if end > 0 else None].split())


@pytest.mark.parametrize("what", sorted(_numbers()))
def test_readme_quotes_the_shipped_b1(readme_b1, what):
    number = _numbers()[what]
    assert number in readme_b1, f"{what}: README should say {number!r}"


def test_quoted_intervals_and_probabilities_are_the_reports(readme_b1):
    """Every bracketed interval quoted is one of summary.json's (the report's
    tables show the top 15), and every P(best) is in report.md."""
    report = " ".join((RUN / "report.md").read_text().split())
    ranking = json.loads((RUN / "summary.json").read_text())["ranking"]
    shipped = {f"[{r['low']:,.0f}, {r['high']:,.0f}]" for r in ranking}
    intervals = re.findall(r"\[[\d,]+, [\d,]+\]", readme_b1)
    assert intervals, "the section quotes no interval"
    for interval in intervals:
        assert interval in shipped, interval
    for p in re.findall(r"P\(best[^)]*\) (0\.\d\d)", readme_b1):
        assert f"{p}" in report, p


def test_the_times_and_memory_quoted_are_the_manifests(readme_b1):
    manifest = json.loads((RUN / "manifest.json").read_text())
    assert f"train {manifest['stage_seconds']['train']:,.0f} s" in readme_b1
    peak = max(manifest["stage_peak_memory_mib"].values()) / 1024
    assert f"peak memory {peak:.1f} GiB" in readme_b1
    assert manifest["git_dirty"] is False
