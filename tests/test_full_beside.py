"""glider-sweep full --beside: B1's report beside an earlier B1, checked on the
committed docs/full-run against itself, on the earlier B1 it ships beside it
(beside.json: the memoryless, 2 s-update B1) against its known differences, and
through the command line (refusals first, then a resume that redraws the report
only)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from sweeps.analysis.combinatorial_beside import (
    BESIDE_TOP,
    beside_lines,
    beside_record,
    changed_settings,
    rank_correlation,
    set_by_set,
)
from sweeps.cli import main
from sweeps.spec import FULL_PRESETS, StudySpec
from sweeps.storage.rundir import RunDir
from sweeps.storage.schema import BESIDE, REPORT, REPORT_STAGE, read_summary

ROOT = Path(__file__).resolve().parents[1]
OLD = ROOT / "docs/full-run"


def _record(folder: Path = OLD) -> dict:
    m = RunDir.read_manifest(folder)
    return beside_record(str(folder), m.git_revision, m.spec, read_summary(folder))


def test_a_run_beside_itself_changed_nothing():
    summary, beside = read_summary(OLD), _record()
    rows = set_by_set(beside["ranking"], summary["ranking"])
    assert len(rows) == len(summary["ranking"]) == 91
    assert all(r["change"] == 0 and r["rank_then"] == r["rank_now"] for r in rows)
    assert rank_correlation(rows) == pytest.approx(1.0)
    text = "\n".join(beside_lines(summary, beside["spec"], beside))
    assert "No study setting differs" in text and "+0 J/kg on average" in text


def test_a_reversed_order_correlates_minus_one():
    ranking = read_summary(OLD)["ranking"]
    assert rank_correlation(set_by_set(ranking, ranking[::-1])) == pytest.approx(-1)


def test_the_old_b1s_settings_differ_where_its_learner_did():
    """The earlier B1 trained memoryless actors, 2 s updates and 8 validation
    headings (its manifest, schema 1, migrated, as beside.json keeps it);
    docs/full-run, today's full preset, does not."""
    then = json.loads((OLD / BESIDE).read_text())
    assert then["git_revision"].startswith("ff5ad49")
    now = RunDir.read_manifest(OLD).spec
    assert StudySpec.from_dict(now) == FULL_PRESETS["full"]
    changed = {c["field"]: (c["then"], c["now"], c["sets"])
               for c in changed_settings(then["spec"], now)}
    assert changed["memory_frames"][:2] == (0, now["memory_frames"])
    assert changed["update_every"][:2] == (2, now["update_every"])
    assert changed["validation_headings"][:2] == (8, now["validation_headings"])
    assert all(sets for _, _, sets in changed.values())  # each says what it sets
    assert "preset" not in changed and "s4_combos" not in changed


@pytest.mark.parametrize("folder, why", [
    ("docs/paper-run", "made by 'paper'"),
    ("docs/never-made", "does not exist"),
])
def test_beside_refuses_what_is_not_a_finished_b1(tmp_path, capsys, folder, why):
    code = main(["full", "--out", str(tmp_path / "new"), "--beside",
                 str(ROOT / folder)])
    assert code == 2
    err = capsys.readouterr().err
    assert "--beside" in err and why in err and "allowed: " in err
    assert not (tmp_path / "new").exists()  # refused before anything is written


def test_resume_with_beside_redraws_the_report_only(tmp_path):
    run = tmp_path / "full-run"
    shutil.copytree(OLD, run)
    skip = (REPORT, "manifest.json", BESIDE, ".lock")  # what the resume writes
    before = {p.relative_to(run): p.read_bytes() for p in run.rglob("*")
              if p.is_file() and p.name not in skip}
    assert main(["full", "--resume", str(run), "--beside", str(OLD)]) == 0
    after = {p.relative_to(run): p.read_bytes() for p in run.rglob("*")
             if p.is_file() and p.name not in skip}
    assert after == before  # results, figures, summary untouched
    report = (run / REPORT).read_text()
    assert "## Beside the earlier B1" in report and "No study setting differs" in report
    assert f"### Its best {BESIDE_TOP} sets, then and now" in report
    manifest = RunDir.read_manifest(run)
    assert REPORT_STAGE in manifest.stages_done
    assert Path(manifest.built_on["beside"]).resolve() == OLD
