"""A replay that stores each agent step once, in time order, and rebuilds the
policy's window of past frames when it samples (R2D2's sequence replay and
flashbax's trajectory buffer, by hand: agents/README.md, Replay, says why).

One agent's replay (vmap it for a batch). Step s of the run (counted from the
replay's start) lives at slot s % slots, with slots = capacity + frames + 1, so
the frames behind the oldest sampleable step are still held:

- obs (slots, obs_dim), critic_obs (slots, critic_obs_dim) or None: the env's
  single-step observations of the state step s acted in (for the newest step,
  the one the agent acts on next is written ahead, at slot count);
- action (normalised, [-1, 1]), reward (times reward_scale), flags (bit 0
  terminated, bit 1 truncated) and final_slot of step s;
- final_obs / final_critic_obs (final_capacity, ...): the pre-reset observation
  of each truncated step (a terminated step bootstraps nothing, so its final
  observation is not needed), a ring of its own; final_step names the step each
  slot holds, lost_finals counts truncated steps still in the replay whose
  final was overwritten (final_capacity too small: the trainer refuses that).

A window (the policy's input) of step s is ``[o_s, o_(s-1), ..., o_(s-frames),
a_(s-1)]`` (the last action only with ``last_action``); frames before the
episode's first step repeat its first observation and the last action is zero
there: glider_jax.CueMemory's rule, so a policy trained here flies in
CueMemory(env, frames, last_action) unchanged. The critic's window is its own
observation followed by the same memory.
"""

from __future__ import annotations

from typing import NamedTuple

import chex
import jax
import jax.numpy as jnp
from flax import struct

#: Largest window of past frames (glider_jax.memory.MAX_FRAMES's value).
MAX_FRAMES = 16
TERMINATED, TRUNCATED = 1, 2


class Transition(NamedTuple):
    """Transitions (o, a, r, o', terminated), one or a batch (Brax's Transition),
    as the update reads them: obs, next_obs (..., window_dim) the policy's
    windows; action (..., action_dim) normalised to [-1, 1]; reward (...,)
    times reward_scale; terminated (...,) bool; critic_obs, next_critic_obs
    (..., critic_window_dim) the critic's windows, only for a privileged critic
    (None otherwise)."""

    obs: jax.Array
    action: jax.Array
    reward: jax.Array
    next_obs: jax.Array
    terminated: jax.Array
    critic_obs: jax.Array | None = None
    next_critic_obs: jax.Array | None = None


def _static(default=None):
    return struct.field(pytree_node=False, default=default)


@struct.dataclass
class Replay:
    """One agent's steps in time order (module docstring); count: steps written
    since the start, finals: truncated finals written."""

    obs: jax.Array
    critic_obs: jax.Array | None
    action: jax.Array
    reward: jax.Array
    flags: jax.Array
    final_slot: jax.Array
    final_obs: jax.Array
    final_critic_obs: jax.Array | None
    final_step: jax.Array
    count: jax.Array
    finals: jax.Array
    lost_finals: jax.Array
    capacity: int = _static(1)
    frames: int = _static(0)
    last_action: bool = _static(False)

    @property
    def slots(self) -> int:
        return self.reward.shape[-1]

    @property
    def size(self) -> jax.Array:
        """Steps that can be sampled: min(count, capacity)."""
        return jnp.minimum(self.count, self.capacity)


class ReplayStep(NamedTuple):
    """One env step as the replay takes it: obs and critic_obs of the state
    acted in, the normalised action, the scaled reward, the flags, the
    pre-reset final observations (read only when truncated and not
    terminated) and the observations the agent acts on next (after any reset).
    critic fields are None for a replay without critic observations."""

    obs: jax.Array
    critic_obs: jax.Array | None
    action: jax.Array
    reward: jax.Array
    terminated: jax.Array
    truncated: jax.Array
    final_obs: jax.Array
    final_critic_obs: jax.Array | None
    next_obs: jax.Array
    next_critic_obs: jax.Array | None


def default_final_capacity(capacity: int) -> int:
    """Truncated finals held by default: one per 16 steps (a truncation every
    16 steps or more is never lost; SoaringEnv truncates at 100 steps)."""
    return capacity // 16 + 1


def check_window(capacity: int, frames: int) -> None:
    """ValueError (one line) unless 0 <= frames <= MAX_FRAMES and the window
    (frames + 1 steps) fits the capacity."""
    if isinstance(frames, bool) or not isinstance(frames, int) or not (
            0 <= frames <= MAX_FRAMES):
        raise ValueError(f"replay frames = {frames!r} is invalid; allowed: an int "
                         f"in [0, {MAX_FRAMES}]")
    if frames + 1 > capacity:
        raise ValueError(f"replay frames = {frames} needs a window of {frames + 1} "
                         f"steps, longer than the replay's capacity {capacity}; "
                         f"allowed: frames <= {capacity - 1}")


