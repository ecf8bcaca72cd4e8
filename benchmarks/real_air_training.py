"""What reading the air once per RK4 step buys real-air training, in one process.

    python benchmarks/real_air_training.py [--agents 8] [--steps 500] [--rounds 3]

One vmapped group of --agents all-cue agents trains --steps env steps (a chunk of
agents.make_train_chunks, the study's TD3: sweeps.recipe.td3_config) in three
settings: the paper preset in the paper's air (the peer), and the real-air preset
in real air (sweeps.recipe.training_env: the mixture with its 32 gust modes) with
the air read at every RK4 stage and once per RK4 step (StudySpec.sampled_air, the
preset's). The three are timed in turn, --rounds times, after a warm-up, so that a
busy machine's load falls on all of them alike; the table gives each one's median
agent-steps per second and its time against the paper's air and against
every-stage reads.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time

import jax
import jax.numpy as jnp

import agents
from sweeps.recipe import td3_config, train_params, training_env
from sweeps.spec import preset


def _chunk(spec, n: int, steps: int):
    """(jitted chunk over the group, its initial state and params)."""
    spec = dataclasses.replace(spec, log_interval=steps)
    cfg, env = td3_config(spec), training_env(spec)
    agent = next(a for a in spec.agents() if a.group == "S0")
    params = jax.tree.map(lambda x: jnp.stack([x] * n), train_params(spec, agent))
    keys = jax.random.split(jax.random.PRNGKey(0), n)
    init = jax.jit(jax.vmap(lambda k, p: agents.make_train_chunks(
        cfg, env, p, steps)[0](k)))
    run = jax.jit(jax.vmap(lambda s, p: agents.make_train_chunks(
        cfg, env, p, steps)[1](s)[0]))
    state = init(keys, params)
    jax.block_until_ready(run(state, params))  # compile and warm up
    return run, state, params


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--agents", type=int, default=8)
    ap.add_argument("--steps", type=int, default=500)
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args(argv)
    real = preset("real-air")
    cases = {"paper preset, paper's air (peer)": preset("paper"),
             "real-air preset, every-stage reads": dataclasses.replace(
                 real, sampled_air=False),
             "real-air preset, once per RK4 step": real}
    built = {name: _chunk(spec, args.agents, args.steps)
             for name, spec in cases.items()}
    times: dict[str, list[float]] = {name: [] for name in cases}
    for _ in range(args.rounds):
        for name, (run, state, params) in built.items():
            t0 = time.perf_counter()
            jax.block_until_ready(run(state, params))
            times[name].append(time.perf_counter() - t0)
    med = {name: statistics.median(t) for name, t in times.items()}
    paper, stage = med[next(iter(cases))], med["real-air preset, every-stage reads"]
    print(f"jax {jax.__version__}, {jax.devices()[0].platform}; {args.agents} agents"
          f" x {args.steps} steps, median of {args.rounds}\n")
    print("| training chunk | agent-steps/s | vs the paper's air | vs every stage |")
    print("|---|---:|---:|---:|")
    for name, t in med.items():
        print(f"| {name} | {args.agents * args.steps / t:,.0f} | "
              f"{t / paper:.2f}x the time | {t / stage:.2f}x the time |")


if __name__ == "__main__":
    main()
