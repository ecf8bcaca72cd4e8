"""No committed run folder holds a machine's absolute path (a reader's
checkout is elsewhere): every text file under docs/*-run is checked."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: an absolute POSIX path into a machine's own folders
MACHINE_PATH = re.compile(r"(?<![\w.])/(?:work|tmp|root|home|Users|var)/\S")


def test_committed_runs_hold_no_machine_paths():
    found = []
    for run in sorted(ROOT.glob("docs/*-run")):
        for f in run.rglob("*"):
            if f.suffix not in (".md", ".txt", ".json", ".csv") or not f.is_file():
                continue
            for n, line in enumerate(f.read_text(errors="replace").splitlines(), 1):
                if MACHINE_PATH.search(line):
                    found.append(f"{f.relative_to(ROOT)}:{n}: {line.strip()[:80]}")
    assert not found, "\n".join(found[:20])
