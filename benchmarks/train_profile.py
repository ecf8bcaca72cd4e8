"""Where a training chunk's time goes, and the full study's chunk beside the paper
preset's, per agent-step, in this one process.

    python benchmarks/train_profile.py [--agents 21] [--steps 1000] [--repeats 5]
        [--preset full|real-air]

One vmapped group of --agents agents (the study trains groups of 21 per device,
sweeps.stages.train) on one XLA device. Each part is its own compiled function,
timed after a warm-up call; every figure is the median of --repeats calls:

- chunk: agents.make_train_chunks's run_chunk over --steps env steps, with the
  paper preset's TD3 settings (a critic update every step, 100k buffer) and the
  --preset's B1 (full: the paper's air; real-air: issue 35's run, its mixture of
  real air in the env), side by side (ratio);
- env step (auto-reset, the random start heading of a reset included), reset
  alone, acting (the actor's forward pass), buffer add, buffer sample (gather
  of a 256 batch), critic update, actor + target update: each scanned --steps
  times, costed per env step as the loop runs them (critic updates once per
  update_every steps, actor updates once per policy_delay of those);
- validation: the kept-snapshot flights after a chunk (8 headings x 100 s per
  agent, sweeps.stages.select) and a checkpoint of the group's state, amortised
  over a 5k-step chunk.

Prints a markdown table (microseconds per agent-step, share of the chunk).
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import tempfile
import time
from pathlib import Path

import jax
import jax.numpy as jnp

import agents
from agents.td3.replay import ReplayStep, replay_add, replay_gather
from agents.td3.update import Nets, actor_update, critic_update
from sweeps.recipe import td3_config, train_params, training_env
from sweeps.spec import FULL_PRESETS, PRESETS
from sweeps.stages import select

CHUNK = 5_000  # the study's chunk, for amortising validation and checkpoints


def median_seconds(fn, args, repeats: int) -> float:
    jax.block_until_ready(fn(*args))  # compile and warm up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def _setup(spec, n: int):
    """(config, env, batched params, batched initial train states)."""
    cfg = td3_config(spec)
    env = training_env(spec)
    agent = spec.agents()[-1]
    params = jax.tree.map(lambda x: jnp.stack([x] * n), train_params(spec, agent))
    keys = jax.random.split(jax.random.PRNGKey(0), n)
    init = jax.jit(jax.vmap(lambda k, p: agents.make_train_chunks(
        cfg, env, p, spec.log_interval)[0](k)))
    return cfg, env, params, init(keys, params)


def chunk_rate(spec, n: int, steps: int, repeats: int) -> tuple[float, object]:
    """Agent-steps/s of the training loop, and a state after it (warm-up done)."""
    spec = dataclasses.replace(spec, log_interval=steps)
    cfg, env, params, state = _setup(spec, n)
    run = jax.jit(jax.vmap(lambda s, p: agents.make_train_chunks(
        cfg, env, p, steps)[1](s)[0]))
    seconds = median_seconds(run, (state, params), repeats)
    return n * steps / seconds, (cfg, env, params, run(state, params))


def _scanned(body, steps: int):
    """jit(vmap(scan body steps times)) over (carry, params)."""
    def one(carry, p):
        return jax.lax.scan(lambda c, _: (body(c, p), None), carry, None,
                            length=steps)[0]
    return jax.jit(jax.vmap(one))


def part_seconds(cfg, env, params, state, steps: int, repeats: int) -> dict:
    """Seconds per agent-step of each part of the loop (vmapped, scanned)."""
    nets = Nets(cfg, 2)
    n = state.step.shape[0]
    batch_idx = jnp.zeros((n, cfg.batch_size), jnp.int32) + jnp.arange(
        cfg.batch_size)

    def env_step(s, p):
        key, sub = jax.random.split(s.key)
        obs, es, *_ = env.step(sub, s.env_state, jnp.zeros(2), p)
        return s.replace(key=key, env_state=es, obs=obs)

    def reset(s, p):
        key, sub = jax.random.split(s.key)
        obs, es = env.reset(sub, p)
        return s.replace(key=key, env_state=es, obs=obs)

    def act(s, p):
        a = nets.actor.apply(s.actor, s.scaling.obs(s.acting_obs))
        return s.replace(obs=s.obs + 1e-6 * a.sum())

    def add(s, p):
        b, no = s.buffer, jnp.zeros((), bool)
        c = None if b.critic_obs is None else b.critic_obs[0]
        return s.replace(buffer=replay_add(b, ReplayStep(
            s.obs, c, jnp.zeros(2), jnp.zeros(()), no, no, s.obs, c, s.obs, c)))

    def sample(s, p):
        got = replay_gather(s.buffer, (batch_idx[0] + s.step) % cfg.batch_size)
        return s.replace(obs=s.obs + 1e-9 * got.reward.sum())

    fixed = replay_gather(jax.tree.map(lambda x: x[0], state.buffer), batch_idx[0])

    def critic(s, p):
        return critic_update(cfg, nets, s, fixed, None,
                             jnp.zeros((cfg.batch_size, 2)))[0]

    def actor(s, p):
        cobs = fixed.critic_obs
        return actor_update(cfg, nets, s, fixed.obs, cobs)[0]

    per_step = {"env step (auto-reset)": (env_step, 1.0), "reset alone": (reset, None),
                "acting (actor forward)": (act, 1.0), "buffer add": (add, 1.0),
                "buffer sample (256)": (sample, 1.0 / cfg.update_every),
                "critic update": (critic, 1.0 / cfg.update_every),
                "actor + target update": (
                    actor, 1.0 / (cfg.update_every * cfg.policy_delay))}
    out = {}
    for name, (body, per) in per_step.items():
        sec = median_seconds(_scanned(body, steps), (state, params), repeats)
        out[name] = (sec / (n * steps), per)
    return out


def amortised_seconds(spec, state, n: int, repeats: int) -> dict:
    """Validation flights and a checkpoint after each chunk, per agent-step."""
    table = spec.agents()[-1:] * n
    validator = select.Validator(spec, table)
    policy = agents.policy_of(state)
    validator.returns(policy)  # compile first
    val = statistics.median(_time(lambda: validator.returns(policy))
                            for _ in range(max(1, repeats // 2)))
    with tempfile.TemporaryDirectory() as tmp:
        cfg = td3_config(spec)
        ckpt = statistics.median(_time(lambda k=k: agents.save_checkpoint(
            Path(tmp) / f"c{k}", state, cfg)) for k in range(max(1, repeats // 2)))
    return {"validation flights": val / (n * CHUNK),
            "checkpoint": ckpt / (n * CHUNK)}


def _time(fn) -> float:
    t0 = time.perf_counter()
    jax.block_until_ready(fn())
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--agents", type=int, default=21)
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--preset", choices=("full", "real-air"), default="full",
                    help="the B1 preset profiled (glider-sweep full --preset)")
    args = ap.parse_args()
    n, steps = args.agents, args.steps
    paper, full = PRESETS["paper"], FULL_PRESETS[args.preset]
    paper_rate, _ = chunk_rate(paper, n, steps, args.repeats)
    small = dataclasses.replace(paper, buffer_size=full.buffer_size)
    small_rate, _ = chunk_rate(small, n, steps, args.repeats)
    full_rate, (cfg, env, params, state) = chunk_rate(full, n, steps, args.repeats)
    print(f"{n} agents x {steps} steps on {jax.devices()[0]}, training loop "
          "agent-steps/s:\n"
          f"  paper preset (update every step, buffer 100k): {paper_rate:,.0f}\n"
          f"  the same, buffer {full.buffer_size:,}: {small_rate:,.0f} "
          f"(x{small_rate / paper_rate:.2f})\n"
          f"  {full.preset} (update every {full.update_every} s, buffer "
          f"{full.buffer_size:,}): "
          f"{full_rate:,.0f} (x{full_rate / paper_rate:.2f} the paper preset's)")
    parts = part_seconds(cfg, env, params, state, steps, args.repeats)
    chunk_us = 1e6 / full_rate
    rows = [(name, 1e6 * sec * per) for name, (sec, per) in parts.items()
            if per is not None]
    rows += [(k, 1e6 * v) for k, v in amortised_seconds(full, state, n,
                                                        args.repeats).items()]
    print(f"\n| part ({full.preset}'s settings) | us per agent-step | share of the "
          f"loop's {chunk_us:.0f} us |\n|---|---:|---:|")
    for name, us in rows:
        print(f"| {name} | {us:.1f} | {us / chunk_us:.2f} |")
    inside = sum(us for _, us in rows[:len(rows) - 2])
    print(f"| sum of the loop's parts (reset inside the env step) | {inside:.1f} | "
          f"{inside / chunk_us:.2f} |")
    print(f"\nreset alone, per reset: {1e6 * parts['reset alone'][0]:.1f} us "
          "(episodes last up to 100 steps)")


if __name__ == "__main__":
    main()
