"""The SHAC actor gradient of one window against the window's length H.

Usage (from the repo root):
    python benchmarks/shac_gradients.py [--horizons 8 16 32 64] [--batches 16]

For each H: the study's SHAC setup for all 12 cues (sweeps.stages.shac_config,
16 envs, privileged critic, two past frames, smooth break margins) with that
horizon, one fresh actor (init key PRNGKey(0)) and --batches independent batches
of 16 envs, each staggered over an episode from its own key; the actor
gradient of one window per batch. Prints the gradients' global norms (mean,
median, largest), the norm of their mean and the mean cosine between each
batch's gradient and the mean: 1 when every batch points the same way.
"""

from __future__ import annotations

import argparse
import time


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--horizons", nargs="+", type=int, default=[8, 16, 32, 64])
    p.add_argument("--batches", type=int, default=16)
    args = p.parse_args()
    import jax
    import jax.numpy as jnp
    import numpy as np

    from agents.shac import loop as shac
    from benchmarks.learners import study_spec
    from sweeps.recipe import shac_config, train_params, training_env

    spec = study_spec("all", "shac", 1, 65_536)
    env, params = training_env(spec), train_params(spec, spec.agents()[0])
    for h in args.horizons:
        steps = 16 * h * 8
        cfg = shac_config(spec).replace(horizon=h, total_steps=steps,
                                        log_interval=steps)
        ctx = shac.Ctx(cfg, env, params)
        actor = jax.jit(lambda k, c=ctx: shac.init_shac_state(c, k).actor)(
            jax.random.PRNGKey(0))

        def grad(key, c=ctx, actor=actor):
            s = shac.init_shac_state(c, key).replace(actor=actor)
            s, draws = shac._draws(c, s)
            g = jax.grad(lambda a: shac.actor_loss(a, c, s, draws)[0])(s.actor)
            return jnp.concatenate([x.ravel() for x in jax.tree.leaves(g)])

        t = time.perf_counter()
        keys = jax.random.split(jax.random.PRNGKey(1), args.batches)
        g = np.asarray(jax.jit(jax.vmap(grad))(keys))
        norms = np.linalg.norm(g, axis=1)
        mean = g.mean(axis=0)
        cos = np.mean(g @ mean / (norms * np.linalg.norm(mean)))
        print(f"H {h}: norm mean {norms.mean():.3f} median {np.median(norms):.3f} "
              f"max {norms.max():.2f}; norm of the mean {np.linalg.norm(mean):.3f}; "
              f"cos to the mean {cos:.2f} ({time.perf_counter() - t:.0f} s)",
              flush=True)


if __name__ == "__main__":
    main()
