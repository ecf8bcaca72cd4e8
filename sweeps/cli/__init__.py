"""glider-sweep: the study's command line.

  glider-sweep paper [--preset quick|paper|tiny] [--out DIR | --resume RUN_DIR]
  glider-sweep evaluate CHECKPOINT_DIR [--starts ...] [--updraft ...] --out CSV
  glider-sweep optimum --out DIR [--restarts N]

Bad input prints one line naming the problem and what is allowed, exits with
status 2 and leaves everything on disk as it was.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2
        raise SystemExit(f"glider-sweep: error: {message}")


def build_parser() -> argparse.ArgumentParser:
    from sweeps.distributed import add_options

    parser = _Parser(prog="glider-sweep", description=__doc__.split("\n\n")[0])
    add_options(parser)  # --distributed --coordinator --num-processes --process-id
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    paper = sub.add_parser("paper", help="the paper's study S0-S4")
    paper.add_argument("--preset", default=None,
                       help="quick (minutes), paper (default, the paper's scale); "
                            "with --resume, the run's own preset")
    paper.add_argument("--train-heading-spread-deg", type=float, default=None,
                       help="training starts head within +-this of +x (0 to 180; "
                            "0 = the paper's fixed heading); default: the preset's")
    where = paper.add_mutually_exclusive_group()
    where.add_argument("--out", type=Path, help="new run folder (must not exist)")
    where.add_argument("--resume", type=Path, help="continue this run folder")
    ev = sub.add_parser("evaluate", help="batch-evaluate saved agents")
    ev.add_argument("checkpoint", type=Path, help="a run folder or its agents/")
    ev.add_argument("--starts", default="eight",
                    help="'eight' (STUDY.md) or 'x,y;x,y;...' in m (north, east); "
                         "write --starts=-50,-50;... when the first is negative")
    ev.add_argument("--updraft", default="w0=8,x_c=0,y_c=0,spread=2500",
                    help="Gaussian updraft as 'w0=..,x_c=..,y_c=..,spread=..'")
    ev.add_argument("--cues", default="own",
                    help="'own' (each agent's training cues) or names joined by '+'"
                         " (the others show 0), e.g. 'tau+V_w'")
    ev.add_argument("--out", type=Path, required=True, help="CSV to write (new)")
    opt = sub.add_parser("optimum", help="B2: the optimum per evaluation start")
    opt.add_argument("--out", type=Path, required=True, help="folder for optimum.csv")
    opt.add_argument("--restarts", type=int, default=64)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from sweeps.distributed import start
    from sweeps.storage.rundir import UsageError

    try:
        start(args)  # CPU devices, and jax.distributed with --distributed
        if args.command == "paper":
            from sweeps.cli.paper import cmd_paper

            cmd_paper(args)
        elif args.command == "evaluate":
            from sweeps.cli.evaluate import cmd_evaluate

            cmd_evaluate(args)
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
