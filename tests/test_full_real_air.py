"""glider-sweep full --preset real-air (issue 35): every single cue and pair and
all 12 trained in real air, then S5 of every agent against the real-air preset's
committed reference, in one command; the tiny preset end to end (slow), its sets
and its refusal without the reference (default suite)."""

from __future__ import annotations

import csv
import itertools
import json
from pathlib import Path

import pytest

from glider_jax import CUE_NAMES
from sweeps.airs import AIR_CONDITIONS
from sweeps.analysis import cue_families
from sweeps.cli import main
from sweeps.spec import EVAL_STARTS, FULL_PRESETS, real_air_cue_sets

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = ROOT / "docs/real-air-run/robust"


def _rows(path: Path) -> list[dict]:
    with path.open() as f:
        return list(csv.DictReader(f))


def test_the_sets_are_every_single_cue_and_pair_and_all():
    sets = real_air_cue_sets()
    want = [s for n in (1, 2) for s in itertools.combinations(CUE_NAMES, n)]
    assert sorted(sets) == sorted([*want, CUE_NAMES]) and len(sets) == 79
    spec = FULL_PRESETS["real-air"]
    assert len(spec.agents()) == 237 and spec.air == "real"
    assert spec.snapshot == "last" and spec.buffer_size == spec.total_steps


def test_without_the_reference_it_is_refused_before_anything(tmp_path, capsys,
                                                             monkeypatch):
    import sweeps.full_study

    monkeypatch.setattr(sweeps.full_study, "REAL_AIR_REFERENCE", tmp_path / "none")
    assert main(["full", "--preset", "real-air", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert "S5's reference" in err and "not a robust folder" in err
    assert not (tmp_path / "x").exists()


@pytest.fixture(scope="module")
def real_air_tiny(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("full-real-air") / "run"
    assert main(["full", "--preset", "real-air-tiny", "--out", str(out)]) == 0
    return out


@pytest.mark.slow  # 158 tiny agents trained in real air, then 12 conditions
def test_one_command_trains_flies_s5_and_answers(real_air_tiny):
    spec = FULL_PRESETS["real-air-tiny"]
    rows = _rows(real_air_tiny / "results.csv")
    assert len(rows) == 79 * spec.s4_seeds * len(spec.eval_starts)
    manifest = json.loads((real_air_tiny / "manifest.json").read_text())
    assert manifest["stages_done"][-2:] == ["s5", "report"]
    s5 = real_air_tiny / "robust"
    nested = json.loads((s5 / "manifest.json").read_text())
    assert nested["command"] == "robust"
    assert Path(nested["spec"]["reference_from"]).resolve() == REFERENCE
    flights = _rows(s5 / "robust.csv")
    agents = [r for r in flights if r["agent_group"] != "B3"]
    assert len(agents) == 79 * spec.s4_seeds * len(EVAL_STARTS) * len(AIR_CONDITIONS)
    committed = {(r["condition"], r["eval_start"]): float(r["R"])
                 for r in _rows(REFERENCE / "optimum.csv")}
    for r in _rows(s5 / "optimum.csv"):  # the committed reference, raised to flights
        taken = committed[(r["condition"], r["eval_start"])]
        assert float(r["R_reference"]) == pytest.approx(taken, rel=1e-6)
        assert float(r["R"]) == pytest.approx(max(taken, float(r["R_flown"])),
                                              rel=1e-6)
    assert (s5 / cue_families.FIGURE).read_bytes()[:4] == b"\x89PNG"
    report = (real_air_tiny / "report.md").read_text()
    assert report.startswith("# B1 in real air: every single cue and pair")
    for heading in ("## S5: which cues a glider needs in real air",
                    "### Where each cue set soars", "### Pairs by family"):
        assert heading in report
