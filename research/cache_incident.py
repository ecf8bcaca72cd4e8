"""Issue 34's cache incident: one S5 flight with JAX's persistent compilation
cache on returned R = 0 for every Gedeon flight. This loop tries to make it
happen again.

    python research/cache_incident.py [--loops 8] [--run docs/paper-run]
        [--json out.json]

Each loop makes a fresh cache folder and flies S5's Gedeon condition for every
agent of RUN in two fresh processes with the persistent cache on (minimum
compile time 0, every program cached): the first writes the cache, the second
reads it. A third process flies the same flights without a cache. Each flight
records R and whether it met a non-finite state (agents.acting); the loop
compares the three, flight by flight. Prints one line per loop and a count.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

CHILD = r"""
import json, sys
import jax
cache = sys.argv[2]
if cache != "none":
    jax.config.update("jax_compilation_cache_dir", cache)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
from pathlib import Path
from sweeps.recipe import flight_env, learner_config
from sweeps.stages import robust
from sweeps.storage.policies import load_policies
from sweeps.storage.schema import agents_folder
run = Path(sys.argv[1])
policy, table, spec = load_policies(agents_folder(run), learner_config)
condition = {c.name: c for c in robust.CONDITIONS}["gedeon"]
rows, _ = robust.fly_agents(policy, condition, table,
                            robust.condition_key(spec.seed, condition.name),
                            flight_env(spec))
print(json.dumps([[r["R"], bool(r["nonfinite"])] for r in rows]))
"""


def _fly(run: str, cache: str) -> list[list]:
    """The flights' [R, nonfinite] from a fresh process."""
    out = subprocess.run([sys.executable, "-c", CHILD, run, cache], check=True,
                         capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def _compare(a: list[list], b: list[list]) -> dict:
    """Flights that differ in R (more than 1e-3 J/kg), that are 0 in one only,
    and that met a non-finite state in either."""
    return {"differ": sum(abs(x[0] - y[0]) > 1e-3 for x, y in zip(a, b, strict=True)),
            "zero": sum((x[0] == 0.0) != (y[0] == 0.0)
                        for x, y in zip(a, b, strict=True)),
            "nonfinite": sum(x[1] or y[1] for x, y in zip(a, b, strict=True))}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--loops", type=int, default=8)
    p.add_argument("--run", default="docs/paper-run")
    p.add_argument("--json")
    args = p.parse_args()
    results = []
    for k in range(args.loops):
        with tempfile.TemporaryDirectory() as cache:
            writes = _fly(args.run, cache)
            reads = _fly(args.run, cache)
            entries = len(list(Path(cache).iterdir()))
        plain = _fly(args.run, "none")
        row = {"loop": k, "flights": len(plain), "cache_entries": entries,
               "write_vs_plain": _compare(writes, plain),
               "read_vs_plain": _compare(reads, plain)}
        results.append(row)
        print(json.dumps(row), flush=True)
    bad = sum(r[w]["zero"] + r[w]["nonfinite"] for r in results
              for w in ("write_vs_plain", "read_vs_plain"))
    print(f"{len(results)} loops, flights with a zero R or a non-finite state in "
          f"one process only: {bad}")
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
