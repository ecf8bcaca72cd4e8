"""B2 taken from a committed run: only where every input of B2 is the same (its
settings, starts, devices, jax, and its code since the commit that computed it),
copied whole, and named in the manifest; anything else computes it again."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

from sweeps import study
from sweeps.spec import EVAL_STARTS, PRESETS
from sweeps.storage import optimum_reuse
from sweeps.storage.optimum_reuse import (
    B2_SETTINGS,
    code_unchanged_since,
    optimum_source,
)
from sweeps.storage.rundir import RunDir, versions
from sweeps.storage.schema import OPTIMUM, OPTIMUM_CSV, OPTIMUM_TRAJECTORIES

SPEC = PRESETS["tiny"]
STARTS = [EVAL_STARTS[s] for s in SPEC.eval_starts]
DEVICES = ["cpu:0", "cpu:1"]


def _git(repo: Path, *args: str) -> str:
    return subprocess.run(["git", "-C", str(repo), "-c", "user.email=t@t", "-c",
                           "user.name=t", *args], check=True, capture_output=True,
                          text=True).stdout.strip()


def test_code_unchanged_since_sees_edits_new_files_and_unknown_commits(tmp_path):
    repo = tmp_path / "repo"
    (repo / "pilots").mkdir(parents=True)
    (repo / "pilots" / "a.py").write_text("x = 1\n")
    (repo / "other.py").write_text("y = 1\n")
    _git(repo, "init", "-q")
    _git(repo, "add", ".")
    _git(repo, "commit", "-qm", "first")
    head = _git(repo, "rev-parse", "HEAD")
    assert code_unchanged_since(head, ("pilots",), repo)
    (repo / "other.py").write_text("y = 2\n")  # outside the paths: still unchanged
    assert code_unchanged_since(head, ("pilots",), repo)
    (repo / "pilots" / "new.py").write_text("z = 1\n")
    assert not code_unchanged_since(head, ("pilots",), repo)
    (repo / "pilots" / "new.py").unlink()
    (repo / "pilots" / "a.py").write_text("x = 2\n")
    assert not code_unchanged_since(head, ("pilots",), repo)
    _git(repo, "commit", "-qam", "second")  # committed since: still a change
    assert not code_unchanged_since(head, ("pilots",), repo)
    assert code_unchanged_since(_git(repo, "rev-parse", "HEAD"), ("pilots",), repo)
    for unknown in ("0" * 40, "", head + "+dirty"):
        assert not code_unchanged_since(unknown, ("pilots",), repo)


def _committed_run(runs: Path, name: str = "a-run", **changes) -> Path:
    """A run folder as a committed run holds it, with ``changes`` to its
    manifest (dotted keys reach into spec / versions)."""
    folder = runs / name
    (folder / OPTIMUM).mkdir(parents=True)
    rows = "start_x,start_y,R\n" + "".join(f"{x!r},{y!r},1.5\n" for x, y in STARTS)
    (folder / OPTIMUM / OPTIMUM_CSV).write_text(rows)
    (folder / OPTIMUM / OPTIMUM_TRAJECTORIES).write_bytes(name.encode())
    manifest = {"git_dirty": False, "stages_done": ["train", "optimum"],
                "devices": DEVICES, "versions": versions(),
                "stage_commits": {"optimum": "c" * 40},
                "spec": json.loads(json.dumps({k: getattr(SPEC, k)
                                               for k in B2_SETTINGS}))}
    for key, value in changes.items():
        *path, last = key.split(".")
        node = manifest
        for part in path:
            node = node[part]
        node[last] = value
    (folder / "manifest.json").write_text(json.dumps(manifest))
    return folder


@pytest.fixture
def code_same(monkeypatch):
    """B2's code taken as unchanged (its own test above checks the git side);
    records the commits asked about."""
    asked = []
    monkeypatch.setattr(optimum_reuse, "code_unchanged_since",
                        lambda commit, paths, root=None: asked.append(commit) or True)
    return asked


def test_a_matching_committed_run_lends_its_b2(tmp_path, code_same):
    source = _committed_run(tmp_path)
    assert optimum_source(SPEC, STARTS, DEVICES, runs=tmp_path) == source
    assert code_same == ["c" * 40]  # the commit that computed its optimum stage


@pytest.mark.parametrize("change", [
    {"git_dirty": True}, {"git_dirty": None}, {"stages_done": ["train"]},
    {"devices": ["cpu:0"]}, {"versions.jax": "0.0.1"}, {"versions.jaxlib": "0.0.1"},
    {"spec.optimum_restarts": SPEC.optimum_restarts + 1}, {"spec.seed": SPEC.seed + 1},
    {"spec.optimum_iterations": 7}, {"spec.eval_starts": [0]},
])
def test_any_difference_computes_b2_again(tmp_path, code_same, change):
    _committed_run(tmp_path, **change)
    assert optimum_source(SPEC, STARTS, DEVICES, runs=tmp_path) is None


def test_other_starts_or_missing_files_compute_b2_again(tmp_path, code_same):
    folder = _committed_run(tmp_path)
    moved = [(x + 1.0, y) for x, y in STARTS]
    assert optimum_source(SPEC, moved, DEVICES, runs=tmp_path) is None
    (folder / OPTIMUM / OPTIMUM_TRAJECTORIES).unlink()
    assert optimum_source(SPEC, STARTS, DEVICES, runs=tmp_path) is None


def test_changed_code_computes_b2_again(tmp_path):
    """With git's own answer: the fake run's commit is unknown to this
    repository, so its code cannot be shown unchanged."""
    _committed_run(tmp_path)
    assert optimum_source(SPEC, STARTS, DEVICES, runs=tmp_path) is None


def test_the_stage_copies_the_files_and_names_the_source(tmp_path, monkeypatch):
    source = _committed_run(tmp_path / "docs")
    monkeypatch.setattr(study, "optimum_source", lambda *args: source)

    def never(*args, **kwargs):
        raise AssertionError("B2 computed though a committed run lends it")

    monkeypatch.setattr(study, "run_optimum", never)
    run = RunDir.create(tmp_path / "new", "paper", SPEC.to_dict())
    study.optimum_stage(run, SPEC)
    for name in (OPTIMUM_CSV, OPTIMUM_TRAJECTORIES):
        assert ((run.path / OPTIMUM / name).read_bytes()
                == (source / OPTIMUM / name).read_bytes())
    saved = json.loads((run.path / "manifest.json").read_text())
    assert saved["built_on"] == {OPTIMUM: str(source.resolve())}
    assert not list((run.path / OPTIMUM).glob(".*.tmp"))
