"""A StudySpec field declares its option, help, choices and the schema that
added it in one place (sweeps.spec.declare): the command line's options and the
run folders' migration are derived from those declarations, so a new field
touches spec.py alone."""

from __future__ import annotations

import argparse
import dataclasses

import pytest

from sweeps import spec
from sweeps.cli import build_parser, options
from sweeps.storage import schema


def _extended():
    """StudySpec with one more field, declared as a new one would be."""
    wing = spec.declare(1.0, added_in=9, before=0.9, option="--wing-span-m",
                        commands=("paper",), kind="number", metavar="M",
                        help="the wing span, m")
    return dataclasses.make_dataclass("Extended", [("wing_span_m", float, wing)],
                                      bases=(spec.StudySpec,), frozen=True)


def test_a_declared_field_becomes_an_option_and_a_migration():
    extended = _extended()
    parser = argparse.ArgumentParser()
    options.spec_overrides(parser, "paper", lambda name: "1", cls=extended)
    args = parser.parse_args(["--wing-span-m", "2.5", "--critic", "symmetric"])
    assert (args.wing_span_m, args.critic) == (2.5, "symmetric")
    assert "the wing span, m (default: 1)" in parser.format_help()
    with pytest.raises(SystemExit):
        parser.parse_args(["--wing-span-m", "nan"])  # its declared parser
    assert schema.spec_added_in(extended)[9] == {"wing_span_m": 0.9}
    assert schema.spec_added_in(extended)[2] == schema.SPEC_ADDED_IN[2]


def test_every_declared_option_reaches_its_commands_and_the_spec():
    subs = build_parser()._subparsers._group_actions[0].choices
    for command in ("paper", "train"):
        flags = {o for a in subs[command]._actions for o in a.option_strings}
        for name, d in spec.options_of(command).items():
            assert d.option in flags and d.help, (command, name)
    args = build_parser().parse_args(["paper", "--critic", "symmetric",
                                      "--memory-frames", "0"])
    study = options.with_spec_options(spec.PRESETS["paper"], args, "paper")
    assert (study.critic, study.memory_frames) == ("symmetric", 0)


def test_migration_fills_each_field_with_what_older_runs_ran_with():
    d = spec.PRESETS["tiny"].to_dict()
    for version, fields in schema.SPEC_ADDED_IN.items():
        for name, before in fields.items():
            older = {k: v for k, v in d.items() if k != name}
            assert schema.migrate_spec(older, version - 1)[name] == before
            assert name not in schema.migrate_spec(older, version)


def test_paper_steps_sets_the_budget_and_real_airs_ramp(capsys):
    """`glider-sweep paper --steps N` trains N steps per agent; the real-air
    ramp spans 4/7 of them; a budget that is not whole chunks is refused before
    anything is written, naming the option."""
    from sweeps.cli import main
    from sweeps.recipe import REAL_AIR_RAMP_FRACTION, real_air_distribution

    args = build_parser().parse_args(["paper", "--preset", "real-air",
                                      "--steps", "70000"])
    study = options.with_spec_options(spec.PRESETS["real-air"], args, "paper")
    assert study.total_steps == 70_000
    assert real_air_distribution(study).ramp_steps == round(
        REAL_AIR_RAMP_FRACTION * 70_000) == 40_000
    assert main(["paper", "--preset", "quick", "--steps", "7500",
                 "--out", "/nonexistent/never"]) == 2
    err = capsys.readouterr().err
    assert "--steps: total_steps = 7500" in err and "chunk_steps = 5000" in err
