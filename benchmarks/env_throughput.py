"""Throughput of the vectorised SoaringEnv.step against a plain NumPy loop.

Simulated glider-seconds per wall-clock second for batches of gliders: the jitted
``vmap(SoaringEnv.step)`` (auto-reset, random actions in [-1, 1]^2 drawn inside
the loop) stepped under ``lax.scan`` for ``--steps`` agent steps of 1 s, with the
batch sharded over one XLA CPU device per core (glider_jax.sharding). The peer is
benchmarks/numpy_glider.py: the same equations, one glider at a time in Python
and NumPy, timed in the same process. Before timing, the script checks that the
JAX step and the NumPy step agree on one glider, and that the sharded rollout
equals the single-device one.

    python benchmarks/env_throughput.py                  # the full table
    python benchmarks/env_throughput.py --batches 4096 --repeats 5

Timings on a shared machine are noisy: each figure is the median of --repeats
runs, and the table also shows the process CPU time per wall second (about the
number of cores busy), so that contention from other work is visible.
"""

from __future__ import annotations

import argparse
import os
import sys
import time


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--batches", type=int, nargs="+",
                    default=[1, 64, 1024, 4096, 8192])
    ap.add_argument("--steps", type=int, default=100,
                    help="agent steps (1 s each) per timed rollout")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--devices", type=int, default=None,
                    help="XLA CPU devices (default: one per available core)")
    ap.add_argument("--numpy-gliders", type=int, default=2)
    ap.add_argument("--numpy-steps", type=int, default=5,
                    help="agent steps per glider in each NumPy timing")
    ap.add_argument("--xla-flags", default="",
                    help="extra XLA_FLAGS, e.g. --xla_cpu_multi_thread_eigen=false")
    ap.add_argument("--params-const", action="store_true",
                    help="close over EnvParams as constants instead of passing them")
    ap.add_argument("--physics-step", type=float, default=None,
                    help="EnvParams.physics_step_s (for information only; the "
                         "default 0.02 s is set by accuracy)")
    ap.add_argument("--skip-checks", action="store_true")
    return ap.parse_args(argv)


ARGS = parse_args()
# One XLA CPU device per core; XLA_FLAGS must be set before JAX starts its backend.
_cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (
    os.cpu_count() or 1)
N_DEVICES = ARGS.devices or _cores
os.environ["XLA_FLAGS"] = " ".join(filter(None, [
    os.environ.get("XLA_FLAGS", ""), ARGS.xla_flags,
    f"--xla_force_host_platform_device_count={N_DEVICES}"]))

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from numpy_glider import NumpyGlider  # noqa: E402

from glider_jax import SoaringEnv  # noqa: E402
from glider_jax.sharding import batch_mesh, replicate, shard_batch  # noqa: E402


def make_rollout(env, params, steps: int, params_const: bool):
    """jit(batch keys, states -> states, keys, return sum, episode ends)."""

    def rollout(state, keys, params):
        step = jax.vmap(env.step, in_axes=(0, 0, 0, None))

        def body(carry, _):
            state, keys, ret, ends = carry
            split = jax.vmap(lambda k: jax.random.split(k, 3))(keys)
            keys, k_act, k_step = split[:, 0], split[:, 1], split[:, 2]
            action = jax.vmap(
                lambda k: jax.random.uniform(k, (2,), minval=-1.0, maxval=1.0))(k_act)
            _, state, reward, term, trunc, _ = step(k_step, state, action, params)
            return (state, keys, ret + reward, ends + (term | trunc)), None

        zeros = jnp.zeros(keys.shape[0])
        (state, keys, ret, ends), _ = jax.lax.scan(
            body, (state, keys, zeros, zeros.astype(jnp.int32)), None, length=steps)
        return state, keys, ret, ends

    if params_const:
        fn = jax.jit(lambda s, k: rollout(s, k, params))
        return lambda s, k, p: fn(s, k)
    return jax.jit(rollout)


def initial(env, params, batch: int, seed: int = 0):
    keys = jax.random.split(jax.random.PRNGKey(seed), batch)
    _, state = jax.vmap(env.reset, in_axes=(0, None))(keys, params)
    return state, keys


def timed(fn, repeats: int):
    """(median wall s, median CPU s) of ``fn()``, which must block."""
    walls, cpus = [], []
    for _ in range(repeats):
        w, c = time.perf_counter(), time.process_time()
        fn()
        walls.append(time.perf_counter() - w)
        cpus.append(time.process_time() - c)
    return float(np.median(walls)), float(np.median(cpus))


