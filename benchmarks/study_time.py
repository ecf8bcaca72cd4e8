"""Where the study's time goes, and what the same updates would cost with sbx.

    python benchmarks/study_time.py RUN_DIR [--sbx-python /tmp/sbxvenv/bin/python]

Reads RUN_DIR/manifest.json (written by ``glider-sweep paper``): the seconds of
each stage (train, of which the first chunk includes compilation; evaluate;
figures; report). The peer: sbx's TD3 doing the same number of critic updates at
the same network and batch size, as two processes on the two cores, extrapolated
from a measured sbx run (its learn() rate on gymnasium's Pendulum-v1, whose env
step is far cheaper than our 6-DOF glider's, so the peer is flattered) in this
same script; printed as a ratio.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def _sbx_learn_rate(python: str, hidden: list[int], batch: int) -> float | None:
    """sbx TD3 learn() steps/s (one process), via benchmarks/td3_throughput.py."""
    if not Path(python).exists():
        return None
    cmd = [python, str(HERE / "td3_throughput.py"), "--sbx-only", "--hidden",
           *map(str, hidden), "--batch", str(batch), "--repeats", "3"]
    out = subprocess.run(cmd, capture_output=True, text=True)
    if out.returncode != 0:
        print("sbx run failed:", out.stderr[-500:], file=sys.stderr)
        return None
    return float(json.loads(out.stdout.strip().splitlines()[-1])
                 ["learn_steps_per_s"])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--sbx-python", default="/tmp/sbxvenv/bin/python")
    args = ap.parse_args()
    manifest = json.loads((args.run / "manifest.json").read_text())
    spec, secs = manifest["spec"], manifest["stage_seconds"]
    total = sum(v for k, v in secs.items() if k != "train_first_chunk_incl_compile")
    print(f"preset {spec['preset']}: {total:.0f} s end to end")
    for k, v in secs.items():
        print(f"  {k:34s} {v:8.1f} s")
    n_agents = spec["s0_seeds"] + len(spec["s4_combos"]) * len(
        spec["s4_train_starts"]) * spec["s4_seeds"]
    meta = json.loads((args.run / "agents" / "agents.json").read_text())["config"]
    warmup = meta["learning_starts"] or min(max(spec["total_steps"] // 20, 1000),
                                            5000, spec["total_steps"] // 4)
    updates = n_agents * (spec["total_steps"] - warmup)
    rate = _sbx_learn_rate(args.sbx_python, list(spec["hidden"]),
                           meta["batch_size"])
    if rate is None:
        print("sbx not available: no ratio")
        return
    sbx_seconds = n_agents * spec["total_steps"] / (2 * rate)
    print(f"{n_agents} agents x {spec['total_steps']} steps ({updates} critic "
          f"updates); sbx learn() {rate:.0f} steps/s per process -> "
          f"{sbx_seconds:.0f} s on two processes; ours train {secs['train']:.0f} s; "
          f"ratio sbx/ours {sbx_seconds / secs['train']:.2f}")


if __name__ == "__main__":
    main()
