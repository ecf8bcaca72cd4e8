"""TD3 against SHAC on the same work, in one script on one machine (issue 24).

Usage (from the repo root):
    python benchmarks/learners.py [--cue-sets all tau+V_w] [--learners td3 shac]
        [--seeds 8] [--td3-steps 35000] [--shac-steps 65536] [--actors mlp gru]
        [--devices 2]
        [--json out.json]

Each (cue set, learner) trains --seeds agents exactly as ``glider-sweep train
--cues SET --learner L`` does (sweeps.cli.train.train_spec: the paper preset's
settings, privileged critic, two past frames of the actor's own cues, training
start (-50, -50) m with the heading drawn over the circle; TD3 from
sweeps.recipe.td3_config, SHAC from shac_config), the seeds vmapped and
split over --devices CPU devices, keys fold_in(PRNGKey(0), i) as the train
command's. After every chunk (TD3 5,000 env steps, SHAC 8,192) each agent flies
the eight evaluation starts of sweeps.spec (EVAL_STARTS, heading +x, its own
cues, the study's flight env) and the script records each seed's eight-start
mean R (J/kg) of its current policy, the training wall time so far (init
and chunks; their compilation is timed apart, before them, and evaluation left
out) and the env
steps per agent (SHAC: all its envs together); for SHAC also the actor
gradient's global norm before clipping (mean and largest over the chunk's
windows and seeds) and the share of windows clipped. The table gives median /
best / worst over the seeds per chunk and the first wall time at which the
median reached --bar (J/kg, per cue set).
"""

from __future__ import annotations

import argparse
import json
import time

BARS = {"all": 6000.0, "tau+V_w": 5500.0}


def _args() -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cue-sets", nargs="+", default=["all", "tau+V_w"])
    p.add_argument("--learners", nargs="+", default=["td3", "shac"])
    p.add_argument("--seeds", type=int, default=8)
    p.add_argument("--td3-steps", type=int, default=35_000)
    p.add_argument("--shac-steps", type=int, default=65_536)
    p.add_argument("--update-every", type=int, nargs="+", default=[None],
                   help="TD3's env steps per update, one run each (default: the "
                        "paper preset's)")
    p.add_argument("--actors", nargs="+", default=[None], choices=[None, "mlp", "gru"],
                   help="TD3's actor, one run each: 'mlp' (frame stacking) or 'gru' "
                        "(a GRU over the frames; default: the paper preset's)")
    p.add_argument("--devices", type=int, default=2)
    p.add_argument("--json", help="also write every measurement to this file")
    return p.parse_args()


def study_spec(cues: str, learner: str, seeds: int, steps: int,
               update_every: int | None = None, actor: str | None = None):
    """The spec glider-sweep train builds for these options."""
    from sweeps.cli.train import train_spec

    return train_spec(argparse.Namespace(
        cues=cues.replace("+", ","), seeds=seeds, steps=steps, train_start=None,
        critic=None, air=None, update_every=update_every, memory_frames=None,
        train_heading_spread_deg=None, learner=learner, snapshot=None,
        actor=actor))


def _compiled(spec, mesh):
    """(config, env, init(keys), chunk(states), n_chunks) over the agents."""
    import jax
    import numpy as np
    from jax.sharding import PartitionSpec

    import agents
    from glider_jax.sharding import stack_trees
    from sweeps.recipe import learner_config, train_params, training_env

    cfg, env = learner_config(spec), training_env(spec)
    table = spec.agents()
    params = stack_trees([train_params(spec, a) for a in table])
    agents.validate_config(cfg, env, env.default_params)

    def fns(p):
        return agents.make_train_chunks(cfg, env, p, spec.chunk_steps)

    part = PartitionSpec(mesh.axis_names[0])
    shard = lambda f: jax.jit(jax.shard_map(  # noqa: E731
        jax.vmap(f), mesh=mesh, in_specs=(part, part), out_specs=part,
        check_vma=False))
    init = shard(lambda k, p: fns(p)[0](k))
    chunk = shard(lambda s, p: fns(p)[1](s))
    root = jax.random.PRNGKey(spec.seed)
    keys = jax.vmap(lambda i: jax.random.fold_in(root, i))(np.arange(len(table)))
    return cfg, params, keys, init, chunk, spec.total_steps // spec.chunk_steps


def eight_start_means(spec, policy) -> list[float]:
    """Each agent's mean R (J/kg) over the eight evaluation starts."""
    import jax
    import numpy as np

    import agents
    from glider_jax.sharding import stack_trees
    from sweeps.recipe import flight_env
    from sweeps.spec import EVAL_STARTS, eval_params

    cues = spec.s4_combos[0]
    eval_p = stack_trees([eval_params(s, cues) for s in EVAL_STARTS])
    policy = jax.tree.map(lambda x: np.asarray(x)[:, None], policy)
    ret = agents.evaluate_batch(policy, flight_env(spec),
                                jax.tree.map(lambda x: x[None], eval_p),
                                jax.random.PRNGKey(1))["returns"]
    return np.asarray(ret)[..., 0].mean(axis=1).tolist()


