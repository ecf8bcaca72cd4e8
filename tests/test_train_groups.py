"""The study's trainer runs a device's agents in groups written back in place
(sweeps.stages.train.train_groups_in_place): every agent's result is the one a
single batched call gives, and the compiled loop holds no second copy of the
state."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from sweeps.stages.train import train_groups_in_place

AGENTS, ROWS = 10, 200_000  # a 7.6 MiB "replay": 10 agents x 200,000 floats


def _toy_chunk(state, rate):
    """A batched chunk: three steps of an affine map of each agent's buffer,
    its largest entry as the metric (a max, exact in any order of reduction:
    a float sum's rounding follows XLA's fusion, which the group's shape
    changes)."""

    def step(s, _):
        return {"buffer": s["buffer"] * rate[:, None] + 1.0,
                "steps": s["steps"] + 1}, None

    state, _ = jax.lax.scan(step, state, None, length=3)
    return state, {"largest": state["buffer"].max(axis=1)}


def _toy_state():
    buffer = jnp.arange(AGENTS * ROWS, dtype=jnp.float32).reshape(AGENTS, ROWS)
    return {"buffer": buffer / ROWS, "steps": jnp.zeros(AGENTS, jnp.int32)}


def _rates():
    """Each agent's rate (built in the test: an array made when pytest collects
    this module would start JAX's backends before a study command can ask for
    one CPU device per core, changing other tests' runs)."""
    return jnp.linspace(0.5, 1.0, AGENTS)


@pytest.mark.parametrize("group", [1, 3, 5, 10, 16])
def test_groups_give_every_agent_what_one_batch_gives(group):
    """Groups that divide the agents, that leave a remainder (3: 3 x 3 + 1) and
    that exceed them (16) all give the single batched call's result, bit for
    bit, metrics included."""
    expected = jax.jit(_toy_chunk)(_toy_state(), _rates())
    grouped = jax.jit(lambda s, r: train_groups_in_place(_toy_chunk, s, r, group)
                      )(_toy_state(), _rates())
    for want, got in zip(jax.tree.leaves(expected), jax.tree.leaves(grouped),
                         strict=True):
        assert want.shape == got.shape
        np.testing.assert_array_equal(np.asarray(got), np.asarray(want))


def test_the_loop_holds_no_second_copy_of_the_state():
    """With the state donated, XLA's temporaries stay under half the state
    (groups of 2: one group's working copy is a fifth of it). lax.map, the
    layout this replaced, needs more than the state again (its stacked outputs)."""
    state = _toy_state()
    state_bytes = sum(x.nbytes for x in jax.tree.leaves(state))

    def temp_bytes(chunk):
        compiled = jax.jit(chunk, donate_argnums=0).lower(state, _rates()).compile()
        return compiled.memory_analysis().temp_size_in_bytes

    in_place = temp_bytes(lambda s, r: train_groups_in_place(_toy_chunk, s, r, 2))
    one_agent = lambda sp: jax.tree.map(  # noqa: E731
        lambda x: x[0], _toy_chunk(*jax.tree.map(lambda x: x[None], sp)))
    stacked = temp_bytes(lambda s, r: jax.lax.map(one_agent, (s, r), batch_size=2))
    assert in_place < 0.5 * state_bytes, (in_place, state_bytes)
    assert stacked > state_bytes, (stacked, state_bytes)
