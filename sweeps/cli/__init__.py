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
import sys
from pathlib import Path

from sweeps.errors import UsageError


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


def _count(text: str) -> int:
    """An integer >= 1 (argparse type)."""
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r} is invalid; allowed: an integer "
                                         ">= 1")
    return value


def _frames(text: str) -> int:
    """An integer in [0, MAX_MEMORY_FRAMES] (argparse type of --memory-frames)."""
    from sweeps.spec import MAX_MEMORY_FRAMES

    try:
        value = int(text)
    except ValueError:
        value = -1
    if not 0 <= value <= MAX_MEMORY_FRAMES:
        raise argparse.ArgumentTypeError(f"{text!r} is invalid; allowed: an integer "
                                         f"0 to {MAX_MEMORY_FRAMES}")
    return value


def _memory_help(default: str) -> str:
    return ("past observations (1 s apart) each actor sees beside the present "
            "one, its own cues only (frame stacking; 0 = the paper's memoryless "
            f"actor) (default: {default})")


def _number(text: str) -> float:
    """A finite number (argparse type; ranges are checked where it is used)."""
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if value != value or value in (float("inf"), float("-inf")):
        raise argparse.ArgumentTypeError(f"{text!r} is invalid; allowed: a number")
    return value


def _preset_choices() -> str:
    from sweeps.spec import PRESETS

    return "{" + ",".join(PRESETS) + "}"


def _preset_help() -> str:
    from sweeps.spec import PRESETS

    sizes = "; ".join(f"{name}: {len(s.agents())} agents x {s.total_steps} steps"
                      for name, s in PRESETS.items())
    return (f"one of {', '.join(PRESETS)} ({sizes}) (default: paper; with --resume,"
            " the run's own preset)")


def _preset_defaults(field: str) -> str:
    """'paper X, quick Y, tiny Z': each preset's value of StudySpec ``field``."""
    from sweeps.spec import PRESETS

    def shown(value) -> str:
        return format(value, "g") if isinstance(value, (int, float)) else str(value)

    return ", ".join(f"{name} {shown(getattr(s, field))}"
                     for name, s in PRESETS.items())


def _updraft_default() -> str:
    from glider_jax import GaussianUpdraft

    u = GaussianUpdraft()
    return f"w0={u.w0:g},x_c={u.x_c:g},y_c={u.y_c:g},spread={u.spread:g}"


def _air_conditions() -> tuple[str, ...]:
    from sweeps.spec import AIR_CONDITIONS

    return AIR_CONDITIONS


def _critics() -> tuple[str, ...]:
    from sweeps.spec import CRITICS

    return CRITICS



def _learners() -> tuple[str, ...]:
    from sweeps.spec import LEARNERS

    return LEARNERS


def _shac_steps() -> tuple[int, int, int]:
    """SHAC's (default steps, metrics interval, chunk) for glider-sweep train."""
    from sweeps.spec import SHAC_CHUNK_STEPS, SHAC_LOG_INTERVAL, SHAC_STEPS

    return SHAC_STEPS, SHAC_LOG_INTERVAL, SHAC_CHUNK_STEPS


def _where(parser: argparse.ArgumentParser, default_out: str) -> None:
    """--out DIR | --resume RUN_DIR."""
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--out", type=Path, metavar="DIR",
                       help=f"new run folder, must not exist (default: {default_out})")
    where.add_argument("--resume", type=Path, metavar="RUN_DIR",
                       help="continue this run folder (default: none, start a new "
                            "run)")


