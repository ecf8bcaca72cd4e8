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
    "glider_jax": ({"agents", "pilots", "sweeps", "research"}, set()),
    "agents": ({"glider_jax", "pilots", "sweeps", "research"}, set()),
    "pilots": ({"agents", "sweeps", "research"}, {"agents.acting", "agents.contract"}),
    # the product never imports the research probes (research/README.md)
    "sweeps": ({"research", "benchmarks", "tests"}, set()),
    # research/ uses the product as a user would, from the installed package
    "research": ({"benchmarks", "tests"}, set()),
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


# The rooms inside sweeps/: who may import whom. A module's room is its first
# name under sweeps (cli, stages, storage, analysis, or a top module such as
# study, spec, errors). Leaves first: errors imports nothing of sweeps, airs (the
# registry of every air) only errors, spec only airs and errors, distributed
# only errors, recipe (a spec -> its envs and learner config) only airs and
# spec; storage keeps what a run writes and knows no stage; stages compute and
# know no analysis; analysis reads results (and may fly, as the animation does,
# through stages); the pipelines (study, full_study, robust_study) compose
# stages, storage and analysis; cli, the command line, may import everything,
# and nothing imports it.
_BELOW_STAGES = {"errors", "airs", "spec", "recipe", "distributed", "storage"}
SWEEPS_ROOMS: dict[str, set[str]] = {
    "errors": set(),
    "airs": {"errors"},
    "spec": {"errors", "airs"},
    "recipe": {"errors", "airs", "spec"},
    "distributed": {"errors"},
    "storage": _BELOW_STAGES,
    "stages": _BELOW_STAGES | {"stages"},
    "analysis": _BELOW_STAGES | {"stages", "analysis"},
    "saved": _BELOW_STAGES | {"stages"},
    "study": _BELOW_STAGES | {"stages", "analysis"},
    # a real-air B1 flies its agents' S5 too (sweeps.full_study.s5_stage)
    "full_study": _BELOW_STAGES | {"stages", "analysis", "study", "robust_study"},
    "robust_study": _BELOW_STAGES | {"stages", "analysis", "study"},
    "cli": _BELOW_STAGES | {"stages", "analysis", "study", "full_study",
                            "robust_study", "saved", "cli"},
    "__init__": {"saved"},
    "__main__": {"cli"},
}


def sweeps_modules() -> dict[str, Path]:
    """Every module of sweeps by dotted name (packages by their own name)."""
    out = {}
    for f in sorted((ROOT / "sweeps").rglob("*.py")):
        parts = list(f.relative_to(ROOT).with_suffix("").parts)
        if parts[-1] == "__init__" and len(parts) > 2:
            parts = parts[:-1]
        out[".".join(parts)] = f
    return out


def sweeps_imports(source: str, known: set[str]) -> set[str]:
    """The modules of sweeps (names in ``known``) that ``source`` imports;
    ``from sweeps.x import y`` counts as sweeps.x.y where that is a module."""
    found = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [f"{node.module}.{alias.name}" for alias in node.names]
            names = [n if n in known else node.module for n in names]
        else:
            continue
        found.update(n for n in names if n in known)
    return found


def room(module: str) -> str:
    """sweeps.storage.rundir -> storage; sweeps.study -> study; sweeps -> __init__."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def room_violations(graph: dict[str, set[str]]) -> list[str]:
    """'a -> b' for every import of graph that SWEEPS_ROOMS does not allow."""
    return [f"{a} -> {b}" for a, deps in sorted(graph.items()) for b in sorted(deps)
            if room(b) not in SWEEPS_ROOMS.get(room(a), set())]


def import_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The import circles of graph: its strongly connected components of more
    than one module, or of one that imports itself (Tarjan's algorithm)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    cycles: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                component.append(w)
                if w == v:
                    break
            if len(component) > 1 or v in graph.get(v, ()):
                cycles.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return cycles


def sweeps_graph() -> dict[str, set[str]]:
    modules = sweeps_modules()
    known = set(modules)
    return {name: sweeps_imports(path.read_text(), known) - {name}
            for name, path in modules.items()}


def test_room_check_catches_a_planted_import_and_a_planted_circle():
    """The checks can fail: storage importing a stage, and a circle between
    distributed and storage (the one issue 25 found), are both caught."""
    planted = {"sweeps.storage.atomic": {"sweeps.distributed"},
               "sweeps.distributed": {"sweeps.storage.rundir"},
               "sweeps.storage.rundir": {"sweeps.storage.atomic",
                                         "sweeps.stages.fly"}}
    assert room_violations(planted) == ["sweeps.distributed -> sweeps.storage.rundir",
                                        "sweeps.storage.rundir -> sweeps.stages.fly"]
    assert import_cycles(planted) == [["sweeps.distributed", "sweeps.storage.atomic",
                                       "sweeps.storage.rundir"]]
    assert import_cycles({"a": {"b"}, "b": {"c"}, "c": set()}) == []
    known = {"sweeps.analysis", "sweeps.analysis.robust", "sweeps.errors"}
    assert sweeps_imports("from sweeps.analysis import robust as r\n"
                          "def f():\n    from sweeps.errors import UsageError\n",
                          known) == {"sweeps.analysis.robust", "sweeps.errors"}


def test_rooms_inside_sweeps_follow_the_layout():
    graph = sweeps_graph()
    assert set(map(room, graph)) <= set(SWEEPS_ROOMS), "a room without rules"
    assert room_violations(graph) == []


def test_sweeps_has_no_import_circle():
    """Function-local imports count: a circle hidden in a function is still one."""
    assert import_cycles(sweeps_graph()) == []
