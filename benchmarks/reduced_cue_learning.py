"""Reduced-cue learning: symmetric vs privileged (asymmetric) critics (issue 9).

Usage (from the repo root):
    python benchmarks/reduced_cue_learning.py [--setups NAME ...] [--seeds 8]
        [--steps 40000] [--chunk 10000] [--devices 2] [--json out.json]

Each setup trains --seeds agents whose actor sees only the setup's live cues
(tau + V_w unless named otherwise), with the study's TD3 settings
(sweeps.stages.train: reward scale 0.01, 64-64 nets, lr 1e-3, target smoothing
0.1 / 0.25) and the study's training episodes (start (-50, -50) m, heading drawn
over the whole circle), as one compiled batch: the seeds vmapped and split over
--devices CPU devices. After every --chunk steps each agent flies the eight
evaluation starts of sweeps.spec (heading +x) with its own cues; the table gives
the median, best and worst over the seeds of each agent's mean R over the eight
(J/kg). The critic is "sym" (the actor's observation), "priv" (SoaringEnv's
critic observation: the 12 cues unmasked) or "priv+EXTRA+..." (plus the named
glider_jax.CRITIC_EXTRAS). Setup names: "[CUES:]CRITIC[@MEMORY]", CUES a
"+"-joined cue list (default tau+V_w), e.g. "sym", "priv+altitude", "tau:priv",
"a_w:sym"; MEMORY "F" or "Fa" wraps the env in glider_jax.memory.CueMemory with F
past frames and ("a") the last action, e.g. "tau:priv@1a".
Seeds are fold_in(PRNGKey(0), --seed-offset + i), the same for every setup.
"""

from __future__ import annotations

import argparse
import json
import math
import time

DEFAULT_SETUPS = ("sym", "priv", "priv+altitude", "priv+time_left", "priv+centre",
                  "priv+integral")


def _args() -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--setups", nargs="+", default=list(DEFAULT_SETUPS))
    p.add_argument("--seeds", type=int, default=8)
    p.add_argument("--seed-offset", type=int, default=0,
                   help="seeds are fold_in(PRNGKey(0), offset + i)")
    p.add_argument("--steps", type=int, default=40_000)
    p.add_argument("--chunk", type=int, default=10_000)
    p.add_argument("--devices", type=int, default=2)
    p.add_argument("--update-every", type=int, default=1,
                   help="env steps per critic update (TD3Config.update_every)")
    p.add_argument("--json", help="also write the per-seed results to this file")
    return p.parse_args()


def parse_memory(name: str) -> tuple[str, tuple[int, bool] | None]:
    """(setup name without memory, (frames, last_action) or None): a suffix
    "@Fa" or "@F" gives glider_jax.CueMemory(frames=F, last_action="a" given)."""
    base, sep, memory = name.partition("@")
    if not sep:
        return base, None
    frames = memory.rstrip("a")
    if not frames.isdigit():
        raise ValueError(f"setup {name!r} is invalid; allowed memory suffix @F or "
                         "@Fa (F past frames, a: the last action)")
    return base, (int(frames), memory.endswith("a"))


def parse_setup(name: str) -> tuple[tuple[str, ...], str, tuple[str, ...]]:
    """(live cues, TD3Config.critic, critic extras) of a setup name."""
    cues, _, critic = parse_memory(name)[0].rpartition(":")
    live = tuple(cues.split("+")) if cues else ("tau", "V_w")
    kind, *extras = critic.split("+")
    if kind not in ("sym", "priv") or (kind == "sym" and extras):
        raise ValueError(f"setup {name!r} is invalid; allowed: [CUES:]sym or "
                         "[CUES:]priv[+EXTRA...]")
    return live, {"sym": "symmetric", "priv": "privileged"}[kind], tuple(extras)


