"""glider-sweep evaluate: fly saved agents from chosen starts in a chosen updraft."""

from __future__ import annotations

import argparse

import jax
import numpy as np

from glider_jax import CUE_NAMES, GaussianUpdraft
from sweeps import airs
from sweeps.airs import Air
from sweeps.distributed import is_main
from sweeps.errors import UsageError
from sweeps.recipe import flight_env, learner_config
from sweeps.spec import EVAL_STARTS, cue_label, eval_params
from sweeps.stages import robust
from sweeps.stages.fly import (
    RolloutBatch,
    flight_labels,
    fly,
    refuse_nonfinite,
    rows,
)
from sweeps.storage.policies import load_policies
from sweeps.storage.results import write_csv
from sweeps.storage.schema import agents_folder

UPDRAFT_FIELDS = ("w0", "x_c", "y_c", "spread")


def parse_starts(text: str) -> tuple[tuple[float, float], ...]:
    """'eight' or 'x,y;x,y' (m) -> start positions."""
    if text == "eight":
        return EVAL_STARTS
    try:
        starts = tuple(tuple(float(v) for v in item.split(","))
                       for item in text.split(";") if item.strip())
    except ValueError:
        starts = ()
    if not starts or any(len(s) != 2 for s in starts):
        raise UsageError(f"--starts {text!r} is not understood; allowed: 'eight' or "
                         "'x,y;x,y;...' in metres")
    return starts


def parse_updraft(text: str | None) -> GaussianUpdraft:
    """'w0=8,x_c=0,...' -> a validated GaussianUpdraft (None: the paper's)."""
    values = {}
    for item in filter(None, (text or "").split(",")):
        name, _, value = item.partition("=")
        if name.strip() not in UPDRAFT_FIELDS:
            raise UsageError(f"--updraft field {name.strip()!r} is unknown; allowed: "
                             f"{', '.join(UPDRAFT_FIELDS)}")
        try:
            values[name.strip()] = float(value)
        except ValueError as err:
            raise UsageError(f"--updraft {name}={value!r} is not a number") from err
    try:
        return GaussianUpdraft(**values).validate()
    except ValueError as err:
        raise UsageError(str(err)) from err


def parse_air(text: str | None, updraft: str | None) -> Air | None:
    """An air's name (sweeps.airs: S5's conditions and the training airs) ->
    its entry (None: fly --updraft)."""
    if text is None:
        return None
    entry = airs.air(text, field="--air")
    if updraft is not None:
        raise UsageError(f"--air {text} and --updraft {updraft!r} both name the air;"
                         " allowed: one of them")
    return entry


def parse_cues(text: str) -> tuple[str, ...] | None:
    """'own' -> None (each agent's own cues), else validated cue names."""
    if text == "own":
        return None
    names = tuple(n.strip() for n in text.split("+") if n.strip())
    for name in names:
        if name not in CUE_NAMES:
            raise UsageError(f"--cues: cue {name!r} is unknown; allowed: 'own' or "
                             f"names joined by '+' from {', '.join(CUE_NAMES)}")
    return names


def cmd_evaluate(args: argparse.Namespace) -> None:
    """Fly each saved agent from the starts in the updraft (or in an S5 air
    condition, its random air drawn per start as S5 draws it); write one CSV."""
    starts = parse_starts(args.starts)
    condition = parse_air(args.air, args.updraft)
    updraft = parse_updraft(args.updraft)
    cues = parse_cues(args.cues)
    if args.out.exists():
        raise UsageError(f"output {args.out} already exists; choose a new --out")
    if not args.out.parent.is_dir():
        raise UsageError(f"--out {args.out}: folder {args.out.parent} does not "
                         "exist; allowed: a new file in an existing folder")
    policy, table, spec = load_policies(agents_folder(args.checkpoint), learner_config)
    batch = RolloutBatch()
    key = None if condition is None else robust.condition_key(0, condition.name)
    for a, agent in enumerate(table):
        for s, start in enumerate(starts):
            live = agent.cues if cues is None else cues
            p = (eval_params(start, live).replace(updraft=updraft) if key is None
                 else robust.condition_params(condition, s, live, key, start))
            batch.add(a, p, **flight_labels(args.air or "evaluate",
                                            cue_label(live, explicit=True), s, start))
    flown = fly(policy, batch, jax.random.PRNGKey(spec.seed), env=flight_env(spec))
    flights = rows(batch, flown, table)
    write_csv(args.out, flights)  # process 0 writes
    if is_main():
        print(f"wrote {len(batch)} rollouts to {args.out}")
        for line in summary_lines(flown["R"].reshape(len(table), len(starts)),
                                  table, cues):
            print(line)
        refuse_nonfinite(flights, args.allow_nonfinite, str(args.out))


def summary_lines(returns: np.ndarray, table, cues) -> list[str]:
    """Per cue set: the median, best and worst over its agents of each agent's
    mean R over the starts flown (J/kg); returns (agents, starts)."""
    means = returns.mean(axis=1)
    labels = [cue_label(a.cues if cues is None else cues) for a in table]
    out = []
    for label in dict.fromkeys(labels):
        m = means[[lab == label for lab in labels]]
        out.append(f"{label}: {len(m)} agent(s), mean R over {returns.shape[1]} "
                   f"starts: median {np.median(m):,.0f}, best {m.max():,.0f}, worst "
                   f"{m.min():,.0f} J/kg")
    return out
