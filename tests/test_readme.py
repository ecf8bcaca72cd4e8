"""The README's Python examples run as written (a newcomer copies them)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"
BLOCKS = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)


def test_readme_has_python_examples():
    assert BLOCKS


#: Blocks that train a library agent take a minute or more: the slow suite runs them.
SLOW = ("skrl",)
CASES = [pytest.param(i, marks=pytest.mark.slow) if any(w in b for w in SLOW) else i
         for i, b in enumerate(BLOCKS)]


@pytest.mark.parametrize("index", CASES)
def test_readme_python_example_runs(index):
    exec(compile(BLOCKS[index], f"README.md python block {index}", "exec"), {})
