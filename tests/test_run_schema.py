"""The run folder's schema (sweeps.storage.schema): the committed runs load through
it, a spec of today's schema must be whole, the records survive a round trip, a
new run records its provenance, and the committed reports redraw from what the
folders ship."""

from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from sweeps.spec import FULL_PRESETS, PRESETS, StudySpec
from sweeps.storage import schema
from sweeps.storage.rundir import RunDir, git_revision

ROOT = Path(__file__).resolve().parents[1]
#: The committed top-level run folders, and every folder whose report the slow
#: redraw test draws again.
COMMITTED = ("paper-run", "full-run", "real-air-run", "real-air-70k-run",
             "full-real-air-run")
REDRAWN = ("paper-run", "full-run", "paper-run/robust", "real-air-run",
           "real-air-run/robust", "real-air-70k-run", "real-air-70k-run/robust",
           "full-real-air-run", "full-real-air-run/robust")
DATA = Path(__file__).resolve().parent / "data"
DRAWN_BY = "This report drawn by git "


def test_a_schema_1_manifest_loads_through_the_schema(tmp_path):
    """A manifest as schema 1 wrote it (the retired docs/robust-run's) reads
    unchanged: what it did not record stays unrecorded, not guessed."""
    shutil.copy(DATA / "schema1_robust_manifest.json", tmp_path / schema.MANIFEST)
    manifest = RunDir.read_manifest(tmp_path)
    assert manifest.schema_version == 1 and manifest.command == "robust"
    assert manifest.git_dirty is None and manifest.stage_commits == {}
    assert manifest.built_on["agents"] == manifest.spec["run"]


def test_the_paper_run_is_todays_paper_preset_from_a_clean_tree():
    """docs/paper-run is schema 4, made from a clean committed tree, and its spec
    is the paper preset's: `glider-sweep paper` makes it again."""
    manifest = RunDir.read_manifest(ROOT / "docs/paper-run")
    assert manifest.schema_version == 4 and manifest.git_dirty is False
    assert StudySpec.from_dict(manifest.spec) == PRESETS["paper"]


def test_the_full_run_is_todays_full_preset_from_a_clean_tree():
    """docs/full-run is schema 5 (made before sampled_air), from a clean
    committed tree, and its migrated spec is today's full preset."""
    manifest = RunDir.read_manifest(ROOT / "docs/full-run")
    assert manifest.schema_version == 5 and manifest.git_dirty is False
    assert StudySpec.from_dict(manifest.spec) == FULL_PRESETS["full"]


def test_the_real_air_run_is_todays_real_air_preset_from_a_clean_tree():
    """docs/real-air-run is schema 6, made from a clean committed tree, and its
    spec is the real-air preset's: `glider-sweep paper --preset real-air` makes it
    again."""
    manifest = RunDir.read_manifest(ROOT / "docs/real-air-run")
    assert manifest.schema_version == 6 and manifest.git_dirty is False
    assert StudySpec.from_dict(manifest.spec) == PRESETS["real-air"]


def test_the_70k_real_air_run_is_the_preset_at_twice_the_steps():
    """docs/real-air-70k-run is `glider-sweep paper --preset real-air --steps
    70000` from a clean committed tree (schema 6): the preset, nothing else
    changed but the budget (and so the ramp, 4/7 of it)."""
    manifest = RunDir.read_manifest(ROOT / "docs/real-air-70k-run")
    assert manifest.schema_version == 6 and manifest.git_dirty is False
    want = dataclasses.replace(PRESETS["real-air"], total_steps=70_000)
    assert StudySpec.from_dict(manifest.spec) == want


def test_the_real_air_b1_is_todays_preset_from_a_clean_tree():
    """docs/full-real-air-run is `glider-sweep full --preset real-air` from a
    clean committed tree (schema 6), and its robust/ flew its own agents against
    docs/real-air-run/robust's reference, also from a clean tree."""
    manifest = RunDir.read_manifest(ROOT / "docs/full-real-air-run")
    assert manifest.schema_version == 6 and manifest.git_dirty is False
    assert StudySpec.from_dict(manifest.spec) == FULL_PRESETS["real-air"]
    s5 = RunDir.read_manifest(ROOT / "docs/full-real-air-run/robust")
    assert s5.git_dirty is False and s5.built_on == {
        "agents": "docs/full-real-air-run", "reference": "docs/real-air-run/robust"}


@pytest.mark.parametrize(("folder", "version"), [("paper-run", 4),
                                                 ("real-air-run", 6),
                                                 ("real-air-70k-run", 6),
                                                 ("full-real-air-run", 6)])
def test_committed_agents_load_with_their_learner_config(folder, version):
    """A committed agents.json's migrated config (schema 3 lacks the policy's
    window) equals the one its spec gives today, so its policies load."""
    from sweeps.recipe import learner_config

    table = schema.read_agent_table(ROOT / "docs" / folder / "agents")
    assert table.schema_version == version
    spec = StudySpec.from_dict(table.spec)
    assert learner_config(spec).to_dict() == table.config
    assert len(table.agents) == len(spec.agents())


