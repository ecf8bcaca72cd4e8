"""The layout shows the architecture: an import-linter style check of the rooms.

glider_jax (the simulator) imports none of the others; agents (the learner) knows
only the env contract, so it imports neither glider_jax nor pilots nor sweeps;
pilots (the yardsticks) fly the simulator through agents' rollout primitive and
import nothing of the learner itself nor of sweeps; sweeps composes them all.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: package -> (forbidden top-level packages, allowed modules of otherwise
#: forbidden packages)
RULES = {
    "glider_jax": ({"agents", "pilots", "sweeps"}, set()),
    "agents": ({"glider_jax", "pilots", "sweeps"}, set()),
    "pilots": ({"agents", "sweeps"}, {"agents.acting", "agents.contract"}),
}


def imported_modules(source: str) -> set[str]:
    """Every module a Python source imports: ``import a.b`` gives a.b, ``from a.b
    import c`` gives a.b, and ``from a import c`` (a package) gives a.c; relative
    imports keep their leading dots."""
    names = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = "." * node.level + (node.module or "")
            if node.level == 0 and "." not in base:
                names.update(f"{base}.{alias.name}" for alias in node.names)
            else:
                names.add(base)
    return names


def violations(package: str, source: str) -> list[str]:
    """The imports of ``source`` (a module of ``package``) that break RULES."""
    forbidden, allowed = RULES[package]
    return [name for name in sorted(imported_modules(source))
            if name.split(".")[0] in forbidden and name not in allowed]


def test_checker_flags_a_forbidden_import():
    """The check itself can fail: planted imports are caught, allowed ones pass."""
    assert violations("glider_jax", "import agents\n") == ["agents"]
    assert violations("agents", "from glider_jax.env import SoaringEnv\n") == [
        "glider_jax.env"]
    assert violations("pilots", "from agents.td3 import TrainState\n") == [
        "agents.td3"]
    assert violations("pilots", "from agents import td3\n") == ["agents.td3"]
    assert violations("pilots", "from agents import acting\n") == []
    assert violations("glider_jax", "import jax\nfrom flax import struct\n") == []


@pytest.mark.parametrize("package", sorted(RULES))
def test_package_imports_follow_the_layout(package):
    files = sorted((ROOT / package).rglob("*.py"))
    assert files, f"{package}/ has no modules"
    found = {str(f.relative_to(ROOT)): violations(package, f.read_text())
             for f in files}
    assert not {f: v for f, v in found.items() if v}, found
