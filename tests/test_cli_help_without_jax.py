"""glider-sweep --help, and every sub-command's, answers without importing JAX
(or the simulator and learners built on it), and still shows the presets and
the defaults they give: a fresh process runs each --help as the console script
does and then lists the heavy modules it holds."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from sweeps.cli import COMMANDS
from sweeps.spec import FULL_PRESETS, PRESETS

ROOT = Path(__file__).resolve().parents[1]
HEAVY = ("jax", "jaxlib", "flax", "optax", "glider_jax", "agents", "pilots")
ARGVS = [[]] + [[c.name] for c in COMMANDS]

#: Runs python -m sweeps ARGV --help for every ARGV in one fresh process; prints
#: each one's exit status, help text and the heavy modules loaded so far.
PROGRAM = """
import contextlib, io, json, runpy, sys
answers = {}
for argv in ARGVS:
    sys.argv = ["glider-sweep", *argv, "--help"]
    text, code = io.StringIO(), None
    with contextlib.redirect_stdout(text):
        try:
            runpy.run_module("sweeps", run_name="__main__", alter_sys=True)
        except SystemExit as done:
            code = done.code
    answers[" ".join(argv)] = {"code": code, "help": text.getvalue(), "heavy": sorted(
        m for m in sys.modules if m.split(".")[0] in HEAVY)}
print(json.dumps(answers))
"""


@pytest.fixture(scope="module")
def answers() -> dict:
    code = f"ARGVS = {ARGVS!r}\nHEAVY = {set(HEAVY)!r}\n{PROGRAM}"
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, timeout=120,
                          capture_output=True, text=True,
                          env={**os.environ, "COLUMNS": "100"})
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def _flat(text: str) -> str:
    """The help on one line: argparse wraps at spaces and after hyphens
    (textwrap's break_on_hyphens), so a word broken after its hyphen is joined."""
    return re.sub(r"\s+", " ", re.sub(r"(?<=\w)-\s+(?=\w)", "-", text))


@pytest.mark.parametrize("argv", [" ".join(a) for a in ARGVS])
def test_help_answers_without_jax(answers, argv):
    answer = answers[argv]
    assert answer["code"] == 0
    assert "usage: glider-sweep" in answer["help"]
    assert answer["heavy"] == [], f"--help of {argv!r} imported {answer['heavy']}"


def test_the_top_help_lists_every_sub_command(answers):
    text = _flat(answers[""]["help"])
    for command in COMMANDS:
        assert f"{command.name} {command.help}" in text


@pytest.mark.parametrize(("command", "presets"), [("paper", PRESETS),
                                                  ("full", FULL_PRESETS)])
def test_help_shows_the_presets_and_their_sizes(answers, command, presets):
    text = _flat(answers[command]["help"])
    assert "{" + ",".join(presets) + "}" in text
    for name, spec in presets.items():
        assert f"{name}: {len(spec.agents())} agents x {spec.total_steps} steps" in text
    assert f"(default: {next(iter(presets))}; with --resume" in text


def test_paper_help_shows_each_presets_defaults(answers):
    text = _flat(answers["paper"]["help"])
    for field in ("train_heading_spread_deg", "memory_frames"):
        values = ", ".join(f"{name} {getattr(s, field):g}"
                           for name, s in PRESETS.items())
        assert f"(default: the preset's: {values})" in text, field
    critics = ", ".join(f"{name} {s.critic}" for name, s in PRESETS.items())
    assert f"(default: the preset's: {critics})" in text


def test_train_help_shows_the_paper_presets_defaults(answers):
    text = _flat(answers["train"]["help"])
    paper = PRESETS["paper"]
    for value in (paper.s4_seeds, paper.total_steps, paper.update_every,
                  paper.memory_frames, paper.critic, paper.learner, paper.air):
        assert f"(default: {value}, the paper preset's" in text, value