def _progress(row: dict) -> str:
    """One chunk's line: the seeds' eight-start R, the time, SHAC's gradients."""
    import numpy as np

    r = row["mean_R_per_seed"]
    line = (f"{row['steps']:7d} steps: median {np.median(r):6.0f} best "
            f"{max(r):6.0f} worst {min(r):6.0f} (train {row['train_s']:.0f} s)")
    if "grad_norm_mean" not in row:
        return line
    return (f"{line}  grad norm {row['grad_norm_mean']:.2f} (max "
            f"{row['grad_norm_max']:.1f}) clipped {row['clip_fraction']:.2f}")


def _gradient_stats(metrics) -> dict:
    """SHAC's gradient statistics over a chunk's rows and seeds ({} for TD3)."""
    import numpy as np

    if "grad_norm" not in metrics:
        return {}
    m = {k: np.asarray(v) for k, v in metrics.items()}
    return {"grad_norm_mean": float(np.mean(m["grad_norm"])),
            "grad_norm_max": float(np.max(m["grad_norm_max"])),
            "clip_fraction": float(np.mean(m["clip_fraction"])),
            "nonfinite_windows": float(np.sum(m["nonfinite_windows"]))}


def run(cues: str, learner: str, args, mesh, update_every=None, actor=None
        ) -> dict:
    """Train one (cue set, learner) batch in chunks, flying it after each."""
    import jax
    import numpy as np

    import agents
    from glider_jax.sharding import shard_batch

    steps = args.shac_steps if learner == "shac" else args.td3_steps
    spec = study_spec(cues, learner, args.seeds, steps, update_every, actor)
    cfg, params, keys, init, chunk, n = _compiled(spec, mesh)
    params, keys = shard_batch(params, mesh), shard_batch(np.asarray(keys), mesh)
    # compiled ahead and timed apart; the calls below find the compilations
    # in JAX's cache
    t0 = time.perf_counter()
    init.lower(keys, params).compile()
    compile_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    state = init(keys, params)
    jax.block_until_ready(state)
    train_s, rows = time.perf_counter() - t0, []
    t0 = time.perf_counter()
    chunk.lower(state, params).compile()
    compile_s += time.perf_counter() - t0
    for k in range(n):
        t = time.perf_counter()
        state, metrics = chunk(state, params)
        policy = jax.device_get(agents.policy_of(state))
        train_s += time.perf_counter() - t
        per_seed = eight_start_means(spec, policy)
        row = {"steps": (k + 1) * spec.chunk_steps, "train_s": train_s,
               "mean_R_per_seed": per_seed, **_gradient_stats(metrics)}
        rows.append(row)
        print(f"  {learner:4s} {cues:8s} {_progress(row)}", flush=True)
    print(f"  {learner:4s} {cues:8s} compile {compile_s:.0f} s (apart from train s)",
          flush=True)
    return {"cues": cues, "learner": _label(learner, cfg), "config": cfg.to_dict(),
            "compile_s": compile_s, "rows": rows}


def _label(learner: str, cfg) -> str:
    """The learner's name, with TD3's update interval and actor (td3/u2/gru)."""
    every = getattr(cfg, "update_every", None)
    if every is None:
        return learner
    return f"{learner}/u{every}" + ("/gru" if cfg.actor == "gru" else "")


def time_to_bar(result: dict, bar: float) -> tuple[float, int] | None:
    """(train seconds, env steps) of the first chunk whose median reached bar."""
    import numpy as np

    for row in result["rows"]:
        if np.median(row["mean_R_per_seed"]) >= bar:
            return row["train_s"], row["steps"]
    return None


def print_table(results: list[dict]) -> None:
    """The markdown tables of docs/learners.md (SHAC against TD3)."""
    import numpy as np

    print("\n| cues | learner | env steps per agent | train s | median / best / "
          "worst R (J/kg) | gradient norm before clip: mean (max) | windows clipped |")
    print("|---|---|---:|---:|---|---|---:|")
    for r in results:
        for row in r["rows"]:
            x = row["mean_R_per_seed"]
            g = (f"{row['grad_norm_mean']:.2f} ({row['grad_norm_max']:.1f}) | "
                 f"{row['clip_fraction']:.2f}" if "grad_norm_mean" in row
                 else "- | -")
            print(f"| {r['cues']} | {r['learner']} | {row['steps']:,} | "
                  f"{row['train_s']:.0f} | {np.median(x):,.0f} / {max(x):,.0f} / "
                  f"{min(x):,.0f} | {g} |")
    print("\n| cues | bar (J/kg) | learner | first median >= bar: train s, env "
          "steps | compile s |")
    print("|---|---:|---|---|---:|")
    for r in results:
        bar = BARS.get(r["cues"], 6000.0)
        hit = time_to_bar(r, bar)
        cell = f"{hit[0]:.0f} s, {hit[1]:,}" if hit else "not reached"
        print(f"| {r['cues']} | {bar:,.0f} | {r['learner']} | {cell} | "
              f"{r['compile_s']:.0f} |")


def main() -> None:
    args = _args()
    from glider_jax.sharding import batch_mesh, force_host_device_count

    force_host_device_count(args.devices)
    import jax

    mesh = batch_mesh(jax.devices()[: args.devices])
    results = []
    for cues in args.cue_sets:
        for learner in args.learners:
            for every in (args.update_every if learner == "td3" else [None]):
                for actor in (args.actors if learner == "td3" else [None]):
                    results.append(run(cues, learner, args, mesh, every, actor))
            if args.json:
                with open(args.json, "w") as f:
                    json.dump({"args": vars(args), "results": results}, f, indent=1)
    print_table(results)


if __name__ == "__main__":
    main()