def _train_parser(sub) -> None:
    """glider-sweep train: one cue set's agents (sweeps.cli.train)."""
    from sweeps.spec import PRESETS, S0_TRAIN_START

    base = PRESETS["paper"]
    train = sub.add_parser(
        "train", help="train one cue set's agents",
        description="Train agents that see only the chosen cues, with the paper "
                    "preset's S4 settings (TD3, budget, heading spread, critic), "
                    "each keeping its best validated snapshot, with checkpoints, "
                    "a progress bar and --resume as 'paper' has; fly them with "
                    "'glider-sweep evaluate RUN_DIR --out FILE.csv'.")
    train.add_argument("--cues", default=None, metavar="NAMES",
                       help="the live cues, names joined by ',' (e.g. tau,V_w), or "
                            "'all' (required for a new run: no default)")
    train.add_argument("--seeds", type=_count, default=None, metavar="N",
                       help=f"agents (seeds) to train (default: {base.s4_seeds}, "
                            "the paper preset's seeds per S4 training start)")
    train.add_argument("--steps", type=_count, default=None, metavar="N",
                       help="environment steps (1 s each) per agent (default: "
                            f"{base.total_steps}, the paper preset's)")
    x, y = S0_TRAIN_START
    train.add_argument("--train-start", default=None, metavar="X,Y",
                       help="training start in m (north, east); write "
                            f"--train-start={x:g},{y:g} for negative values "
                            f"(default: {x:g},{y:g})")
    train.add_argument("--update-every", type=_count, default=None, metavar="N",
                       help="env steps (1 s each) per critic update; 2 is the "
                            "paper's 2 s update interval and about halves the "
                            "update cost (default: "
                            f"{base.update_every}, the paper preset's)")
    train.add_argument("--critic", default=None, choices=_critics(),
                       help="what the critics see in training (see 'paper "
                            f"--help') (default: {base.critic})")
    train.add_argument("--air", default=None, choices=("paper", "varied"),
                       help="training air: 'paper' (the Gaussian, eq. 5) or "
                            "'varied' (drawn anew each episode: 1-3 Gaussian or "
                            "Gedeon thermals, wind with drift, Dryden gusts, cue "
                            "noise; glider_jax.varied_air); validation flies the "
                            f"paper's air (default: {base.air})")
    train.add_argument("--train-heading-spread-deg", type=_number, default=None,
                       metavar="DEG",
                       help="training starts head within +-this of +x, in degrees "
                            f"(0 to 180) (default: {base.train_heading_spread_deg:g})")
    train.add_argument("--memory-frames", type=_frames, default=None, metavar="N",
                       help=_memory_help(f"{base.memory_frames}, the paper preset's"))
    train.add_argument("--learner", default=None, choices=_learners(),
                       help="'td3' (the study's) or 'shac' (short-horizon "
                            "actor-critic through the simulator's gradients, "
                            "agents.shac; its --steps count every env of an agent: "
                            f"{_shac_steps()[1]}, {2 * _shac_steps()[1]}, ... "
                            f"{_shac_steps()[2]}, then multiples of "
                            f"{_shac_steps()[2]}; default {_shac_steps()[0]}) "
                            "(default: td3)")
    _where(train, "runs/train-CUES-YYYYmmdd-HHMMSS")


def _full_parser(sub) -> None:
    """glider-sweep full: B1 (sweeps.cli.full)."""
    from sweeps.spec import FULL_PRESETS

    sizes = "; ".join(f"{name}: {len(s.agents())} agents x {s.total_steps} steps"
                      for name, s in FULL_PRESETS.items())
    full = sub.add_parser(
        "full", help="B1: every single cue, pair and leave-one-out retrained",
        description="The full combinatorial study (B1, beyond the paper): retrain "
                    "the 12 single cues, the 66 pairs, the 12 leave-one-out sets "
                    "and all 12 cues (91 sets) from S4's three training starts x "
                    "3 seeds in one compiled, sharded batch, keep each agent's "
                    "best validated snapshot, fly every agent from the eight "
                    "evaluation starts, find B2 (the optimum), then write "
                    "results.csv, figures/ (pair heat map, leave-one-out, top 15, "
                    "what each cue adds) and report.md with bootstrap intervals. "
                    "docs/study.md, B1.")
    full.add_argument("--preset", default=None, metavar="{" + ",".join(FULL_PRESETS)
                      + "}",
                      help=f"one of {', '.join(FULL_PRESETS)} ({sizes}) (default: "
                           "full; with --resume, the run's own preset)")
    _where(full, "runs/full-YYYYmmdd-HHMMSS")