def replay_init(capacity: int, obs_dim: int, action_dim: int, *, frames: int = 0,
                last_action: bool = False, critic_obs_dim: int | None = None,
                final_capacity: int | None = None,
                dtype: jnp.dtype = jnp.float32) -> Replay:
    """An empty replay of ``capacity`` sampleable steps (module docstring)."""
    check_window(capacity, frames)
    n_final = default_final_capacity(capacity) if final_capacity is None \
        else final_capacity
    if n_final < 1:
        raise ValueError(f"replay final_capacity = {n_final} is invalid; allowed: "
                         "an int >= 1")
    slots = capacity + frames + 1

    def zeros(n, dim):
        return None if dim is None else jnp.zeros((n, dim), dtype)

    zero = jnp.zeros((), jnp.int32)
    return Replay(
        obs=zeros(slots, obs_dim), critic_obs=zeros(slots, critic_obs_dim),
        action=zeros(slots, action_dim), reward=jnp.zeros((slots,), dtype),
        flags=jnp.zeros((slots,), jnp.uint8),
        final_slot=jnp.zeros((slots,), jnp.int32),
        final_obs=zeros(n_final, obs_dim),
        final_critic_obs=zeros(n_final, critic_obs_dim),
        final_step=jnp.full((n_final,), -1, jnp.int32), count=zero, finals=zero,
        lost_finals=zero, capacity=capacity, frames=frames, last_action=last_action)


def replay_cleared(like: Replay) -> Replay:
    """An empty replay shaped as ``like`` (arrays or ShapeDtypeStructs, any
    batch axes): what a restore without the saved replay starts from."""
    empty = jax.tree.map(lambda x: jnp.zeros(x.shape, x.dtype), like)
    return empty.replace(final_step=empty.final_step - 1)


def _set(column: jax.Array | None, i: jax.Array, value: jax.Array | None):
    if column is None:
        return None
    return column.at[i].set(jnp.asarray(value, column.dtype))


def _write_final(replay: Replay, step: ReplayStep, n: jax.Array) -> Replay:
    """The truncated step n's final observations into the finals ring (kept
    only when truncated and not terminated); counts a lost final."""
    keep = step.truncated & ~step.terminated
    k = replay.finals % replay.final_step.shape[0]

    def put(column, value):
        if column is None:
            return None
        return column.at[k].set(jnp.where(keep, value.astype(column.dtype),
                                          column[k]))

    old = replay.final_step[k]
    lost = keep & (old >= 0) & (old >= n + 1 - replay.capacity)
    return replay.replace(
        final_obs=put(replay.final_obs, step.final_obs),
        final_critic_obs=put(replay.final_critic_obs, step.final_critic_obs),
        final_step=replay.final_step.at[k].set(jnp.where(keep, n, old)),
        final_slot=replay.final_slot.at[n % replay.slots].set(k),
        finals=replay.finals + keep.astype(jnp.int32),
        lost_finals=replay.lost_finals + lost.astype(jnp.int32))


def replay_add(replay: Replay, step: ReplayStep) -> Replay:
    """Write step ``count`` (and, ahead, the observation acted on next)."""
    if (replay.critic_obs is None) != (step.critic_obs is None):
        raise ValueError("replay_add: critic observations are required exactly "
                         "when the replay holds them")
    row = replay.obs[0]
    chex.assert_equal_shape([row, step.obs, step.final_obs, step.next_obs],
                            custom_message="replay_add: observations shaped as "
                            "the replay's rows")
    chex.assert_equal_shape([replay.action[0], step.action],
                            custom_message="replay_add: one action")
    n = replay.count
    i, ahead = n % replay.slots, (n + 1) % replay.slots
    flags = (step.terminated.astype(jnp.uint8) * TERMINATED
             + step.truncated.astype(jnp.uint8) * TRUNCATED)
    replay = _write_final(replay, step, n)
    return replay.replace(
        obs=_set(_set(replay.obs, i, step.obs), ahead, step.next_obs),
        critic_obs=_set(_set(replay.critic_obs, i, step.critic_obs), ahead,
                        step.next_critic_obs),
        action=_set(replay.action, i, step.action),
        reward=_set(replay.reward, i, step.reward),
        flags=replay.flags.at[i].set(flags), count=n + 1)


def _past_steps(replay: Replay, s: jax.Array) -> tuple[jax.Array, jax.Array]:
    """(steps (frames + 1,), same): step s and the steps of its frames, those
    before its episode's first step replaced by that first step; same: whether
    step s - 1 belongs to s's episode (the last action is real)."""
    back = jnp.arange(1, replay.frames + 1)
    prev = s - back
    ended = (replay.flags[prev % replay.slots] & (TERMINATED | TRUNCATED)) > 0
    same = jnp.cumprod((prev >= 0) & ~ended)
    held = jnp.sum(same)
    steps = s - jnp.minimum(jnp.arange(replay.frames + 1), held)
    same_episode = (s >= 1) & ((replay.flags[(s - 1) % replay.slots]
                                & (TERMINATED | TRUNCATED)) == 0)
    return steps, same_episode