def run_setup(name: str, args, mesh) -> dict:
    """Train one setup's seeds in chunks; eight-start mean R per seed per chunk."""
    import jax
    import numpy as np
    from jax.sharding import PartitionSpec

    import agents
    from glider_jax import SoaringEnv
    from glider_jax.sharding import shard_batch, stack_trees
    from sweeps.recipe import REWARD_SCALE, STUDY_TD3
    from sweeps.spec import EVAL_STARTS, S0_TRAIN_START, eval_params

    live, critic, extras = parse_setup(name)
    env = SoaringEnv(critic_extras=extras)
    memory = parse_memory(name)[1]
    if memory is not None:
        from glider_jax.memory import CueMemory

        env = CueMemory(env, frames=memory[0], last_action=memory[1])
    cfg = agents.TD3Config(total_steps=args.steps, reward_scale=REWARD_SCALE,
                           actor_hidden=(64, 64), critic_hidden=(64, 64),
                           critic=critic, update_every=args.update_every,
                           **STUDY_TD3)
    train_p = eval_params(S0_TRAIN_START, live).replace(
        start_heading_spread=math.pi).validate()
    init, run_chunk, n_chunks = agents.make_train_chunks(cfg, env, train_p,
                                                         args.chunk)
    spec = PartitionSpec(mesh.axis_names[0])
    init_b = jax.jit(jax.shard_map(jax.vmap(init), mesh=mesh, in_specs=spec,
                                   out_specs=spec, check_vma=False))
    chunk_b = jax.jit(jax.shard_map(jax.vmap(run_chunk), mesh=mesh,
                                    in_specs=spec, out_specs=spec,
                                    check_vma=False), donate_argnums=0)
    root = jax.random.PRNGKey(0)
    keys = jax.vmap(lambda i: jax.random.fold_in(root, i))(
        args.seed_offset + np.arange(args.seeds))
    eval_p = stack_trees([eval_params(s, live) for s in EVAL_STARTS])
    t0 = time.perf_counter()
    state = init_b(shard_batch(np.asarray(keys), mesh))
    rows, seconds, train_s = [], [], 0.0
    for k in range(n_chunks):
        t = time.perf_counter()
        state, _ = chunk_b(state)
        policy = jax.device_get(agents.policy_of(state))
        train_s += time.perf_counter() - t
        seconds.append(train_s)
        policy = jax.tree.map(lambda x: x[:, None], policy)
        ret = agents.evaluate_batch(policy, env, jax.tree.map(lambda x: x[None],
                                                              eval_p),
                                    jax.random.PRNGKey(1))["returns"]
        per_seed = np.asarray(ret)[..., 0].mean(axis=1)
        rows.append(per_seed.tolist())
        print(f"  {name:24s} {(k + 1) * args.chunk:6d} steps: median "
              f"{np.median(per_seed):6.0f}  best {per_seed.max():6.0f}  worst "
              f"{per_seed.min():6.0f}  (train {train_s:.0f} s, all "
              f"{time.perf_counter() - t0:.0f} s)", flush=True)
    return {"setup": name, "live": live, "critic": critic, "extras": extras,
            "steps": [(k + 1) * args.chunk for k in range(n_chunks)],
            "mean_R_per_seed": rows, "train_seconds": seconds,
            "seconds": time.perf_counter() - t0}


def main() -> None:
    args = _args()
    from glider_jax.sharding import batch_mesh, force_host_device_count

    force_host_device_count(args.devices)
    import jax
    import numpy as np

    for name in args.setups:
        parse_setup(name)
    mesh = batch_mesh(jax.devices()[: args.devices])
    results = []
    for name in args.setups:
        results.append(run_setup(name, args, mesh))
    print(f"\n{args.seeds} seeds per setup; mean R over the eight evaluation starts "
          "per seed, J/kg: median / best / worst over the seeds; train s: wall "
          "seconds of the chunks (the first compiles), evaluation left out")
    print("| setup | " + " | ".join(f"{s // 1000}k" for s in results[0]["steps"])
          + " | train s |")
    print("|---" * (len(results[0]["steps"]) + 2) + "|")
    for r in results:
        cells = [f"{np.median(x):.0f} / {max(x):.0f} / {min(x):.0f}"
                 for x in r["mean_R_per_seed"]]
        print(f"| {r['setup']} | " + " | ".join(cells)
              + f" | {r['train_seconds'][-1]:.0f} |")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"args": vars(args), "results": results}, f, indent=1)


if __name__ == "__main__":
    main()