def _robust_parser(sub) -> None:
    """glider-sweep robust: S5 (sweeps.cli.robust)."""
    from sweeps.spec import AIR_CONDITIONS as NAMES

    rob = sub.add_parser(
        "robust", help="S5: every agent, B3 and B2 in real air",
        description="Fly every saved agent of a run, the classical pilot (B3) and "
                    "the optimum (B2) from the eight evaluation starts in a table "
                    "of air conditions (Gedeon and Allen thermals, several "
                    "thermals, wind with drift, turbulence, cue noise); "
                    "write robust.csv, optimum.csv, summary.json, robust.png and "
                    "report.md (which cue sets keep their rank, which collapse) "
                    "into a new folder. docs/study.md, S5.")
    rob.add_argument("run", type=Path, nargs="?", default=None, metavar="RUN_DIR",
                     help="a run folder with saved agents (or its agents/) "
                          "(required for a new folder)")
    rob.add_argument("--conditions", default="all", metavar="NAMES",
                     help="'all' or names joined by ',' from " + ", ".join(NAMES)
                          + " (the paper's air is always flown, first)")
    rob.add_argument("--restarts", type=_count, default=8, metavar="N",
                     help="B2's random restarts per start and condition")
    rob.add_argument("--iterations", type=_count, default=None, metavar="N",
                     help="B2's coarse Adam steps (default: pilots.optimum's)")
    rob.add_argument("--fine-iterations", type=_count, default=None, metavar="N",
                     help="B2's fine Adam steps (default: pilots.optimum's)")
    rob.add_argument("--optimum-from", type=Path, default=None, metavar="DIR",
                     help="take B2 from an earlier robust folder (the same "
                          "conditions and seed fly the same air) instead of "
                          "optimising again (default: none, optimise); a folder "
                          "with conditions/ or with optimum.csv (a committed run)")
    rob.add_argument("--own-optimum", default=None, metavar="NAMES",
                     help="conditions, joined by ',', whose B2 is optimised here "
                          "even with --optimum-from (their air changed since that "
                          "folder) (default: none)")
    _where(rob, "none, one of --out and --resume is required")