def check_against_numpy(env, params, ng: NumpyGlider, steps: int = 5) -> float:
    """Largest relative state error of the JAX step against NumPy over ``steps``."""
    rng = np.random.default_rng(0)
    _, s_np = ng.reset()
    _, s_j = env.reset(jax.random.PRNGKey(0), params)
    step = jax.jit(env.step)
    worst, worst_r = 0.0, 0.0
    for i in range(steps):
        a = rng.uniform(-1, 1, 2)
        o_np, s_np, r_np, te_np, tr_np = ng.step(s_np, a)
        o_j, s_j, r_j, te_j, tr_j, _ = step(jax.random.PRNGKey(i), s_j,
                                            jnp.asarray(a, jnp.float32), params)
        f = s_j.flight
        for name, got, want in zip(
                ("pos_ned", "vel_body", "euler", "rates", "integral"),
                (f.pos_ned, f.vel_body, f.euler, f.rates, s_j.integral), s_np["y"],
                strict=True):
            got = np.asarray(got, np.float64)
            rel = np.max(np.abs(got - want)) / max(np.max(np.abs(want)), 1e-2)
            worst = max(worst, rel)
            if rel > 1e-5:
                raise AssertionError(f"step {i}: {name} JAX {got} vs NumPy {want}")
        worst_r = max(worst_r, abs(float(r_j) - r_np))
        if abs(float(r_j) - r_np) > 1e-3 or bool(te_j) != te_np:
            raise AssertionError(f"step {i}: reward/termination differ: "
                                 f"{float(r_j)}, {bool(te_j)} vs {r_np}, {te_np}")
    print(f"check: JAX (float32) vs NumPy (float64), one glider, {steps} agent steps: "
          f"max relative state error {worst:.1e}, max reward error {worst_r:.1e} J/kg")
    return worst


def main():
    env = SoaringEnv()
    params = env.default_params
    if ARGS.physics_step is not None:
        params = params.replace(physics_step_s=ARGS.physics_step).validate()
    devices = jax.local_devices()
    print(f"jax {jax.__version__}, {len(devices)} x {devices[0].platform} device(s), "
          f"{_cores} core(s); XLA_FLAGS={os.environ['XLA_FLAGS']!r}")
    ng = NumpyGlider.from_glider_jax(params)
    if not ARGS.skip_checks:
        check_against_numpy(env, params, ng)

    # --- NumPy peer ---------------------------------------------------------
    def numpy_run():
        rng = np.random.default_rng(1)
        for _ in range(ARGS.numpy_gliders):
            _, s = ng.reset()
            for _ in range(ARGS.numpy_steps):
                s = ng.step(s, rng.uniform(-1, 1, 2))[1]

    np_wall, np_cpu = timed(numpy_run, ARGS.repeats)
    np_rate = ARGS.numpy_gliders * ARGS.numpy_steps / np_wall
    print(f"NumPy per-glider loop: {np_rate:.1f} glider-s/s "
          f"({1e3 * np_wall / (ARGS.numpy_gliders * ARGS.numpy_steps):.1f} ms per "
          f"glider-second, CPU/wall {np_cpu / np_wall:.2f})")

    rollout = make_rollout(env, params, ARGS.steps, ARGS.params_const)

    if not ARGS.skip_checks and len(devices) > 1:
        b = 16 * len(devices)
        s0, k0 = initial(env, params, b)
        one = jax.tree.map(np.asarray, jax.jit(make_rollout(env, params, 3, False))(
            s0, k0, params))
        mesh = batch_mesh()
        sharded = jax.jit(make_rollout(env, params, 3, False))(
            *shard_batch((s0, k0), mesh), replicate(params, mesh))
        err = max(float(np.max(np.abs(np.asarray(a, float) - np.asarray(b_, float))
                                   / np.maximum(np.abs(np.asarray(a, float)), 1.0)))
                  for a, b_ in zip(jax.tree.leaves(one), jax.tree.leaves(sharded),
                                 strict=True))
        if err > 1e-4:
            raise AssertionError(f"sharded rollout differs from one device: {err}")
        print(f"check: sharded over {len(devices)} devices vs one device, batch {b}, "
              f"3 steps: max relative difference {err:.1e} (float rounding)")

    rows = []
    for batch in ARGS.batches:
        n_dev = max(d for d in range(1, len(devices) + 1) if batch % d == 0)
        mesh = batch_mesh(devices[:n_dev])
        state, keys = shard_batch(initial(env, params, batch), mesh)
        p = replicate(params, mesh)
        t0 = time.perf_counter()
        jax.block_until_ready(rollout(state, keys, p))
        compile_s = time.perf_counter() - t0

        def run(state=state, keys=keys, p=p):
            jax.block_until_ready(rollout(state, keys, p))

        wall, cpu = timed(run, ARGS.repeats)
        rate = batch * ARGS.steps / wall
        rows.append((batch, n_dev, rate, rate / np_rate, cpu / wall, wall, compile_s))
        print(f"  batch {batch:5d}: {rate:12,.0f} glider-s/s  ({wall:.3f} s per "
              f"{ARGS.steps} steps, first call {compile_s:.1f} s)", flush=True)

    print()
    print(f"{'batch':>6} {'devices':>7} {'glider-s/s':>12} {'x NumPy':>9} "
          f"{'CPU/wall':>8}")
    for batch, n_dev, rate, ratio, util, _, _ in rows:
        print(f"{batch:6d} {n_dev:7d} {rate:12,.0f} {ratio:9,.0f} {util:8.2f}")
    print(f"NumPy per-glider loop: {np_rate:.1f} glider-s/s (ratio denominator)")


if __name__ == "__main__":
    main()
