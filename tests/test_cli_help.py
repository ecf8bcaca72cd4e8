"""glider-sweep SUB-COMMAND --help, as a newcomer reads it: a description, and
for every option what it does and its default; the presets named in the help
and in the error are the same (sweeps.spec.PRESETS)."""

from __future__ import annotations

import argparse
import re

import pytest

from sweeps.cli import build_parser, main
from sweeps.spec import PRESETS


def _subparsers() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    action = next(a for a in parser._actions
                  if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def _flat(text: str) -> str:
    return re.sub(r"\s+", " ", text)


SUBCOMMANDS = sorted(_subparsers())


def test_every_sub_command_is_listed():
    assert SUBCOMMANDS == ["animate", "evaluate", "full", "optimum", "paper", "robust",
                           "train"]


@pytest.mark.parametrize("name", SUBCOMMANDS)
def test_help_has_a_description_and_every_default(name, capsys):
    with pytest.raises(SystemExit) as done:
        main([name, "--help"])
    assert done.value.code == 0
    text = _flat(capsys.readouterr().out)
    sub = _subparsers()[name]
    assert sub.description and len(sub.description) > 60
    assert _flat(sub.description) in text
    for action in sub._actions:
        if isinstance(action, argparse._HelpAction):
            continue
        assert action.help, f"{name} {action.dest}: no help"
        if not action.option_strings or action.required:
            continue  # positional or required: no default to show
        if action.default is None:
            assert "default" in action.help, f"{name} {action.dest}: no default"
        else:
            assert f"(default: {action.default})" in text, (name, action.dest)


def test_evaluate_help_gives_updraft_units_and_cue_default(capsys):
    with pytest.raises(SystemExit):
        main(["evaluate", "--help"])
    text = _flat(capsys.readouterr().out)
    assert "w0 in m/s" in text and "spread in m^2" in text
    assert "(default: w0=8,x_c=0,y_c=0,spread=2500)" in text
    assert "(default: own)" in text
    assert "(default: 64)" in _flat(_subparsers()["optimum"].format_help())


def test_presets_in_help_and_error_are_the_presets(tmp_path, capsys):
    names = ", ".join(PRESETS)
    assert f"one of {names} " in _flat(_subparsers()["paper"].format_help())
    assert "{" + ",".join(PRESETS) + "}" in _subparsers()["paper"].format_usage()
    assert main(["paper", "--preset", "nope", "--out", str(tmp_path / "new")]) == 2
    assert not (tmp_path / "new").exists()
    assert f"allowed: {names}" in capsys.readouterr().err


def test_parsing_starts_no_jax_backend():
    """The parser of every sub-command imports nothing that starts XLA (a module
    computing with jnp at import would), so start() can still ask for one CPU
    device per core: a fresh process parses, then sees no backend up."""
    import subprocess
    import sys

    code = "\n".join([
        "from sweeps.cli import build_parser",
        "from jax._src import xla_bridge",
        "p = build_parser()",
        f"for name in {SUBCOMMANDS!r}:",
        "    try:",
        "        p.parse_args([name, '--out', 'x'])",
        "    except ValueError:",  # a usage error, as a bad line gives
        "        pass",
        "assert not xla_bridge.backends_are_initialized(), 'backend started'"])
    done = subprocess.run([sys.executable, "-c", code], capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0, done.stderr
