"""SHAC's backward pass with the simulator's RK4 steps checkpointed or not.

    PYTHONPATH=. python benchmarks/shac_remat.py [--envs 64] [--horizon 32]

The study's SHAC setup for all 12 cues (benchmarks.learners.study_spec), one
window of --envs envs x --horizon agent steps: the actor loss and its gradient
(jax.value_and_grad of agents.shac.loop.actor_loss), jitted, timed as the median of
--repeats calls after the compile. Four variants, in this process:

- SHACConfig.remat (jax.checkpoint of each agent step) on or off;
- EnvParams.remat (jax.checkpoint of each of the 50 RK4 steps inside an agent
  step, glider_jax.closed_loop.hold_setpoints) on or off.

Prints env steps per second of forward + backward, the ratio to the study's
old setting (agent steps checkpointed, RK4 steps not), and the largest
difference of each variant's gradient from that setting's (the values are the
same either way, up to the order XLA fuses them in).
"""

from __future__ import annotations

import argparse
import statistics
import time


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--envs", type=int, default=64)
    ap.add_argument("--horizon", type=int, default=32)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    import jax
    import jax.numpy as jnp
    import numpy as np

    from agents.shac import loop as shac
    from benchmarks.learners import study_spec
    from sweeps.recipe import shac_config, train_params, training_env

    spec = study_spec("all", "shac", 1, 65_536)
    env, base_params = training_env(spec), train_params(spec, spec.agents()[0])
    steps = args.envs * args.horizon
    results, reference = {}, None
    for step_remat, rk4_remat in ((True, False), (False, False), (False, True),
                                  (True, True)):
        cfg = shac_config(spec).replace(num_envs=args.envs, horizon=args.horizon,
                                        total_steps=steps, log_interval=steps,
                                        remat=step_remat)
        ctx = shac.Ctx(cfg, env, base_params.replace(remat=rk4_remat))
        state = jax.jit(lambda k, c=ctx: shac.init_shac_state(c, k))(
            jax.random.PRNGKey(0))
        state, draws = jax.jit(lambda s, c=ctx: shac._draws(c, s))(state)

        @jax.jit
        def grad(s, d, c=ctx):
            g = jax.grad(lambda a: shac.actor_loss(a, c, s, d)[0])(s.actor)
            return jnp.concatenate([x.ravel() for x in jax.tree.leaves(g)])

        t0 = time.perf_counter()
        g = np.asarray(grad(state, draws))
        compile_s = time.perf_counter() - t0
        times = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            jax.block_until_ready(grad(state, draws))
            times.append(time.perf_counter() - t0)
        rate = steps / statistics.median(times)
        reference = g if reference is None else reference
        results[(step_remat, rk4_remat)] = rate
        diff = float(np.max(np.abs(g - reference)))
        print(f"agent steps checkpointed {step_remat!s:5s} RK4 steps "
              f"checkpointed {rk4_remat!s:5s}: {rate:7,.0f} env steps/s forward "
              f"+ backward (compile {compile_s:.0f} s), x"
              f"{rate / results[(True, False)]:.2f}; |grad - first| max {diff:.2e}"
              f" (|grad| max {float(np.max(np.abs(reference))):.2e})", flush=True)


if __name__ == "__main__":
    main()
