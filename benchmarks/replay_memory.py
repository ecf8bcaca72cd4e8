"""Bytes per stored step and the cost of a sample: agents/td3/replay.py (each step
once, windows rebuilt at sampling) against the layout it replaced (a row per
transition holding the actor's and critic's windows of o and o').

The peer is built here from the same shapes: per row obs and next_obs
(window_dim each), critic_obs and next_critic_obs (critic_window_dim each),
the action, the reward and a bool flag, buffer_size rows. Sampling 256
transitions is timed for both (median of 50 jitted calls, one agent), so the
ratio is what rebuilding the windows costs per critic update.

    python benchmarks/replay_memory.py
"""

from __future__ import annotations

import statistics
import time

import jax
import jax.numpy as jnp

from agents.td3.replay import ReplayStep, replay_add, replay_gather, replay_init

OBS, ACT = 12, 2
#: critic observations: the paper's air (12 cues + altitude) and real air
#: (the drawn air's 10 numbers more, glider_jax.real_air.AIR_EXTRAS)
CRITICS = {"paper air": 13, "real air": 23}
STEPS, OLD_ROWS = 35_000, 100_000  # the paper preset's run and its old buffer


def old_bytes_per_step(frames: int, critic: int, rows: int) -> float:
    """The row-per-transition layout: bytes per step of a run of STEPS steps."""
    window, c_window = OBS * (frames + 1), critic + OBS * frames
    per_row = 4 * (2 * window + 2 * c_window + ACT + 1) + 1
    return per_row * rows / STEPS


def new_bytes_per_step(frames: int, critic: int) -> float:
    shapes = jax.eval_shape(lambda: replay_init(STEPS, OBS, ACT, frames=frames,
                                                critic_obs_dim=critic))
    total = sum(x.size * x.dtype.itemsize for x in jax.tree.leaves(shapes))
    return total / STEPS


def _filled(frames: int, critic: int):
    replay = replay_init(STEPS, OBS, ACT, frames=frames, critic_obs_dim=critic)

    def add(r, i):
        o = jnp.full((OBS,), i, jnp.float32)
        c = jnp.full((critic,), i, jnp.float32)
        end = (i % 100) == 99
        return replay_add(r, ReplayStep(o, c, jnp.zeros(ACT), jnp.float32(i),
                                        jnp.asarray(False), end, o, c, o, c)), None

    return jax.jit(lambda r: jax.lax.scan(add, r, jnp.arange(STEPS))[0])(replay)


def _median_ms(fn, *args) -> float:
    jax.block_until_ready(fn(*args))
    times = []
    for _ in range(50):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        times.append(time.perf_counter() - t0)
    return 1e3 * statistics.median(times)


def sample_ms(frames: int, critic: int) -> tuple[float, float]:
    """(new, old) median ms to gather 256 transitions."""
    replay = _filled(frames, critic)
    window, c_window = OBS * (frames + 1), critic + OBS * frames
    rows = {k: jnp.ones((STEPS, d), jnp.float32) for k, d in (
        ("obs", window), ("next_obs", window), ("critic_obs", c_window),
        ("next_critic_obs", c_window), ("action", ACT))}
    idx = jax.random.randint(jax.random.PRNGKey(0), (256,), 0, STEPS)
    new = jax.jit(replay_gather)
    old = jax.jit(lambda r, i: jax.tree.map(lambda col: col[i], r))
    return _median_ms(new, replay, idx), _median_ms(old, rows, idx)


def main() -> None:
    print(f"bytes per stored step, a run of {STEPS:,} steps (old: "
          f"{OLD_ROWS:,} rows as the paper preset had; at min(rows, steps) in "
          "brackets)")
    for name, critic in CRITICS.items():
        for frames in (0, 2, 8, 16):
            old, new = (old_bytes_per_step(frames, critic, OLD_ROWS),
                        new_bytes_per_step(frames, critic))
            same = old_bytes_per_step(frames, critic, STEPS)
            print(f"  {name:9s} frames {frames:2d}: old {old:7.0f} B ({same:5.0f})"
                  f"  new {new:5.1f} B  ratio {old / new:5.1f} ({same / new:4.1f})")
    print("gather 256 transitions, median of 50 (one agent, this machine)")
    for frames in (2, 16):
        new, old = sample_ms(frames, CRITICS["paper air"])
        print(f"  frames {frames:2d}: new {new:.3f} ms  old layout {old:.3f} ms"
              f"  ratio {new / old:.2f}")


if __name__ == "__main__":
    main()
