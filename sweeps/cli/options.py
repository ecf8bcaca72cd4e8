"""The command line's option groups, each defined once and added to every
sub-command that takes it (sweeps.cli.COMMANDS lists which).

Jax-free, as is sweeps.spec: the parser, and so every --help, builds without the
simulator. The defaults shown are StudySpec's and the presets' (sweeps.spec);
none is copied here.
"""

from __future__ import annotations

import argparse
import dataclasses
from collections.abc import Callable
from pathlib import Path

from sweeps import spec
from sweeps.errors import UsageError

#: An option group: adds its options to a sub-command's parser.
OptionGroup = Callable[[argparse.ArgumentParser], None]


def count(text: str) -> int:
    """An integer >= 1 (argparse type)."""
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r} is invalid; allowed: an integer "
                                         ">= 1")
    return value


def integer_in(low: int, high: int) -> Callable[[str], int]:
    """An argparse type: an integer in [low, high]."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = low - 1
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"{text!r} is invalid; allowed: an "
                                             f"integer {low} to {high}")
        return value
    return parse


#: --memory-frames' type: an integer in [0, MAX_MEMORY_FRAMES].
frames = integer_in(0, spec.MAX_MEMORY_FRAMES)
#: S5's receding windows of B2 (--refine-windows), setpoints per window: 0 (none)
#: to an episode's 100.
REFINE_WINDOWS_MAX = 100


def number(text: str) -> float:
    """A finite number (argparse type; ranges are checked where it is used)."""
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if value != value or value in (float("inf"), float("-inf")):
        raise argparse.ArgumentTypeError(f"{text!r} is invalid; allowed: a number")
    return value


def shown(value) -> str:
    """A default as the help writes it: numbers with 'g', the rest as str."""
    return format(value, "g") if isinstance(value, int | float) else str(value)


def each_preset(field: str) -> str:
    """'the preset's: paper X, quick Y, tiny Z' (StudySpec ``field`` of each)."""
    return "the preset's: " + ", ".join(f"{name} {shown(getattr(s, field))}"
                                        for name, s in spec.PRESETS.items())


def paper_preset(field: str) -> str:
    """'X, the paper preset's' (StudySpec ``field`` of the preset train starts from)."""
    return f"{shown(getattr(spec.PRESETS['paper'], field))}, the paper preset's"


def where(default_out: str) -> OptionGroup:
    """--out DIR | --resume RUN_DIR, a new run folder's default named."""
    def add(parser: argparse.ArgumentParser) -> None:
        group = parser.add_mutually_exclusive_group()
        group.add_argument("--out", type=Path, metavar="DIR",
                           help=f"new run folder, must not exist (default: "
                                f"{default_out})")
        group.add_argument("--resume", type=Path, metavar="RUN_DIR",
                           help="continue this run folder (default: none, start a "
                                "new run)")
        parser.add_argument("--allow-dirty", action="store_true",
                            help="write a folder under docs/ from uncommitted "
                                 "code, refused without it; the manifest records "
                                 "it with the changes' sha256 (default: False)")
    return add


def nonfinite(parser: argparse.ArgumentParser) -> None:
    """--allow-nonfinite: a run whose flights met a non-finite state still
    exits 0 (it always says so and marks them in the column nonfinite)."""
    parser.add_argument("--allow-nonfinite", action="store_true",
                        help="exit 0 even when flights met a non-finite state "
                             "(they are reported and marked in the column "
                             "nonfinite either way; without it: exit status 3) "
                             "(default: False)")


def full_beside(parser: argparse.ArgumentParser) -> None:
    """--beside DIR for B1: an earlier, finished B1 folder the report puts this
    one beside (given on a resume, it redraws the report)."""
    _beside(parser, "an earlier, finished B1 folder (e.g. an older docs/full-run): "
                    "the report lists the settings that differ and every set's "
                    "rank and mean R then and now, its best five first; with "
                    "--resume of a finished run it redraws the report only")


def _beside(parser: argparse.ArgumentParser, what: str) -> None:
    """--beside DIR, an earlier folder the report compares with (``what``)."""
    parser.add_argument("--beside", type=Path, default=None, metavar="DIR",
                        help=what + " (default: none)")


def preset_of(presets: dict[str, spec.StudySpec]) -> OptionGroup:
    """--preset, one of ``presets`` (PRESETS or FULL_PRESETS; the first is the
    default, as sweeps.spec.preset takes it)."""
    sizes = "; ".join(f"{name}: {len(s.agents())} agents x {s.total_steps} steps"
                      for name, s in presets.items())

    def add(parser: argparse.ArgumentParser) -> None:
        parser.add_argument(
            "--preset", default=None, metavar="{" + ",".join(presets) + "}",
            help=f"one of {', '.join(presets)} ({sizes}) (default: "
                 f"{next(iter(presets))}; with --resume, the run's own preset)")
    return add


