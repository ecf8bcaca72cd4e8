"""TD3 throughput: aggregate agent-updates/s vs agent count, matmul rate, sbx.

Usage (from the repo root):
    python benchmarks/td3_throughput.py [--agents 1 8 64 256] [--repeats 5]
        [--devices 2] [--sbx-python /tmp/sbxvenv/bin/python]

One agent-update = one env step + one critic update (+ an actor and target update
every policy_delay steps), the full training loop on the pendulum test env (cheap,
so TD3 dominates). The update-only figure times the same updates on the filled
buffer without env steps or buffer adds (what sbx's train() is timed on; sbx's
learn() includes its env steps). Agents are vmapped and sharded over the CPU
devices (XLA host platform split into --devices devices). The float32 matmul rate
is measured here with batched matmuls of the nets' shapes; the fraction printed is
the analytic matmul FLOP/s of the TD3 loop over that rate. If sbx (pip name sbx-rl, a
benchmark-only peer in its own venv) is importable by --sbx-python, sbx TD3's
rate on gymnasium Pendulum-v1 with the same net and batch is measured in that
interpreter and the ratio printed. Every figure is the median of --repeats runs.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path


def _args() -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--agents", type=int, nargs="+", default=[1, 8, 64, 256])
    p.add_argument("--hidden", type=int, nargs="+", action="append",
                   help="net widths, repeatable (default: 64 64 and 256 256)")
    p.add_argument("--batch", type=int, default=256)
    p.add_argument("--chunk", type=int, default=500,
                   help="most env steps per timing (fewer for big nets/batches)")
    p.add_argument("--target-flop", type=float, default=1e11,
                   help="matmul FLOP per timed chunk (sets the chunk length)")
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--devices", type=int, default=2)
    p.add_argument("--sbx-python", default="/tmp/sbxvenv/bin/python")
    p.add_argument("--sbx-steps", type=int, default=3000)
    p.add_argument("--sbx-only", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--matmul-dtype", default="float32",
                   choices=["float32", "bfloat16"], help="TD3Config.matmul_dtype")
    p.add_argument("--no-update-only", action="store_true",
                   help="skip the update-only timing (no env step)")
    p.add_argument("--json", help="also write the results to this file")
    return p.parse_args()


def matmul_flops_per_update(obs: int, act: int, hidden: list[int], batch: int,
                            delay: int) -> float:
    """Analytic matmul FLOPs of one agent-update (dense layers only)."""
    def layers(n_in, n_out):
        dims = [n_in, *hidden, n_out]
        return [2.0 * a * b for a, b in zip(dims[:-1], dims[1:], strict=True)]

    a, c = layers(obs, act), layers(obs + act, 1)
    fwd = lambda ls, rows: rows * sum(ls)  # noqa: E731
    bwd_w = fwd
    bwd_x = lambda ls, rows, first: rows * sum(ls if first else ls[1:])  # noqa: E731
    critic = (fwd(a, batch) + 2 * fwd(c, batch)                      # target
              + 2 * (fwd(c, batch) + bwd_w(c, batch) + bwd_x(c, batch, False)))
    actor = (fwd(a, batch) + bwd_w(a, batch) + bwd_x(a, batch, False)
             + fwd(c, batch) + bwd_x(c, batch, True))
    return critic + actor / delay + fwd(a, 1)


def sbx_rate(hidden: list[int], batch: int, steps: int, repeats: int) -> dict:
    """sbx TD3 on Pendulum-v1: learn() steps/s and pure train() updates/s."""
    import gymnasium as gym
    import numpy as np
    from sbx import TD3

    kw = dict(policy_kwargs={"net_arch": list(hidden)}, batch_size=batch,
              learning_starts=batch, train_freq=1, gradient_steps=1, verbose=0,
              seed=0, buffer_size=100_000)
    model = TD3("MlpPolicy", gym.make("Pendulum-v1"), **kw)
    model.learn(total_timesteps=2 * batch)  # compile
    learn, train = [], []
    for _ in range(repeats):
        t = time.perf_counter()
        model.learn(total_timesteps=steps, reset_num_timesteps=False)
        learn.append(steps / (time.perf_counter() - t))
        model.train(gradient_steps=steps, batch_size=batch)  # compile size
        t = time.perf_counter()
        model.train(gradient_steps=steps, batch_size=batch)
        np.asarray(model.policy.actor_state.params["params"]["Dense_0"]["kernel"])
        train.append(steps / (time.perf_counter() - t))
    return {"learn_steps_per_s": statistics.median(learn),
            "train_updates_per_s": statistics.median(train)}


def _bench_td3(n: int, hidden: list[int], args, env, params, mesh,
               flops: float) -> dict:
    """Median agent-updates/s of the vmapped, sharded training chunk.

    learning_starts = 0, so every step of every timed chunk does its updates.
    """
    import jax
    from jax.sharding import NamedSharding, PartitionSpec

    import agents

    steps = int(min(args.chunk, max(20, args.target_flop / (n * flops)))) // 2 * 2
    cfg = agents.TD3Config(total_steps=(args.repeats + 1) * steps,
                           learning_starts=0, batch_size=args.batch,
                           actor_hidden=tuple(hidden), critic_hidden=tuple(hidden),
                           log_interval=steps, matmul_dtype=args.matmul_dtype)
    init, run_chunk, _ = agents.make_train_chunks(cfg, env, params, steps)
    ndev = len(mesh.devices)
    spec = PartitionSpec("agents") if n % ndev == 0 else PartitionSpec()
    shard = NamedSharding(mesh, spec)
    keys = jax.device_put(jax.random.split(jax.random.PRNGKey(0), n), shard)
    state = jax.jit(jax.vmap(init), out_shardings=shard)(keys)
    chunk = jax.jit(jax.vmap(run_chunk), out_shardings=(shard, shard),
                    donate_argnums=0)
    t = time.perf_counter()
    state, _ = jax.block_until_ready(chunk(state))  # compile + warm-up chunk
    compile_s = time.perf_counter() - t
    times = []
    for _ in range(args.repeats):
        t = time.perf_counter()
        state, m = jax.block_until_ready(chunk(state))
        times.append(time.perf_counter() - t)
    assert float(m["critic_updates"].min()) == steps
    med = statistics.median(times)
    out = {"agents": n, "updates_per_s": n * steps / med, "chunk_steps": steps,
           "chunk_s": med, "first_chunk_s": compile_s, "sharded": n % ndev == 0}
    if not args.no_update_only:
        upd = jax.jit(jax.vmap(_updates_only(cfg, env, params, steps)),
                      out_shardings=shard, donate_argnums=0)
        state = jax.block_until_ready(upd(state))
        times = []
        for _ in range(args.repeats):
            t = time.perf_counter()
            state = jax.block_until_ready(upd(state))
            times.append(time.perf_counter() - t)
        out["update_only_per_s"] = n * steps / statistics.median(times)
    return out


def _updates_only(cfg, env, params, steps: int):
    """steps (critic update + actor update every policy_delay) on the filled
    buffer, without env steps or buffer adds: what sbx's train() times."""
    import jax

    from agents.td3.replay import replay_gather
    from agents.td3.update import Nets, actor_update, critic_update

    nets = Nets(cfg, env.action_space(params).shape[0])
    pd, batch = cfg.policy_delay, cfg.batch_size

    def iteration(state, _):
        key, k_idx, k_tgt = jax.random.split(state.key, 3)
        idx = jax.random.randint(k_idx, (pd, batch), 0, state.buffer.size)
        noise = jax.random.normal(
            k_tgt, (pd, batch, state.buffer.action.shape[-1]))
        state = state.replace(key=key)
        for j in range(pd):
            b = replay_gather(state.buffer, idx[j])
            state, _ = critic_update(cfg, nets, state, b, None, noise[j])
        state, _ = actor_update(cfg, nets, state, b.obs)
        return state, None

    def run(state):
        return jax.lax.scan(iteration, state, None, length=steps // pd)[0]

    return run


def _matmul_rate(hidden: list[int], batch: int, mesh, repeats: int) -> float:
    """Median float32 FLOP/s of batched (rows x h) @ (h x h) matmuls, sharded."""
    import jax
    import jax.numpy as jnp
    from jax.sharding import NamedSharding, PartitionSpec

    h, groups, chain = hidden[0], 512, 8
    shard = NamedSharding(mesh, PartitionSpec("agents"))
    k1, k2 = jax.random.split(jax.random.PRNGKey(0))
    x = jax.device_put(jax.random.normal(k1, (groups, batch, h)), shard)
    w = jax.device_put(jax.random.normal(k2, (groups, h, h)) / h**0.5, shard)

    @jax.jit
    def f(x, w):
        for _ in range(chain):
            x = jnp.einsum("gbi,gij->gbj", x, w)
        return x

    jax.block_until_ready(f(x, w))
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        jax.block_until_ready(f(x, w))
        times.append(time.perf_counter() - t)
    return chain * 2.0 * groups * batch * h * h / statistics.median(times)


def run_all(args: argparse.Namespace, hiddens: list[list[int]]) -> dict:
    """TD3 rates for every net and agent count, with the matmul-rate fraction."""
    import jax
    import numpy as np

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    from pendulum_env import PendulumEnv

    env = PendulumEnv()
    params = env.default_params
    mesh = jax.sharding.Mesh(np.array(jax.devices()), ("agents",))
    print(f"devices: {jax.devices()}", flush=True)
    results = {}
    for h in hiddens:
        key = "x".join(map(str, h))
        rate = _matmul_rate(h, args.batch, mesh, args.repeats)
        flops = matmul_flops_per_update(3, 1, h, args.batch, 2)
        print(f"[{key}] matmul rate {rate / 1e9:.1f} GFLOP/s; "
              f"{flops / 1e6:.2f} MFLOP per agent-update", flush=True)
        rows = {}
        for n in args.agents:
            r = _bench_td3(n, h, args, env, params, mesh, flops)
            r["matmul_fraction"] = r["updates_per_s"] * flops / rate
            rows[str(n)] = r
            if "update_only_per_s" in r:
                r["update_only_matmul_fraction"] = (
                    r["update_only_per_s"] * flops / rate)
            upd = (f"; update-only {r['update_only_per_s']:.0f}/s "
                   f"({r['update_only_matmul_fraction']:.1%})"
                   if "update_only_per_s" in r else "")
            print(f"[{key}] {n:4d} agents: {r['updates_per_s']:9.0f} agent-updates/s"
                  f" full loop ({r['matmul_fraction']:.1%} of matmul rate{upd}; "
                  f"first chunk {r['first_chunk_s']:.1f} s)", flush=True)
        results[key] = {"matmul_flops_per_s": rate, "flops_per_update": flops,
                        "td3": rows}
    return results


def main() -> None:
    args = _args()
    hiddens = args.hidden or [[64, 64], [256, 256]]
    if args.sbx_only:
        print(json.dumps(sbx_rate(hiddens[0], args.batch, args.sbx_steps,
                                  args.repeats)))
        return
    flag = f"--xla_force_host_platform_device_count={args.devices}"
    os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " " + flag).strip()
    results = run_all(args, hiddens)
    for h in hiddens:
        key = "x".join(map(str, h))
        sbx = _sbx_subprocess(args, h)
        if sbx:
            results[key]["sbx"] = sbx
            best = max(r["updates_per_s"] for r in results[key]["td3"].values()
                       if r["agents"] == 1)
            results[key]["ratio_1agent_vs_sbx_train"] = best / sbx[
                "train_updates_per_s"]
            top = max(r["updates_per_s"] for r in results[key]["td3"].values())
            results[key]["ratio_best_vs_sbx_train"] = top / sbx["train_updates_per_s"]
            print(f"[{key}] sbx TD3: learn {sbx['learn_steps_per_s']:.0f} steps/s, "
                  f"train {sbx['train_updates_per_s']:.0f} updates/s; ours/sbx: "
                  f"1 agent {results[key]['ratio_1agent_vs_sbx_train']:.2f}x, best "
                  f"{results[key]['ratio_best_vs_sbx_train']:.1f}x", flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1))


def _sbx_subprocess(args: argparse.Namespace, hidden: list[int]) -> dict | None:
    if not Path(args.sbx_python).exists():
        print("sbx: no interpreter at", args.sbx_python, "(skipped)")
        return None
    cmd = [args.sbx_python, __file__, "--sbx-only", "--hidden", *map(str, hidden),
           "--batch", str(args.batch), "--sbx-steps", str(args.sbx_steps),
           "--repeats", str(args.repeats)]
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    out = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if out.returncode:
        print("sbx: not importable or failed (skipped):", out.stderr[-300:])
        return None
    return json.loads(out.stdout.strip().splitlines()[-1])


if __name__ == "__main__":
    main()
