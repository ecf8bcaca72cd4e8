"""Provenance you can replay: a command refuses to write a run folder under docs/
from uncommitted code unless --allow-dirty, which the manifest records with
the changes' sha256, and every committed run folder says it was made from a
clean tree (or a recorded dirty one)."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

from sweeps.errors import UsageError
from sweeps.spec import PRESETS
from sweeps.storage import rundir
from sweeps.storage.rundir import RunDir
from sweeps.storage.schema import Manifest

ROOT = Path(__file__).resolve().parents[1]


def _complies(m: Manifest) -> bool:
    recorded = (m.allow_dirty and isinstance(m.dirty_diff_sha256, str)
                and len(m.dirty_diff_sha256) == 64)
    return m.git_dirty is False or bool(recorded)


def test_every_committed_run_folder_is_clean_or_recorded():
    found = {str(f.parent.relative_to(ROOT)): Manifest.read(f.parent)
             for f in ROOT.glob("docs/**/manifest.json")}
    assert found, "no committed run folders found"
    failing = sorted(name for name, m in found.items() if not _complies(m))
    assert not failing, f"made from uncommitted code, not recorded: {failing}"


def test_a_dirty_tree_may_not_write_under_docs(monkeypatch):
    monkeypatch.setattr(rundir, "git_dirty", lambda: True)
    spec = PRESETS["tiny"].to_dict()
    target = ROOT / "docs" / "never-made-run"
    with pytest.raises(UsageError, match="under docs/.*--allow-dirty"):
        RunDir.create(target, "paper", spec)
    assert not target.exists()
    # nor continue one: refused before the lock or anything is written
    before = (ROOT / "docs/paper-run/manifest.json").read_bytes()
    saved = RunDir.read_manifest(ROOT / "docs/paper-run")
    with pytest.raises(UsageError, match="--allow-dirty"):
        RunDir.open(ROOT / "docs/paper-run", "paper", saved.spec)
    assert (ROOT / "docs/paper-run/manifest.json").read_bytes() == before
    assert not (ROOT / "docs/paper-run/.lock").exists()


def test_allow_dirty_is_recorded_with_the_changes_hash(monkeypatch, tmp_path):
    monkeypatch.setattr(rundir, "git_dirty", lambda: True)
    monkeypatch.setattr(rundir, "_under_docs", lambda path: True)
    monkeypatch.setattr(rundir, "dirty_diff_hash", lambda: "ab" * 32)
    run = RunDir.create(tmp_path / "run", "paper", PRESETS["tiny"].to_dict(),
                        allow_dirty=True)
    saved = json.loads((run.path / "manifest.json").read_text())
    assert saved["git_dirty"] is True and saved["allow_dirty"] is True
    assert saved["dirty_diff_sha256"] == "ab" * 32
    # outside docs a dirty tree is only recorded, as before
    monkeypatch.setattr(rundir, "_under_docs", lambda path: False)
    other = RunDir.create(tmp_path / "other", "paper", PRESETS["tiny"].to_dict())
    assert other.manifest.git_dirty is True and not other.manifest.allow_dirty


def _git(repo: Path, *args: str) -> str:
    return subprocess.run(["git", "-C", str(repo), *args], check=True,
                          capture_output=True, text=True).stdout.strip()


def test_the_diff_hash_follows_the_uncommitted_code(monkeypatch, tmp_path):
    """In a repository of its own: the hash changes with each edit of a tracked
    code file and with an untracked one, and a clean tree is not dirty."""
    repo = tmp_path / "repo"
    (repo / "glider_jax").mkdir(parents=True)
    (repo / "glider_jax" / "a.py").write_text("x = 1\n")
    _git(repo, "init", "-q")
    _git(repo, "-c", "user.email=t@t", "-c", "user.name=t", "add", ".")
    _git(repo, "-c", "user.email=t@t", "-c", "user.name=t", "commit", "-qm", "a")
    monkeypatch.setattr(rundir, "_git", lambda *a: _git(repo, *a))
    assert rundir.git_dirty() is False
    hashes = []
    for text in ("x = 2\n", "x = 3\n"):
        (repo / "glider_jax" / "a.py").write_text(text)
        hashes.append(rundir.dirty_diff_hash())
    (repo / "glider_jax" / "b.py").write_text("y = 1\n")
    hashes.append(rundir.dirty_diff_hash())
    assert rundir.git_dirty() is True
    assert len(set(hashes)) == 3 and all(len(h) == 64 for h in hashes)
    (repo / "glider_jax" / "b.py").unlink()
    (repo / "glider_jax" / "a.py").write_text("x = 3\n")
    assert rundir.dirty_diff_hash() == hashes[1]  # same changes, same hash


def test_a_report_drawn_by_the_run_names_its_stages_as_a_redrawn_one():
    """The stages-by-commit line is the same from the manifest the run holds
    (stages in the order they ran) and from the one its folder gives back
    (written with sorted keys): a committed report redraws as the run drew it."""
    from sweeps.analysis.provenance import provenance_lines

    live = Manifest(command="robust", spec={"run": "r"}, built_on={"agents": "r"},
                    stage_commits={"robust:paper": "a", "robust:gedeon": "a",
                                   "robust:allen-100m": "b"})
    read_back = Manifest.from_json(json.loads(live.to_json()))
    assert list(read_back.stage_commits) != list(live.stage_commits)
    assert provenance_lines(live) == provenance_lines(read_back)
    assert provenance_lines(live)[1] == (
        "Stages by commit: robust:allen-100m at b; robust:gedeon, robust:paper at a.")
