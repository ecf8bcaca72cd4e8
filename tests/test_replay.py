"""The replay that stores each step once (agents/td3/replay.py) against a
hand-built reference: frame stacking written out step by step in Python as
CueMemory's docstring states it (at a reset the past frames repeat the first
observation and the last action is zero; at an episode's end the final
window is the pre-reset observation followed by the frames before it)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from agents.td3.replay import (
    ReplayStep,
    policy_window,
    replay_add,
    replay_cleared,
    replay_gather,
    replay_init,
    replay_nbytes,
    replay_sample,
    window_step,
)

FRAMES, CAPACITY, N_STEPS = 3, 7, 26
#: step -> how it ends its episode
ENDS = {4: "terminated", 9: "truncated", 10: "truncated", 17: "terminated",
        18: "truncated", 23: "truncated"}


def _obs(t: int) -> np.ndarray:
    return np.array([t, t + 0.25], np.float32)


def _critic(t: int) -> np.ndarray:
    return np.array([100.0 + t], np.float32)


def _final(t: int) -> tuple[np.ndarray, np.ndarray]:
    return -_obs(t) - 1.0, -_critic(t)


def _action(t: int) -> np.ndarray:
    return np.array([t / 50.0, -t / 40.0], np.float32)


def _reference(frames: int, last_action: bool):
    """Per step s: (window, critic window, next window, next critic window),
    rolled forward as CueMemory rolls its frames."""
    out = {}
    recent, last = [_obs(0)] * (frames + 1), np.zeros(2, np.float32)

    def window(head, past, act):
        return np.concatenate([head, *past] + ([act] if last_action else []))

    for s in range(N_STEPS):
        cur = window(recent[0], recent[1:], last)
        cur_c = window(_critic(s), recent[1:], last)
        a = _action(s)
        if s in ENDS:
            f_obs, f_crit = _final(s)
            nxt = window(f_obs, recent[:-1], a)
            nxt_c = window(f_crit, recent[:-1], a)
            recent, last = [_obs(s + 1)] * (frames + 1), np.zeros(2, np.float32)
        else:
            recent, last = [_obs(s + 1)] + recent[:-1], a
            nxt = window(recent[0], recent[1:], last)
            nxt_c = window(_critic(s + 1), recent[1:], last)
        out[s] = (cur, cur_c, nxt, nxt_c)
    return out, window(recent[0], recent[1:], last)


def _filled(frames: int, last_action: bool, final_capacity=4):
    replay = replay_init(CAPACITY, 2, 2, frames=frames, last_action=last_action,
                         critic_obs_dim=1, final_capacity=final_capacity)
    add = jax.jit(replay_add)
    for s in range(N_STEPS):
        end = ENDS.get(s)
        f_obs, f_crit = _final(s) if end else (_obs(s + 1), _critic(s + 1))
        replay = add(replay, ReplayStep(
            obs=_obs(s), critic_obs=_critic(s), action=_action(s),
            reward=jnp.float32(s), terminated=jnp.asarray(end == "terminated"),
            truncated=jnp.asarray(end == "truncated"), final_obs=f_obs,
            final_critic_obs=f_crit, next_obs=_obs(s + 1),
            next_critic_obs=_critic(s + 1)))
    return replay


@pytest.mark.parametrize("frames,last_action", [(FRAMES, True), (FRAMES, False),
                                                (1, True), (0, False)])
def test_windows_across_episode_boundaries_match_frame_stacking(frames,
                                                                 last_action):
    """Every sampleable step of a wrapped replay (26 steps, capacity 7) gives
    the reference's windows; a terminated step's next window is not read (it
    bootstraps nothing) and is only checked to be finite."""
    ref, pending = _reference(frames, last_action)
    replay = _filled(frames, last_action)
    assert int(replay.size) == CAPACITY and int(replay.lost_finals) == 0
    idx = jnp.arange(CAPACITY)
    got = jax.tree.map(np.asarray, replay_gather(replay, idx))
    steps = sorted(range(N_STEPS - CAPACITY, N_STEPS), key=lambda s: s % CAPACITY)
    for row, s in enumerate(steps):
        cur, cur_c, nxt, nxt_c = ref[s]
        np.testing.assert_array_equal(got.obs[row], cur, err_msg=f"step {s}")
        np.testing.assert_array_equal(got.critic_obs[row], cur_c)
        np.testing.assert_array_equal(got.action[row], _action(s))
        assert got.reward[row] == s
        assert bool(got.terminated[row]) == (ENDS.get(s) == "terminated")
        if ENDS.get(s) == "terminated":
            assert np.all(np.isfinite(got.next_obs[row]))
            continue
        np.testing.assert_array_equal(got.next_obs[row], nxt, err_msg=f"step {s}")
        np.testing.assert_array_equal(got.next_critic_obs[row], nxt_c)
    np.testing.assert_array_equal(policy_window(replay, jnp.asarray(_obs(N_STEPS))),
                                  pending)


@pytest.mark.parametrize("frames,last_action", [(FRAMES, True), (1, False)])
def test_the_carried_window_rolls_as_the_reference(frames, last_action):
    """window_step (what the trainer carries to act on) gives the reference's
    window at every step, across terminations and truncations."""
    ref, pending = _reference(frames, last_action)
    replay = replay_init(CAPACITY, 2, 2, frames=frames, last_action=last_action)
    window = policy_window(replay, jnp.asarray(_obs(0)))
    for s in range(N_STEPS):
        np.testing.assert_array_equal(window, ref[s][0], err_msg=f"step {s}")
        window = window_step(window, jnp.asarray(_obs(s + 1)),
                             jnp.asarray(_action(s)), jnp.asarray(s in ENDS),
                             frames, last_action)
    np.testing.assert_array_equal(window, pending)


def test_final_observation_at_a_truncation_is_the_pre_reset_one():
    """Step 9 truncates: its next window starts with step 9's final (pre-reset)
    observation, not step 10's (the next episode's first)."""
    replay = replay_init(32, 2, 2, frames=2, critic_obs_dim=1, final_capacity=8)
    replay = _filled_into(replay)
    assert int(replay.lost_finals) == 0
    got = replay_gather(replay, jnp.asarray([9, 8]))
    np.testing.assert_array_equal(got.next_obs[0, :2], _final(9)[0])
    np.testing.assert_array_equal(got.next_critic_obs[0, :1], _final(9)[1])
    np.testing.assert_array_equal(got.next_obs[1, :2], _obs(9))


def _filled_into(replay):
    for s in range(N_STEPS):
        end = ENDS.get(s)
        f_obs, f_crit = _final(s) if end else (_obs(s + 1), _critic(s + 1))
        replay = replay_add(replay, ReplayStep(
            _obs(s), _critic(s), _action(s), jnp.float32(s),
            jnp.asarray(end == "terminated"), jnp.asarray(end == "truncated"),
            f_obs, f_crit, _obs(s + 1), _critic(s + 1)))
    return replay


def test_samples_come_only_from_the_last_capacity_steps():
    replay = _filled(FRAMES, False)
    got = replay_sample(replay, jax.random.PRNGKey(0), 500)
    drawn = set(np.asarray(got.reward).astype(int).tolist())
    assert drawn == set(range(N_STEPS - CAPACITY, N_STEPS))


def test_a_window_longer_than_the_capacity_is_refused_in_one_line():
    with pytest.raises(ValueError) as err:
        replay_init(4, 2, 2, frames=4)
    assert "\n" not in str(err.value)
    assert "frames = 4" in str(err.value) and "capacity 4" in str(err.value)
    with pytest.raises(ValueError, match="frames = 17"):
        replay_init(100, 2, 2, frames=17)


def test_overwritten_finals_of_held_steps_are_counted():
    """Four truncations among the last 7 steps, one final slot: all but the
    newest truncation held are lost (counted, not silently kept wrong)."""
    replay = _filled(FRAMES, False, final_capacity=1)
    # truncations at 9, 10, 18, 23; each overwrites the previous one's final
    # while that step is still among the 7 held: 9 (by 10), 18 (by 23)
    assert int(replay.lost_finals) == 2
    assert int(_filled(FRAMES, False, final_capacity=4).lost_finals) == 0


def test_a_cleared_replay_windows_repeat_the_current_observation():
    """After a restore without the saved replay, the first window is the
    current observation repeated (an episode's start) and no final is stale."""
    replay = replay_cleared(_filled(2, True))
    assert int(replay.count) == 0 and np.all(np.asarray(replay.final_step) == -1)
    obs = jnp.array([3.0, 4.0])
    np.testing.assert_array_equal(policy_window(replay, obs),
                                  [3, 4, 3, 4, 3, 4, 0, 0])


def test_bytes_per_stored_step():
    """Paper air (obs 12, critic 13, two frames): at most 128 B per step, and a
    window of 16 frames costs no more per step than one of two."""
    cap = 35_000
    two = replay_nbytes(cap, 12, 2, frames=2, critic_obs_dim=13)
    sixteen = replay_nbytes(cap, 12, 2, frames=16, critic_obs_dim=13)
    assert two / cap <= 128
    assert sixteen / cap < two / cap * 1.01
