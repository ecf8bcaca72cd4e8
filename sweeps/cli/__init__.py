"""glider-sweep: the study's command line.

  glider-sweep paper [--preset paper|quick|tiny] [--out DIR | --resume RUN_DIR]
  glider-sweep full [--preset full|quick|tiny] [--out DIR | --resume RUN_DIR]
  glider-sweep train --cues tau,V_w [--seeds N] [--steps N] [--train-start X,Y]
                     [--critic privileged|symmetric] [--memory-frames N]
                     [--learner td3|shac] [--out DIR | --resume RUN_DIR]
  glider-sweep evaluate CHECKPOINT_DIR [--starts ...] [--updraft ...] --out CSV
  glider-sweep optimum --out DIR [--restarts N]
  glider-sweep robust RUN_DIR [--conditions all] --out DIR | --resume DIR
  glider-sweep animate RUN_DIR [--agent N] [--start K[,K]] --out flight.gif

Bad input prints one line naming the problem and what is allowed, exits with
status 2 and leaves everything on disk as it was.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from dataclasses import dataclass

from sweeps.cli import options
from sweeps.errors import NonFiniteFlights, UsageError


class _Help(argparse.ArgumentDefaultsHelpFormatter):
    """Shows '(default: X)' after an option's help unless the help says it, or
    the default is None or False (then the help text says what happens)."""

    def _get_help_string(self, action):
        text = action.help or ""
        if "default" in text or action.default in (None, False, argparse.SUPPRESS):
            return text
        return super()._get_help_string(action)


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", _Help)
        super().__init__(*args, **kwargs)

    def error(self, message: str):  # one line; main() prints it and returns 2
        raise UsageError(f"{message} (see '{self.prog} --help')")


@dataclass(frozen=True)
class Command:
    """A sub-command: its name, one-line help and description, the option
    groups it takes (sweeps.cli.options) and its runner, 'module:function',
    imported only when it runs (the runners import JAX; --help does not)."""

    name: str
    help: str
    description: str
    options: tuple[options.OptionGroup, ...]
    runner: str


COMMANDS: tuple[Command, ...] = (
    Command(
        "paper", "the paper's study S0-S4",
        "Train and evaluate the paper's cue study S0-S4 with the yardsticks B2 "
        "(optimum) and B3 (classical pilot), then write results.csv, results.json, "
        "figures/ (and, but for the tiny preset, a 3-D animation of the all-cue "
        "agent) and report.md into a new run folder (--out) or continue an "
        "interrupted one (--resume). The protocol: docs/study.md.",
        (options.preset_of(options.spec.PRESETS), options.paper_overrides,
         options.where("runs/paper-PRESET-YYYYmmdd-HHMMSS"), options.nonfinite),
        "sweeps.cli.paper:cmd_paper"),
    Command(
        "train", "train one cue set's agents",
        "Train agents that see only the chosen cues, with the paper preset's S4 "
        "settings (TD3, budget, heading spread, critic), each keeping its best "
        "validated snapshot, with checkpoints, a progress bar and --resume as "
        "'paper' has; fly them with 'glider-sweep evaluate RUN_DIR --out "
        "FILE.csv'.",
        (options.train_options, options.train_overrides,
         options.where("runs/train-CUES-YYYYmmdd-HHMMSS")),
        "sweeps.cli.train:cmd_train"),
    Command(
        "full", "B1: every single cue, pair and leave-one-out retrained",
        "The full combinatorial study (B1, beyond the paper): retrain the 12 "
        "single cues, the 66 pairs, the 12 leave-one-out sets and all 12 cues "
        "(91 sets) from S4's three training starts x 3 seeds in one compiled, "
        "sharded batch, keep each agent's best validated snapshot, fly every agent "
        "from the eight evaluation starts, find B2 (the optimum), then write "
        "results.csv, figures/ (pair heat map, leave-one-out, top 15, what each cue "
        "adds) and report.md with bootstrap intervals. docs/study.md, B1.",
        (options.preset_of(options.spec.FULL_PRESETS),
         options.where("runs/full-YYYYmmdd-HHMMSS"), options.full_beside,
         options.nonfinite),
        "sweeps.cli.full:cmd_full"),
    Command(
        "evaluate", "batch-evaluate saved agents",
        "Fly every saved agent of a run from the chosen starts in the chosen "
        "Gaussian updraft with the chosen cues; write one CSV row per flight (the "
        "columns of results.csv).",
        (options.evaluate_options, options.out_file("CSV", "CSV to write (new)"),
         options.nonfinite),
        "sweeps.cli.evaluate:cmd_evaluate"),
    Command(
        "optimum", "B2: the optimum per evaluation start",
        "B2: for each of the paper's eight evaluation starts, the 100 open-loop "
        "setpoints that maximise R, found by gradient ascent through the simulator "
        "(docs/study.md, B2); writes optimum.csv and optimum_trajectories.npz into "
        "--out.",
        (options.out_file("DIR", "folder for optimum.csv"),
         options.restarts(64, "start (more restarts give a tighter bound)")),
        "sweeps.cli.optimum:cmd_optimum"),
    Command(
        "robust", "S5: every agent, B3 and B2 in real air",
        "Fly every saved agent of a run, the classical pilot (B3) and the optimum "
        "(B2) from the eight evaluation starts in a table of air conditions "
        "(Gedeon and Allen thermals, several thermals, wind with drift, "
        "turbulence, cue noise); write robust.csv, optimum.csv, summary.json, "
        "robust.png and report.md (which cue sets keep their rank, which collapse) "
        "into a new folder. docs/study.md, S5.",
        (options.robust_options, options.restarts(8, "start and condition"),
         options.where("none, one of --out and --resume is required"),
         options.nonfinite),
        "sweeps.cli.robust:cmd_robust"),
    Command(
        "animate", "a 3-D animation of one agent's flights",
        "Fly one saved agent of a run from evaluation starts and write a 3-D "
        "animation: the flight over the updraft field, the glider drawn with its "
        "attitude, and its altitude and specific energy g h + V^2/2 (J/kg) as it "
        "flies.",
        (options.animate_options, options.out_file(
            "FILE", "file to write (new): .gif, or .mp4 where matplotlib finds "
                    "ffmpeg")),
        "sweeps.cli.animate:cmd_animate"),
)


def build_parser() -> argparse.ArgumentParser:
    """glider-sweep's parser: the multi-host options, then one sub-parser per
    entry of COMMANDS with its option groups."""
    parser = _Parser(prog="glider-sweep", description=__doc__.split("\n\n")[0],
                     epilog=__doc__.split("\n\n")[-1])
    options.distributed(parser)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for command in COMMANDS:
        sub_parser = sub.add_parser(command.name, help=command.help,
                                    description=command.description)
        for add_options in command.options:
            add_options(sub_parser)
    return parser


def _runner(name: str):
    """The function that runs sub-command ``name`` (its module imported now)."""
    command = next(c for c in COMMANDS if c.name == name)
    module, function = command.runner.split(":")
    return getattr(importlib.import_module(module), function)


def _refused(err: Exception) -> int:
    """Print the one-line error; exit status 2."""
    print(f"glider-sweep: error: {err}", file=sys.stderr)
    return 2


def main(argv: list[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
    except UsageError as err:
        return _refused(err)
    from sweeps.distributed import start

    try:
        start(args)  # CPU devices, and jax.distributed with --distributed
        _runner(args.command)(args)
    except (UsageError, FileExistsError) as err:
        return _refused(err)
    except NonFiniteFlights as err:
        print(f"glider-sweep: error: {err}", file=sys.stderr)
        return 3
    except KeyboardInterrupt:
        print("\nglider-sweep: interrupted; continue with --resume RUN_DIR",
              file=sys.stderr)
        return 130
    return 0
