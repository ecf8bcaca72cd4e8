"""Peak resident memory of B1's training, phase by phase: the study's batch
trainer (sweeps/stages/train.py: its agents' groups trained in a loop that
writes each group back into the donated state) against the layout it replaced
(``jax.lax.map(..., batch_size=group)``, which stacks every group's new state
beside the old), each in a fresh process on every CPU core.

    python benchmarks/train_memory.py [--seeds 1] [--chunk-steps 1000]

The spec is B1's (FULL_PRESETS["full"]) with ``--seeds`` seeds per cue set and
start (1: 273 agents; 3: B1's 819) and chunks of 1,000 steps (its log
interval): what a chunk holds does not depend on its length, only on the
batch's state (the replay sized for B1's 30,000 steps). Each phase resets the
kernel's high-water mark (/proc/self/clear_refs) and reads VmHWM after it:
init, the first chunk (compiling), the second, validating and saving its
snapshot (what the study's train stage does after a chunk it can keep), saving
a checkpoint, restoring it; and the compiled chunk's own temporary buffers per
device (XLA's memory analysis); each phase's seconds too (one run of each: the
chunk's time, not a median). Linux only.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

LAYOUTS = ("in-place", "lax.map")
PHASES = ("init", "chunk 1", "chunk 2", "validate", "save", "restore")


def _proc_gib(field: str) -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1]) / 2**20
    raise RuntimeError(f"/proc/self/status has no {field}")


def _reset_peak() -> None:
    Path("/proc/self/clear_refs").write_text("5")


def _lax_map_trainer(base):
    """The study's trainer with the replaced layout: lax.map over groups."""
    import jax

    from sweeps.distributed import AGENT_AXIS
    from sweeps.stages.train import group_size

    class LaxMapTrainer(base):
        def _per_device(self, chunk_one, n_agents: int):
            group = group_size(n_agents // self.mesh.size)

            def local_chunk(state, params):
                return jax.lax.map(lambda sp: chunk_one(*sp), (state, params),
                                   batch_size=group)

            spec = jax.sharding.PartitionSpec(AGENT_AXIS)
            return jax.shard_map(local_chunk, mesh=self.mesh,
                                 in_specs=(spec, spec), out_specs=spec,
                                 check_vma=False)

    return LaxMapTrainer


def child(layout: str, seeds: int, chunk_steps: int) -> dict:
    """One layout's phases in this process: GiB per phase (VmHWM)."""
    from sweeps.distributed import use_all_cpu_cores

    use_all_cpu_cores()
    import jax

    from sweeps.spec import FULL_PRESETS
    from sweeps.stages import select
    from sweeps.stages.train import BatchTrainer
    from sweeps.storage import checkpoints

    spec = dataclasses.replace(FULL_PRESETS["full"], s4_seeds=seeds,
                               chunk_steps=chunk_steps)
    trainer = (BatchTrainer if layout == "in-place"
               else _lax_map_trainer(BatchTrainer))(spec)
    peaks = {"baseline": _proc_gib("VmRSS")}
    ready = jax.block_until_ready

    @contextlib.contextmanager
    def phase(name):
        before, t0 = _proc_gib("VmRSS"), time.perf_counter()
        _reset_peak()
        yield
        peaks[name], peaks[name + " from"] = _proc_gib("VmHWM"), before
        peaks[name + " s"] = time.perf_counter() - t0

    with phase("init"):
        state = ready(trainer.init())
    peaks["state"] = sum(x.nbytes for x in jax.tree.leaves(state)) / 2**30
    for k in (1, 2):
        with phase(f"chunk {k}"):
            state = ready(trainer.chunk(state)[0])
    stats = trainer._chunk.lower(state, trainer.params).compile().memory_analysis()
    peaks["xla temp"] = stats.temp_size_in_bytes / 2**30
    peaks["xla unaliased out"] = (stats.output_size_in_bytes
                                  - stats.alias_size_in_bytes) / 2**30
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        with phase("validate"):  # the study's snapshot after a chunk
            select.save_snapshot(folder, 2, state,
                                 select.Validator(spec, trainer.table))
        with phase("save"):
            checkpoints.save_chunk(folder, 2, state, trainer.config)
        del state
        with phase("restore"):
            ready(trainer.restore(checkpoints.chunk_path(folder, 2)))
    return {"agents": trainer.n_batch, **peaks}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=1)
    ap.add_argument("--chunk-steps", type=int, default=1000)
    ap.add_argument("--child", choices=LAYOUTS, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if 30_000 % args.chunk_steps or args.chunk_steps % 1000:
        ap.error(f"--chunk-steps = {args.chunk_steps}; allowed: a multiple of "
                 "the log interval, 1,000, that divides B1's 30,000 steps")
    if args.child:
        print(json.dumps(child(args.child, args.seeds, args.chunk_steps)))
        return
    runs = {}
    for layout in LAYOUTS:
        cmd = [sys.executable, __file__, "--child", layout, "--seeds",
               str(args.seeds), "--chunk-steps", str(args.chunk_steps)]
        out = subprocess.run(cmd, capture_output=True, text=True)
        if out.returncode != 0:
            sys.exit(f"{layout} failed (exit {out.returncode}):\n"
                     f"{out.stderr[-2000:]}")
        runs[layout] = json.loads(out.stdout.strip().splitlines()[-1])
    new, old = (runs[k] for k in LAYOUTS)
    print(f"B1's spec, {new['agents']} agents; state {new['state']:.2f} GiB "
          f"(process {new['baseline']:.2f} GiB before init)")
    print("peak GiB of each phase (resident before it, which the allocator may "
          "keep from an earlier phase, in brackets)")
    print(f"{'phase':10s} {'in-place':>16s} {'lax.map':>16s} {'ratio':>6s} "
          f"{'s in-place':>10s} {'s lax.map':>10s} {'ratio':>6s}")
    for p in PHASES:
        cells = [f"{r[p]:6.2f} ({r[p + ' from']:5.2f})" for r in (new, old)]
        secs = new[p + " s"], old[p + " s"]
        print(f"{p:10s} {cells[0]:>16s} {cells[1]:>16s} {new[p] / old[p]:6.2f} "
              f"{secs[0]:10.1f} {secs[1]:10.1f} {secs[0] / secs[1]:6.2f}")
    for k in ("xla temp", "xla unaliased out"):
        print(f"chunk's compiled {k} per device: {new[k]:.2f} GiB in place, "
              f"{old[k]:.2f} GiB by lax.map")


if __name__ == "__main__":
    main()
