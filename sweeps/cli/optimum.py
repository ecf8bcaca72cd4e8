"""glider-sweep optimum: the B2 bound for each of the eight evaluation starts."""

from __future__ import annotations

import argparse

from sweeps.errors import UsageError
from sweeps.storage.schema import OPTIMUM_CSV


def cmd_optimum(args: argparse.Namespace) -> None:
    """Write optimum.csv (B2) for the eight evaluation starts into --out."""
    if args.restarts < 1:
        raise UsageError(f"--restarts = {args.restarts} is invalid; allowed: >= 1")
    if args.out.exists() and not args.out.is_dir():
        raise UsageError(f"--out {args.out} is not a folder; allowed: a new or an "
                         "existing folder without optimum.csv")
    if (args.out / OPTIMUM_CSV).exists():
        raise UsageError(f"{args.out / 'optimum.csv'} already exists; choose a new "
                         "--out")
    from sweeps.distributed import is_main
    from sweeps.stages.optimum import run_optimum

    args.out.mkdir(parents=True, exist_ok=True)
    rows = run_optimum(args.out, restarts=args.restarts)
    for row in rows if is_main() else ():
        print(f"start ({row['start_x']:6.1f}, {row['start_y']:6.1f})  "
              f"R {row['R']:7.0f} J/kg")
