"""sweeps/ cites the project's own documents (docs/), never the reference notes
that are not in the repository, and every cited section exists."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SOURCES = sorted((ROOT / "sweeps").rglob("*.py"))
#: "(docs/study.md, Starts)", "docs/conventions.md, Frames": a file and a section.
CITATION = re.compile(r"(docs/[\w/-]+\.md)(?:, ([A-Za-z0-9][\w -]*))?")


def test_no_citation_of_missing_notes():
    for path in SOURCES:
        text = path.read_text()
        # the reference notes' names, spelled so this file does not cite them
        notes = [f"{n}.md" for n in ("STUDY", "AIRFRAME", "AIR")]
        for name in [*notes, "shared" + "/"]:
            assert name not in text, f"{path.relative_to(ROOT)} cites {name}"


def test_cited_docs_and_sections_exist():
    cited = [(path, m) for path in SOURCES
             for m in CITATION.finditer(re.sub(r"\s+", " ", path.read_text()))]
    assert len(cited) >= 5
    for path, m in cited:
        doc = ROOT / m.group(1)
        assert doc.is_file(), f"{path.relative_to(ROOT)} cites {m.group(1)}"
        if m.group(2):
            headings = [h for h in doc.read_text().splitlines() if h.startswith("#")]
            assert any(m.group(2).strip() in h for h in headings), (
                f"{path.relative_to(ROOT)} cites {m.group(0)}")