def paper_overrides(parser: argparse.ArgumentParser) -> None:
    """spec_overrides of glider-sweep paper: each preset keeps its own."""
    spec_overrides(parser, "paper", each_preset)


def train_overrides(parser: argparse.ArgumentParser) -> None:
    """spec_overrides of glider-sweep train: it keeps the paper preset's."""
    spec_overrides(parser, "train", paper_preset)


#: The value parsers a StudySpec field may declare (sweeps.spec.Declared.kind).
KINDS: dict[str, Callable[[str], object]] = {"count": count, "frames": frames,
                                             "number": number}


def spec_overrides(parser: argparse.ArgumentParser, command: str,
                   default_of: Callable[[str], str],
                   cls: type | None = None) -> None:
    """An option for each StudySpec field (of ``cls``, default StudySpec) that
    declares one for ``command`` (sweeps.spec.declare); ``default_of`` says
    what each keeps when its option is not given."""
    for name, d in spec.options_of(command, cls).items():
        parser.add_argument(
            d.option, dest=name, default=None, choices=d.choices,
            type=KINDS[d.kind] if d.kind else None, metavar=d.metavar,
            help=f"{d.help} (default: {default_of(name)})")


def with_spec_options(study: spec.StudySpec, args: argparse.Namespace,
                      command: str) -> spec.StudySpec:
    """``study`` with each StudySpec option of ``command`` that was given
    (sweeps.spec.options_of); a value the spec refuses is an error naming the
    option."""
    for name, declared in spec.options_of(command).items():
        value = getattr(args, name, None)
        if value is None:
            continue
        try:
            study = dataclasses.replace(study, **{name: value})
        except ValueError as err:
            raise UsageError(f"{declared.option}: {err}") from err
    return study


def train_options(parser: argparse.ArgumentParser) -> None:
    """glider-sweep train's own options: which agents, where, how long, and how."""
    x, y = spec.S0_TRAIN_START
    parser.add_argument("--cues", default=None, metavar="NAMES",
                        help="the live cues, names joined by ',' (e.g. tau,V_w), "
                             "or 'all' (required for a new run: no default)")
    parser.add_argument("--seeds", type=count, default=None, metavar="N",
                        help="agents (seeds) to train (default: "
                             f"{paper_preset('s4_seeds')} seeds per S4 start)")
    parser.add_argument("--steps", type=count, default=None, metavar="N",
                        help="environment steps (1 s each) per agent (default: "
                             f"{paper_preset('total_steps')})")
    parser.add_argument("--train-start", default=None, metavar="X,Y",
                        help="training start in m (north, east); write "
                             f"--train-start={x:g},{y:g} for negative values "
                             f"(default: {x:g},{y:g})")


def evaluate_options(parser: argparse.ArgumentParser) -> None:
    """glider-sweep evaluate: which agents, from where, in which air, seeing what."""
    updraft = ",".join(f"{k}={v:g}" for k, v in spec.PAPER_UPDRAFT.items())
    parser.add_argument("checkpoint", type=Path, metavar="CHECKPOINT_DIR",
                        help="a run folder or its agents/")
    parser.add_argument("--starts", default="eight",
                        help="'eight' (the paper's evaluation starts, Fig. 6; "
                             "docs/study.md, Starts) or 'x,y;x,y;...' in m (north, "
                             "east); write --starts=-50,-50;... when the first is "
                             "negative")
    parser.add_argument("--updraft", default=None,
                        help="Gaussian updraft V_w = w0 exp(-((x-x_c)^2 + "
                             "(y-y_c)^2) / spread) (paper eq. 5) as 'w0=..,x_c=..,"
                             "y_c=..,spread=..': w0 in m/s (up), x_c and y_c in m "
                             "(north, east), spread in m^2; fields left out keep "
                             f"the paper's values (default: {updraft})")
    parser.add_argument("--air", default=None, metavar="AIR",
                        help="fly in one of the study's airs (S5's conditions "
                             "and the training airs) instead of --updraft: "
                             f"{', '.join(spec.AIRS)} (docs/study.md, S5; random "
                             "air is drawn per start as S5 draws it; default: "
                             "none, fly --updraft)")
    parser.add_argument("--cues", default="own",
                        help="'own' (each agent's training cues) or names joined by"
                             " '+' (the others show 0), e.g. 'tau+V_w'")


def out_file(metavar: str, what: str) -> OptionGroup:
    """A required --out: a new file or folder the command writes (``what``)."""
    def add(parser: argparse.ArgumentParser) -> None:
        parser.add_argument("--out", type=Path, required=True, metavar=metavar,
                            help=what)
    return add