def _memory(replay: Replay, frames: jax.Array, last_action: jax.Array
            ) -> list[jax.Array]:
    """The window's parts after its head: the frames' observations (frames,
    obs_dim) and, with last_action, the last action."""
    parts = [frames.reshape(-1)]
    if replay.last_action:
        parts.append(last_action.astype(replay.obs.dtype))
    return parts


def policy_window(replay: Replay, obs: jax.Array) -> jax.Array:
    """The policy's input at the step about to be taken (step count): the
    current observation ``obs`` and the memory of the steps before it (frames
    of the current step, at an episode's start, are ``obs`` itself)."""
    s = replay.count
    steps, same = _past_steps(replay, s)
    obs = obs.astype(replay.obs.dtype)
    frames = jnp.where((steps[1:] == s)[:, None], obs,
                       replay.obs[steps[1:] % replay.slots])
    last = jnp.where(same, replay.action[(s - 1) % replay.slots], 0.0)
    return jnp.concatenate([obs] + _memory(replay, frames, last))


def window_step(window: jax.Array, obs: jax.Array, action: jax.Array,
                done: jax.Array, frames: int, last_action: bool) -> jax.Array:
    """The policy's window after a step, rolled forward as CueMemory rolls its
    frames: ``obs`` the observation acted on next (after any reset) in front of
    the frames kept, ``action`` the last action; after an episode's end (done)
    ``obs`` repeated and a zero action. window: (window_dim,) as policy_window
    gives it. The trainer carries it, so acting never reads the replay."""
    dim = obs.shape[-1]
    kept = window[: (frames + 1) * dim].reshape(frames + 1, dim)
    rolled = jnp.concatenate([obs[None], kept[:-1]]).astype(window.dtype)
    frames_now = jnp.where(done, jnp.broadcast_to(obs, kept.shape), rolled)
    parts = [frames_now.reshape(-1)]
    if last_action:
        parts.append(jnp.where(done, 0.0, action).astype(window.dtype))
    return jnp.concatenate(parts)


def _gather_one(replay: Replay, s: jax.Array) -> Transition:
    """Step s as a Transition of windows (the critic's when held)."""
    steps, same = _past_steps(replay, s)
    i, ahead = s % replay.slots, (s + 1) % replay.slots
    flags = replay.flags[i]
    terminated = (flags & TERMINATED) > 0
    final = ((flags & TRUNCATED) > 0) & ~terminated
    last = jnp.where(same, replay.action[(s - 1) % replay.slots], 0.0)
    frames = replay.obs[steps % replay.slots]
    memory = _memory(replay, frames[1:], last)
    next_memory = _memory(replay, frames[:-1], replay.action[i])
    k = replay.final_slot[i]

    def heads(column, finals):
        head = column[i]
        nxt = jnp.where(final, finals[k], column[ahead])
        return head, nxt

    obs, next_obs = heads(replay.obs, replay.final_obs)
    critic = next_critic = None
    if replay.critic_obs is not None:
        c, c_next = heads(replay.critic_obs, replay.final_critic_obs)
        critic = jnp.concatenate([c] + memory)
        next_critic = jnp.concatenate([c_next] + next_memory)
    return Transition(
        obs=jnp.concatenate([obs] + memory), action=replay.action[i],
        reward=replay.reward[i], next_obs=jnp.concatenate([next_obs] + next_memory),
        terminated=terminated, critic_obs=critic, next_critic_obs=next_critic)


def replay_gather(replay: Replay, idx: jax.Array) -> Transition:
    """The transitions at sample indices idx (B,) in [0, size): index j names
    the step a ring of ``capacity`` rows holds at row j (the oldest rows are
    overwritten first), so uniform indices sample the last ``capacity`` steps."""
    n, cap = replay.count, replay.capacity
    steps = idx + cap * jnp.maximum((n - 1 - idx) // cap, 0)
    return jax.vmap(lambda s: _gather_one(replay, s))(steps)


def replay_sample(replay: Replay, key: jax.Array, batch_size: int) -> Transition:
    """``batch_size`` transitions drawn uniformly (with replacement) from the
    sampleable steps."""
    idx = jax.random.randint(key, (batch_size,), 0, jnp.maximum(replay.size, 1))
    return replay_gather(replay, idx)


def replay_nbytes(capacity: int, obs_dim: int, action_dim: int, *, frames: int = 0,
                  critic_obs_dim: int | None = None,
                  final_capacity: int | None = None,
                  dtype: jnp.dtype = jnp.float32) -> int:
    """Bytes of one agent's replay, from the array shapes (no allocation)."""
    shapes = jax.eval_shape(lambda: replay_init(
        capacity, obs_dim, action_dim, frames=frames,
        critic_obs_dim=critic_obs_dim, final_capacity=final_capacity, dtype=dtype))
    return sum(x.size * x.dtype.itemsize for x in jax.tree.leaves(shapes))
