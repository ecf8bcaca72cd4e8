"""Which code made a run and its report: the lines every report opens with."""

from __future__ import annotations

from sweeps.storage.rundir import code_revision
from sweeps.storage.schema import Manifest


def _tree(dirty: bool | None) -> str:
    return {True: "with uncommitted changes", False: "clean",
            None: "state not recorded"}[dirty]


def provenance_lines(manifest: Manifest) -> list[str]:
    """The run's commit and tree, its devices, per stage the commit that ran it
    (where recorded), what it was built on, and the commit drawing this report."""
    lines = [f"git {manifest.git_revision} ({_tree(manifest.git_dirty)}); devices "
             f"{manifest.devices}."]
    if manifest.stage_commits:
        by_commit: dict[str, list[str]] = {}
        # sorted: the order a manifest read back has (it is written sort_keys),
        # so a report drawn by the run and one redrawn from its folder agree
        for stage, commit in sorted(manifest.stage_commits.items()):
            by_commit.setdefault(commit, []).append(stage)
        lines.append("Stages by commit: " + "; ".join(
            f"{', '.join(stages)} at {commit}" for commit, stages in by_commit.items())
            + ".")
    if manifest.built_on:
        lines.append("Built on: " + "; ".join(
            f"{what} from {where}" for what, where in sorted(manifest.built_on.items()))
            + ".")
    lines.append(f"This report drawn by git {code_revision()}.")
    return lines
