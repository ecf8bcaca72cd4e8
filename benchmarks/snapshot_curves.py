"""Learning curves of a run's agents from their saved snapshots: how the budget
of a study (S4) or of ``glider-sweep train`` was chosen.

Every chunk's policies are saved under RUN_DIR/selection/ (sweeps.stages.select).
This flies each snapshot of each agent from the eight evaluation starts with its
own cues and prints, per chunk, the median / best / worst over the agents of each
cue set of the eight-start mean R (J/kg), both for the snapshot itself and for
the snapshot a run of that many chunks would keep (the best validation R so far:
what a shorter budget would have given, up to the warm-up, which scales with
total_steps). Usage:

    python benchmarks/snapshot_curves.py RUN_DIR [--csv OUT.csv]
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import jax
import numpy as np

from sweeps.recipe import flight_env, learner_config
from sweeps.spec import EVAL_STARTS, cue_label, eval_params
from sweeps.stages.fly import RolloutBatch, fly
from sweeps.stages.select import SELECTION
from sweeps.storage.policies import load_policies


def snapshot_returns(run: Path) -> tuple[np.ndarray, np.ndarray, list]:
    """(R (chunks, agents) eight-start means, validation R (chunks, agents),
    agent table)."""
    policy, table, spec = load_policies(run / "agents", learner_config)
    treedef = jax.tree.structure(policy)
    files = sorted((run / SELECTION).glob("chunk_*.npz"))
    batch = RolloutBatch()
    for a, agent in enumerate(table):
        for start in EVAL_STARTS:
            batch.add(a, eval_params(start, agent.cues))
    env = flight_env(spec)
    means, val = [], []
    for f in files:
        data = np.load(f)
        snap = jax.tree.unflatten(treedef, [data[f"leaf_{j}"]
                                            for j in range(treedef.num_leaves)])
        flown = fly(snap, batch, jax.random.PRNGKey(spec.seed), env=env, label=f.stem)
        means.append(flown["R"].reshape(len(table), -1).mean(axis=1))
        val.append(data["validation_R"])
    return np.stack(means), np.stack(val), table


def kept_so_far(val: np.ndarray) -> np.ndarray:
    """Index of the kept snapshot after each chunk (ties keep the later)."""
    out = []
    for k in range(val.shape[0]):
        head = val[: k + 1]
        out.append(k - np.argmax(head[::-1], axis=0))
    return np.stack(out)


def _cell(x: np.ndarray) -> str:
    return f"{np.median(x):,.0f} / {x.max():,.0f} / {x.min():,.0f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("run", type=Path)
    parser.add_argument("--csv", type=Path, default=None)
    args = parser.parse_args()
    means, val, table = snapshot_returns(args.run)
    kept = kept_so_far(val)
    chunk_steps = load_policies(args.run / "agents", learner_config)[2].chunk_steps
    labels = [cue_label(a.cues) for a in table]
    ix = np.arange(means.shape[1])
    print("| cues | steps | snapshot: median / best / worst | kept so far |")
    print("|---|---:|---|---|")
    for label in dict.fromkeys(labels):
        cols = np.array([lab == label for lab in labels])
        for k in range(means.shape[0]):
            kept_r = means[kept[k], ix][cols]
            print(f"| {label} | {(k + 1) * chunk_steps} | {_cell(means[k][cols])} | "
                  f"{_cell(kept_r)} |")
    if args.csv:
        with args.csv.open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["agent", "cues", "chunk", "R_mean8", "validation_R"])
            for k in range(means.shape[0]):
                for a in ix:
                    w.writerow([a, labels[a], k, means[k, a], val[k, a]])


if __name__ == "__main__":
    main()