def build_parser() -> argparse.ArgumentParser:
    from sweeps.distributed import add_options

    parser = _Parser(prog="glider-sweep", description=__doc__.split("\n\n")[0],
                     epilog=__doc__.split("\n\n")[-1])
    add_options(parser)  # --distributed --coordinator --num-processes --process-id
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    paper = sub.add_parser(
        "paper", help="the paper's study S0-S4",
        description="Train and evaluate the paper's cue study S0-S4 with the "
                    "yardsticks B2 (optimum) and B3 (classical pilot), then write "
                    "results.csv, results.json, figures/ (and, but for the tiny "
                    "preset, a 3-D animation of the all-cue agent) and report.md "
                    "into a new run folder (--out) or continue an interrupted one "
                    "(--resume). The protocol: docs/study.md.")
    paper.add_argument("--preset", default=None, help=_preset_help(),
                       metavar=_preset_choices())
    paper.add_argument("--train-heading-spread-deg", type=_number, default=None,
                       metavar="DEG",
                       help="training starts head within +-this of +x, in degrees "
                            "(0 to 180; 0 = the paper's fixed heading) (default: "
                            "the preset's: "
                            f"{_preset_defaults('train_heading_spread_deg')})")
    paper.add_argument("--critic", default=None, choices=_critics(),
                       help="what the critics see in training: 'privileged' (all "
                            "12 cues and the altitude; the actor still sees only "
                            "its own cues) or 'symmetric' (the actor's cues, as in "
                            "the paper) (default: the preset's: "
                            f"{_preset_defaults('critic')})")
    paper.add_argument("--memory-frames", type=_frames, default=None, metavar="N",
                       help=_memory_help("the preset's: "
                                         + _preset_defaults("memory_frames")))
    _where(paper, "runs/paper-PRESET-YYYYmmdd-HHMMSS")
    _train_parser(sub)
    _full_parser(sub)
    ev = sub.add_parser(
        "evaluate", help="batch-evaluate saved agents",
        description="Fly every saved agent of a run from the chosen starts in the "
                    "chosen Gaussian updraft with the chosen cues; write one CSV "
                    "row per flight (the columns of results.csv).")
    ev.add_argument("checkpoint", type=Path, metavar="CHECKPOINT_DIR",
                    help="a run folder or its agents/")
    ev.add_argument("--starts", default="eight",
                    help="'eight' (the paper's evaluation starts, Fig. 6; "
                         "docs/study.md, Starts) or 'x,y;x,y;...' in m (north, "
                         "east); write --starts=-50,-50;... when the first is "
                         "negative")
    ev.add_argument("--updraft", default=None,
                    help="Gaussian updraft V_w = w0 exp(-((x-x_c)^2 + (y-y_c)^2) / "
                         "spread) (paper eq. 5) as 'w0=..,x_c=..,y_c=..,spread=..': "
                         "w0 in m/s (up), x_c and y_c in m (north, east), spread in "
                         "m^2; fields left out keep the paper's values (default: "
                         f"{_updraft_default()})")
    ev.add_argument("--air", default=None, metavar="CONDITION",
                    help="fly in one of S5's air conditions instead of --updraft: "
                         f"{', '.join(_air_conditions())} (docs/study.md, S5; "
                         "random air is drawn per start as S5 draws it; default: "
                         "none, fly --updraft)")
    ev.add_argument("--cues", default="own",
                    help="'own' (each agent's training cues) or names joined by '+'"
                         " (the others show 0), e.g. 'tau+V_w'")
    ev.add_argument("--out", type=Path, required=True, metavar="CSV",
                    help="CSV to write (new)")
    opt = sub.add_parser(
        "optimum", help="B2: the optimum per evaluation start",
        description="B2: for each of the paper's eight evaluation starts, the 100 "
                    "open-loop setpoints that maximise R, found by gradient ascent "
                    "through the simulator (docs/study.md, B2); writes optimum.csv "
                    "and optimum_trajectories.npz into --out.")
    opt.add_argument("--out", type=Path, required=True, metavar="DIR",
                     help="folder for optimum.csv")
    opt.add_argument("--restarts", type=_count, default=64, metavar="N",
                     help="random restarts of the search per start (an integer >= "
                          "1; more restarts give a tighter bound)")
    _robust_parser(sub)
    anim = sub.add_parser(
        "animate", help="a 3-D animation of one agent's flights",
        description="Fly one saved agent of a run from evaluation starts and write "
                    "a 3-D animation: the flight over the updraft field, the glider "
                    "drawn with its attitude, and its altitude and specific energy "
                    "g h + V^2/2 (J/kg) as it flies.")
    anim.add_argument("run", type=Path, metavar="RUN_DIR",
                      help="a finished run folder")
    anim.add_argument("--agent", type=int, default=None, metavar="N",
                      help="index of the agent (the 'agent' column of results.csv) "
                           "(default: the all-cue agent, results.json's "
                           "best_s0_agent)")
    anim.add_argument("--start", default="0", metavar="K[,K...]",
                      help="index of the evaluation start (0-7, paper Fig. 6; "
                           "docs/study.md, Starts), or two or more joined by ',' "
                           "(one panel each)")
    anim.add_argument("--stride", type=_count, default=2, metavar="N",
                      help="draw every this many 1 s steps")
    anim.add_argument("--dpi", type=_count, default=80, metavar="N",
                      help="resolution, dots per inch")
    anim.add_argument("--out", type=Path, required=True, metavar="FILE",
                      help="file to write (new): .gif, or .mp4 where matplotlib "
                           "finds ffmpeg")
    return parser


def main(argv: list[str] | None = None) -> int:
    from sweeps.distributed import start

    try:
        args = build_parser().parse_args(argv)
    except UsageError as err:
        print(f"glider-sweep: error: {err}", file=sys.stderr)
        return 2

    try:
        start(args)  # CPU devices, and jax.distributed with --distributed
        if args.command == "paper":
            from sweeps.cli.paper import cmd_paper

            cmd_paper(args)
        elif args.command == "full":
            from sweeps.cli.full import cmd_full

            cmd_full(args)
        elif args.command == "train":
            from sweeps.cli.train import cmd_train

            cmd_train(args)
        elif args.command == "evaluate":
            from sweeps.cli.evaluate import cmd_evaluate

            cmd_evaluate(args)
        elif args.command == "robust":
            from sweeps.cli.robust import cmd_robust

            cmd_robust(args)
        elif args.command == "animate":
            from sweeps.cli.animate import cmd_animate

            cmd_animate(args)
        else:
            from sweeps.cli.optimum import cmd_optimum

            cmd_optimum(args)
    except (UsageError, FileExistsError) as err:
        print(f"glider-sweep: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("\nglider-sweep: interrupted; continue with --resume RUN_DIR",
              file=sys.stderr)
        return 130
    return 0
