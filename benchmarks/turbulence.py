"""What turbulence that varies in space costs a flight, as ratios in one process.

Two tables, each a median of --repeats timings after a warm-up:
1. Elementwise: glider_jax.turbulence.sincos against jnp.sin plus jnp.cos on the
   same 10 million phases up to 1e4 rad (and their largest difference).
2. Flights: vmap(SoaringEnv.step_env) under lax.scan for --steps agent steps of
   --gliders gliders, in the paper's Gaussian (the peer) and in the Gaussian plus
   light von Karman turbulence of 32 to 256 modes (the field is evaluated at the
   CG and both wingtips in each of the 200 RK4 stages of an agent step), and the
   same with the air read once per RK4 step (EnvParams.sampled_air: 51 reads
   an agent step; the training of the real-air preset).

    python benchmarks/turbulence.py
    python benchmarks/turbulence.py --gliders 256 --steps 20 --modes 64 256
"""

from __future__ import annotations

import argparse

import jax
import jax.numpy as jnp
import numpy as np
from train_profile import median_seconds  # benchmarks/' one timing helper


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--gliders", type=int, default=64)
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--modes", type=int, nargs="+", default=[32, 64, 128, 256])
    ap.add_argument("--repeats", type=int, default=5)
    return ap.parse_args(argv)


def trig_table(repeats: int) -> None:
    from glider_jax.turbulence import sincos

    x = jax.random.uniform(jax.random.PRNGKey(0), (10_000_000,), minval=-1e4,
                           maxval=1e4)
    ours = jax.jit(lambda v: sum(sincos(v)))
    peer = jax.jit(lambda v: jnp.sin(v) + jnp.cos(v))
    t_ours, t_peer = (median_seconds(f, (x,), repeats) for f in (ours, peer))
    diff = float(jnp.max(jnp.abs(ours(x) - peer(x))))
    print("| 10M sin + cos | median s | vs jnp |")
    print("|---|---:|---:|")
    print(f"| jnp.sin + jnp.cos | {t_peer:.4f} | 1.00 |")
    print(f"| turbulence.sincos | {t_ours:.4f} | {t_peer / t_ours:.2f}x faster |")
    print(f"\nlargest difference of the sums: {diff:.2e}\n")


def flight(field_of_key, gliders: int, steps: int, sampled_air: bool = False):
    from glider_jax import SoaringEnv, make_env_params

    env = SoaringEnv()

    def one(key):
        params = make_env_params().replace(updraft=field_of_key(key),
                                           sampled_air=sampled_air)
        _, s = env.reset(key, params)

        def body(s, _):
            _, s, r, *_ = env.step_env(None, s, jnp.array([0.3, 0.6]), params)
            return s, r

        return jax.lax.scan(body, s, None, length=steps)[1].sum()

    keys = jax.random.split(jax.random.PRNGKey(1), gliders)
    return jax.jit(jax.vmap(one)), keys


def flight_table(args) -> None:
    from glider_jax import GaussianUpdraft, von_karman_turbulence

    cases = [("Gaussian (peer)", lambda k: GaussianUpdraft(), False)] + [
        (f"+ turbulence, {m} modes{', air once per RK4 step' if sampled else ''}",
         lambda k, m=m: von_karman_turbulence(k, GaussianUpdraft(), n_modes=m),
         sampled)
        for m in args.modes for sampled in (False, True)]
    print(f"| {args.gliders} gliders x {args.steps} s | median s | glider-s per s "
          "| vs the Gaussian |")
    print("|---|---:|---:|---:|")
    base = None
    for name, field, sampled in cases:
        fn, keys = flight(field, args.gliders, args.steps, sampled)
        t = median_seconds(fn, (keys,), args.repeats)
        base = t if base is None else base
        print(f"| {name} | {t:.3f} | {args.gliders * args.steps / t:,.0f} | "
              f"{t / base:.1f}x the time |")


def main(argv=None) -> None:
    args = parse_args(argv)
    print(f"jax {jax.__version__}, {jax.devices()[0].platform}, "
          f"{len(jax.devices())} device(s); numpy {np.__version__}\n")
    trig_table(args.repeats)
    flight_table(args)


if __name__ == "__main__":
    main()