def restarts(default: int, per: str) -> OptionGroup:
    """--restarts N: B2's random restarts of its search, ``per`` what."""
    def add(parser: argparse.ArgumentParser) -> None:
        parser.add_argument("--restarts", type=count, default=default, metavar="N",
                            help=f"B2's random restarts of the search per {per}")
    return add


def robust_options(parser: argparse.ArgumentParser) -> None:
    """glider-sweep robust: which run, in which air, and how B2 is found."""
    parser.add_argument("run", type=Path, nargs="?", default=None, metavar="RUN_DIR",
                        help="a run folder with saved agents (or its agents/) "
                             "(required for a new folder)")
    parser.add_argument("--conditions", default="all", metavar="NAMES",
                        help="'all' (" + ", ".join(spec.AIR_CONDITIONS)
                             + ") or names joined by ',' from "
                             + ", ".join(spec.AIRS)
                             + " (the paper's air is always flown, first)")
    parser.add_argument("--iterations", type=count, default=None, metavar="N",
                        help="B2's coarse Adam steps (default: pilots.optimum's)")
    parser.add_argument("--fine-iterations", type=count, default=None, metavar="N",
                        help="B2's fine Adam steps (default: pilots.optimum's)")
    parser.add_argument("--optimum-from", type=Path, default=None, metavar="DIR",
                        help="take B2 from an earlier robust folder (the same "
                             "conditions and seed fly the same air) instead of "
                             "optimising again (default: none, optimise); a folder"
                             " with conditions/ or with optimum.csv (a committed "
                             "run)")
    _beside(parser, "an earlier robust folder of other agents in the same "
                    "conditions and seed (e.g. docs/paper-run/robust): the report puts "
                    "these agents beside those, R / B2 and ranks")
    parser.add_argument("--refine-windows", type=integer_in(0, REFINE_WINDOWS_MAX),
                        default=10, metavar="N",
                        help="refine the warm-started B2 in receding windows of N "
                             "one-second setpoints, moving N/2 at a time "
                             "(pilots.receding; kept only where R rises; 0 = none)")
    parser.add_argument("--reference-from", type=Path, default=None, metavar="DIR",
                        help="take each condition's whole reference (the fair "
                             "optimum, warm-started and refined) from an earlier "
                             "robust folder of the same air, raised to the best "
                             "flight flown here, instead of searching B2 again "
                             "(minutes, not an hour; a bound found for that "
                             "folder's pilots) (default: none, search)")
    parser.add_argument("--own-optimum", default=None, metavar="NAMES",
                        help="conditions, joined by ',', whose B2 is optimised "
                             "here even with --optimum-from (their air changed "
                             "since that folder) (default: none)")


def animate_options(parser: argparse.ArgumentParser) -> None:
    """glider-sweep animate: which agent, from which starts, how it is drawn."""
    parser.add_argument("run", type=Path, metavar="RUN_DIR",
                        help="a finished run folder")
    parser.add_argument("--agent", type=int, default=None, metavar="N",
                        help="index of the agent (the 'agent' column of "
                             "results.csv) (default: the all-cue agent, "
                             "results.json's best_s0_agent)")
    parser.add_argument("--start", default="0", metavar="K[,K...]",
                        help=f"index of the evaluation start (0-"
                             f"{len(spec.EVAL_STARTS) - 1}, paper Fig. 6; "
                             "docs/study.md, Starts), or two or more joined by ','"
                             " (one panel each)")
    parser.add_argument("--stride", type=count, default=2, metavar="N",
                        help="draw every this many 1 s steps")
    parser.add_argument("--dpi", type=count, default=80, metavar="N",
                        help="resolution, dots per inch")


def distributed(parser: argparse.ArgumentParser) -> None:
    """--distributed and its three settings (read by sweeps.distributed.start)."""
    group = parser.add_argument_group(
        "multi-host", "start the same command on every host (process); the run "
        "folder must be on a filesystem all of them share")
    group.add_argument("--distributed", action="store_true",
                       help="one run over several processes (jax.distributed): "
                            "give the three options below, or start it under a "
                            "cluster manager jax detects (SLURM srun, Open MPI)")
    group.add_argument("--coordinator", metavar="HOST:PORT", default=None,
                       help="process 0's address and a free port, the same on "
                            "every process (default: JAX_COORDINATOR_ADDRESS or "
                            "the cluster manager's)")
    group.add_argument("--num-processes", metavar="N", type=int, default=None,
                       help="how many processes take part")
    group.add_argument("--process-id", metavar="I", type=int, default=None,
                       help="this process's number, 0 to N-1 (0 writes the files)")
