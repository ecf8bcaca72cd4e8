"""glider-sweep train: one cue set's agents, trained as the study trains S4's."""

from __future__ import annotations

import argparse
import dataclasses
import sys

import agents
from glider_jax import CUE_NAMES
from sweeps.cli import folder, options
from sweeps.distributed import is_main
from sweeps.errors import UsageError
from sweeps.recipe import learner_config, learner_preset
from sweeps.spec import S0_TRAIN_START, StudySpec, cue_label, options_of, preset
from sweeps.storage.rundir import MANIFEST, RunDir
from sweeps.study import run_train

COMMAND = "train"
#: The options that define a new run (a resumed run keeps its own).
SPEC_OPTIONS = ("cues", "seeds", "steps", "train_start", *options_of(COMMAND))


def parse_cue_set(text: str) -> tuple[str, ...]:
    """'tau,V_w' (or 'tau+V_w', or 'all') -> cue names, in the order given."""
    if text == "all":
        return CUE_NAMES
    names = [n.strip() for n in text.replace("+", ",").split(",") if n.strip()]
    unknown = [n for n in names if n not in CUE_NAMES]
    if not names or unknown:
        raise UsageError(f"--cues {text!r}: cue {(unknown or [''])[0]!r} is unknown;"
                         f" allowed: 'all' or names joined by ',' from "
                         f"{', '.join(CUE_NAMES)}")
    if len(set(names)) != len(names):
        raise UsageError(f"--cues {text!r} names a cue twice; allowed: each cue once")
    return tuple(names)


def parse_train_start(text: str) -> tuple[float, float]:
    """'x,y' in m (north, east) -> a training start."""
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError:
        raise UsageError(f"--train-start {text!r} is not understood; allowed: 'x,y' "
                         "in metres, e.g. --train-start=-50,-50") from None
    if not all(abs(v) <= 1000.0 for v in (x, y)):
        raise UsageError(f"--train-start {text!r} is out of range; allowed: -1000 "
                         "to 1000 m each")
    return (x, y)


def _steps(args: argparse.Namespace, base: StudySpec) -> tuple[int, int]:
    """(total steps, chunk steps) of --steps, checked against the intervals."""
    steps = args.steps if args.steps is not None else base.total_steps
    chunk = min(base.chunk_steps, steps)
    if steps % chunk or steps % base.log_interval:
        raise UsageError(
            f"--steps {steps} is not a multiple of {base.chunk_steps} (the checkpoint"
            f" interval) nor up to it a multiple of {base.log_interval} (the metrics"
            f" interval); allowed: {base.log_interval}, {2 * base.log_interval}, ..."
            f" {base.chunk_steps}, then multiples of {base.chunk_steps}")
    return steps, chunk


def train_spec(args: argparse.Namespace) -> StudySpec:
    """The paper preset's S4 settings with the one cue set, start and seeds."""
    learner = args.learner or preset("paper").learner
    base = learner_preset(learner, args.air)
    steps, chunk = _steps(args, base)
    start = (S0_TRAIN_START if args.train_start is None
             else parse_train_start(args.train_start))
    spec = dataclasses.replace(
        base, preset=COMMAND, total_steps=steps, chunk_steps=chunk, s0_seeds=0,
        s4_seeds=args.seeds or base.s4_seeds, s4_combos=(parse_cue_set(args.cues),),
        s4_train_starts=(start,))
    spec = options.with_spec_options(spec, args, COMMAND)
    try:
        agents.validate_config(learner_config(spec))  # before anything is written
    except ValueError as err:
        raise UsageError(str(err)) from err
    return spec


def _resumed_spec(args: argparse.Namespace) -> StudySpec:
    given = [f"--{o.replace('_', '-')}" for o in SPEC_OPTIONS
             if getattr(args, o) is not None]
    if given:
        raise UsageError(f"{given[0]} with --resume: a resumed run keeps its own "
                         "settings; allowed: --resume RUN_DIR alone")
    own = RunDir.spec_of(args.resume)
    try:
        return StudySpec.from_dict(own)
    except ValueError as err:
        raise UsageError(f"{args.resume / MANIFEST}: {err}") from err


def cmd_train(args: argparse.Namespace) -> None:
    """Train one cue set's agents into a new folder (--out) or continue one."""
    if args.resume is None and args.cues is None:
        raise UsageError("--cues is required for a new run; allowed: 'all' or "
                         f"names joined by ',' from {', '.join(CUE_NAMES)}")
    spec = _resumed_spec(args) if args.resume is not None else train_spec(args)
    run = folder.open_run(args, COMMAND, spec.to_dict(),
                          f"train-{cue_label(spec.s4_combos[0])}")
    folder.announce(run)
    kept = run_train(run, spec)
    if is_main():
        for agent, (chunk, r) in enumerate(zip(kept["kept_chunk"],
                                               kept["validation_R"], strict=True)):
            print(f"agent {agent}: kept the snapshot after chunk {chunk}, "
                  f"validation R {r:.0f} J/kg", file=sys.stderr)
        print(f"done: fly them with 'glider-sweep evaluate {run.path} --out "
              "FILE.csv'", file=sys.stderr)
