"""B1's training time and memory from its first chunks, before running it all.

    python benchmarks/b1_estimate.py [--chunk-steps 1000] [--learners study,old]

Builds B1's trainer (sweeps.stages.train.BatchTrainer over the 819 agents of
glider-sweep full) for each learner, each in a process of its own:

- ``old``: docs/full-run's learner (FULL_PRESETS["full"]: memoryless actors);
- ``study``: the study's learner (the paper preset's privileged critic and two
  past frames, StudySpec.memory_frames 2), at B1's steps and update interval.

Each runs init and two chunks of --chunk-steps steps (the first includes the
compilation), and prints the seconds, the training time extrapolated to B1's
30,000 steps from the second chunk (compilation apart), and the process's peak
resident memory (the replay is allocated for the whole run at init). The ratio
of the two learners' per-step times is measured in the same script.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import resource
import subprocess
import sys
import time

LEARNERS = ("study", "old")


def _spec(learner: str, chunk_steps: int, s4_seeds: int):
    from sweeps.spec import FULL_PRESETS

    spec = dataclasses.replace(FULL_PRESETS["full"], chunk_steps=chunk_steps,
                               s4_seeds=s4_seeds)
    if learner == "study":
        spec = dataclasses.replace(spec, memory_frames=2, validation_headings=16)
    return spec


def measure(learner: str, chunk_steps: int, s4_seeds: int) -> dict:
    """One learner's init and two chunks in this process."""
    import jax

    from sweeps.stages.train import BatchTrainer

    spec = _spec(learner, chunk_steps, s4_seeds)
    trainer = BatchTrainer(spec)
    t0 = time.perf_counter()
    state = jax.block_until_ready(trainer.init())
    t1 = time.perf_counter()
    state, _ = trainer.chunk(state)
    jax.block_until_ready(state)
    t2 = time.perf_counter()
    state, _ = trainer.chunk(state)
    jax.block_until_ready(state)
    t3 = time.perf_counter()
    chunks = spec.total_steps // chunk_steps
    return {"learner": learner, "agents": len(trainer.table),
            "init_s": t1 - t0, "first_chunk_s": t2 - t1, "chunk_s": t3 - t2,
            "train_estimate_s": (t2 - t1) + (chunks - 1) * (t3 - t2),
            "peak_rss_gib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
            / 2**20}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--chunk-steps", type=int, default=1000,
                    help="a multiple of the preset's log_interval (1000)")
    ap.add_argument("--learners", default=",".join(LEARNERS))
    ap.add_argument("--s4-seeds", type=int, default=3,
                    help="seeds per set and start (3: B1's 819 agents)")
    ap.add_argument("--one", choices=LEARNERS, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.one:
        print(json.dumps(measure(args.one, args.chunk_steps, args.s4_seeds)))
        return
    rows = {}
    for learner in args.learners.split(","):
        out = subprocess.run([sys.executable, __file__, "--one", learner,
                              "--chunk-steps", str(args.chunk_steps),
                              "--s4-seeds", str(args.s4_seeds)],
                             capture_output=True, text=True, check=True)
        rows[learner] = json.loads(out.stdout.strip().splitlines()[-1])
        r = rows[learner]
        print(f"{learner:5s}: {r['agents']} agents, init {r['init_s']:.0f} s, "
              f"first chunk (compiles) {r['first_chunk_s']:.0f} s, next "
              f"{r['chunk_s']:.0f} s per {args.chunk_steps} steps; train "
              f"estimate {r['train_estimate_s'] / 3600:.2f} h; peak RSS "
              f"{r['peak_rss_gib']:.2f} GiB", flush=True)
    if len(rows) == 2:
        print(f"per-step time, study / old: "
              f"{rows['study']['chunk_s'] / rows['old']['chunk_s']:.2f}")


if __name__ == "__main__":
    main()