def test_a_schema_2_spec_must_be_whole():
    """Only the fields added since a folder's schema are filled in: a field missing
    from a schema-2 spec is an error naming it, not a silent default, except
    StudySpec.snapshot (schema 3), which schema-2 runs ran as "best"; a schema-3
    spec must have every field."""
    d = PRESETS["tiny"].to_dict()
    del d["critic"]
    assert "critic" not in schema.migrate_spec(d, version=2)
    with pytest.raises(ValueError, match="'critic' is missing"):
        StudySpec.from_dict(schema.migrate_spec(d, version=2))
    assert StudySpec.from_dict(schema.migrate_spec(d, version=1)).critic == "symmetric"
    fields = {f.name for f in dataclasses.fields(StudySpec)}
    assert set(schema.SPEC_ADDED_LATER) <= fields
    assert set(schema.SPEC_ADDED_SINCE_2) <= set(schema.SPEC_ADDED_LATER)
    d = {**PRESETS["real-air"].to_dict()}
    del d["snapshot"]
    assert StudySpec.from_dict(schema.migrate_spec(d, version=2)).snapshot == "best"
    with pytest.raises(ValueError, match="'snapshot' is missing"):
        StudySpec.from_dict(schema.migrate_spec(d, version=3))


def test_manifest_round_trip_keeps_every_field():
    spec = json.loads(json.dumps(PRESETS["tiny"].to_dict()))  # lists, as read
    m = schema.Manifest(command="paper", spec=spec,
                        git_revision="abc", git_dirty=True, devices=["cpu:0"],
                        stages_done=["train"], stage_commits={"train": "abc+dirty"},
                        built_on={"optimum": "docs/paper-run"})
    back = schema.Manifest.from_json(json.loads(m.to_json()))
    assert back == m and back.schema_version == schema.SCHEMA_VERSION


def test_new_run_records_provenance(tiny_run):
    """A new run's manifest is schema 2 and names its commit, whether the tree
    was dirty, its devices and, per stage, the commit that ran it."""
    m = schema.Manifest.read(tiny_run)
    assert m.schema_version == schema.SCHEMA_VERSION
    assert m.git_revision == git_revision()
    assert isinstance(m.git_dirty, bool) and m.devices
    assert set(m.stage_commits) == set(m.stages_done)
    assert all(c.split("+")[0] == m.git_revision for c in m.stage_commits.values())
    table = schema.read_agent_table(tiny_run / schema.AGENTS)
    assert table.schema_version == schema.SCHEMA_VERSION
    assert "critic" in table.config  # every field written


def test_trajectories_round_trip(tiny_run, tmp_path):
    """Trajectories load into typed flights and save back to the same arrays."""
    traj = schema.Trajectories.load(tiny_run / schema.TRAJECTORIES)
    assert traj.reference.pos_ned.shape[0] == len(traj.reference_start)
    assert traj.s4.pos_ned.shape[0] == len(traj.s4_agent)
    traj.save(tmp_path / "t.npz")
    with np.load(tiny_run / schema.TRAJECTORIES) as a, np.load(tmp_path / "t.npz") as b:
        assert sorted(a) == sorted(b)
        for k in a:
            np.testing.assert_array_equal(a[k], b[k])


def _differing_lines(a: Path, b: Path) -> list[str]:
    """Lines of b that are not in a, and of a not in b (order kept)."""
    la, lb = a.read_text().splitlines(), b.read_text().splitlines()
    return [x for x in lb if x not in la] + [x for x in la if x not in lb]


@pytest.mark.slow  # default suite under 10 min on 2 cores
def test_committed_reports_redraw_from_their_folders(tmp_path):
    """From what each committed folder ships, its report, summary and figures
    redraw as committed (the paper run's flight figures need trajectories.npz,
    which it does not ship); only the line naming the commit that draws them
    differs."""
    from sweeps.analysis import (
        combinatorial_figures,
        combinatorial_report,
        figures,
        report,
    )
    from sweeps.analysis import robust as robust_analysis
    from sweeps.stages.robust import CONDITIONS

    for name in COMMITTED:
        shutil.copytree(ROOT / "docs" / name, tmp_path / name)
    copies = {name: tmp_path / name for name in REDRAWN}
    report.write_report(copies["paper-run"])
    paper_summary = report.read_results(copies["paper-run"]).summary
    paper_figures = copies["paper-run"] / schema.FIGURES
    figures.fig_strips(paper_summary, paper_figures)  # Figs. 8, 10, 12, 13
    figures.fig16_retrained(paper_summary, paper_figures)
    figures.training_curves(copies["paper-run"], paper_figures)
    combinatorial_figures.make_all(copies["full-run"])
    combinatorial_report.write_report(copies["full-run"])
    what = {c.name: c.what for c in CONDITIONS}
    robust_analysis.redraw(copies["paper-run/robust"], what)
    for name in ("real-air-run", "real-air-70k-run"):
        report.write_report(copies[name])
        robust_analysis.redraw(copies[f"{name}/robust"], what)
    robust_analysis.redraw(copies["full-real-air-run/robust"], what)
    combinatorial_figures.make_all(copies["full-real-air-run"])
    combinatorial_report.write_report(copies["full-real-air-run"])  # reads robust/
    for name, folder in copies.items():
        diff = _differing_lines(ROOT / "docs" / name / "report.md",
                                folder / "report.md")
        assert all(line.startswith(DRAWN_BY) for line in diff), (name, diff)
    paper = ("fig08_missing_cue", "fig10_single_cue", "fig12_tau_pairs",
             "fig13_aw_pairs", "fig16_retrained", "training_curves")
    same = ["full-run/summary.json", "paper-run/robust/summary.json",
            "paper-run/robust/robust.png",
            *(f"{name}/robust/{file}" for name in ("real-air-run", "real-air-70k-run",
                                                    "full-real-air-run")
              for file in ("summary.json", "robust.png")),
            "full-real-air-run/summary.json",
            *(f"full-run/figures/{f.name}" for f in
              (ROOT / "docs/full-run/figures").glob("*.png")),
            *(f"paper-run/figures/{name}.png" for name in paper)]
    for rel in same:
        assert (ROOT / "docs" / rel).read_bytes() == (tmp_path / rel).read_bytes(), rel
