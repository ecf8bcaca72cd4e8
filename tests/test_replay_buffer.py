"""The replay buffer once it wraps around, against a Python deque of the same
capacity (the reference: the last `capacity` transitions, oldest overwritten)."""

from __future__ import annotations

from collections import deque

import jax
import jax.numpy as jnp
import numpy as np

from agents.buffer import buffer_add, buffer_gather, buffer_init, buffer_sample

CAPACITY, N_ADD = 5, 13


def _transition(i: int):
    """Transition i with every field a function of i (obs (3,), action (2,))."""
    return (jnp.full((3,), i, jnp.float32), jnp.array([i, -i], jnp.float32) / 100,
            jnp.asarray(10.0 * i), jnp.full((3,), i + 0.5, jnp.float32),
            jnp.asarray(i % 4 == 0))


def test_wrapped_buffer_holds_the_last_capacity_transitions():
    buf = buffer_init(CAPACITY, 3, 2)
    add = jax.jit(buffer_add)
    kept: deque[int] = deque(maxlen=CAPACITY)
    for i in range(N_ADD):
        buf = add(buf, *_transition(i))
        kept.append(i)
        assert int(buf.size) == len(kept)
        assert int(buf.ptr) == (i + 1) % CAPACITY
    # Slot j holds the transition written there last: i = j (mod capacity).
    stored = np.asarray(buf.rows.obs[:, 0]).astype(int)
    assert sorted(stored.tolist()) == sorted(kept)
    for j, i in enumerate(stored):
        assert i % CAPACITY == j
        obs, action, reward, next_obs, term = _transition(int(i))
        got = buffer_gather(buf, jnp.asarray(j))
        np.testing.assert_array_equal(got.obs, obs)
        np.testing.assert_array_equal(got.action, action)
        assert float(got.reward) == float(reward)
        np.testing.assert_array_equal(got.next_obs, next_obs)
        assert bool(got.terminated) == bool(term)
    # The next write overwrites the oldest one left (kept[0]).
    buf = add(buf, *_transition(N_ADD))
    stored = set(np.asarray(buf.rows.obs[:, 0]).astype(int).tolist())
    assert stored == set(list(kept)[1:]) | {N_ADD}


def test_samples_come_only_from_filled_slots():
    """Before the wrap, draws never reach the empty slots; after it, all slots."""
    buf = buffer_init(CAPACITY, 3, 2)
    for i in range(3):
        buf = buffer_add(buf, *_transition(i + 1))
    got = buffer_sample(buf, jax.random.PRNGKey(0), 400)
    assert set(np.asarray(got.obs[:, 0]).astype(int).tolist()) == {1, 2, 3}
    for i in range(3, N_ADD):
        buf = buffer_add(buf, *_transition(i + 1))
    got = buffer_sample(buf, jax.random.PRNGKey(1), 400)
    drawn = set(np.asarray(got.obs[:, 0]).astype(int).tolist())
    assert drawn == set(range(N_ADD + 1 - CAPACITY, N_ADD + 1))
