"""Keep each agent's best policy snapshot, judged on validation flights.

After every training chunk each agent flies its validation flights: its training
start and cues, along the fixed start heading, or, when training draws the heading
(``train_heading_spread_deg`` > 0), along ``StudySpec.validation_headings`` headings
(16 by default) spread evenly over the drawn range and offset from +x by half a
spacing, so that none of them is a rotation of an evaluation start (those are +x
plus multiples of 45 deg; see tests/test_selection_rule.py). The policies and their
mean validation R (J/kg) are saved as ``selection/chunk_NNNN.npz`` before that
chunk's checkpoint, so a resumed run has every snapshot. The kept policy of an agent
is its snapshot with the highest validation R: the paper's "the one that maximizes
... R is selected" (section 2.3.4), applied to the chunks of a seed as well as to
the seeds (a choice, docs/study.md, Snapshot and seed selection; the evaluation
starts are never used to choose).
"""

from __future__ import annotations

from pathlib import Path

import jax
import numpy as np

import agents
from sweeps.distributed import is_main, to_host
from sweeps.spec import AgentSpec, StudySpec, eval_params, flight_env
from sweeps.stages.fly import RolloutBatch, fly
from sweeps.storage.atomic import atomic_path

SELECTION = "selection"


def validation_headings(spread_deg: float, n: int) -> np.ndarray:
    """Headings (rad) of the validation flights: ``n`` spread evenly over
    +-``spread_deg`` (degrees), or [0] for a fixed start heading."""
    if spread_deg == 0.0:
        return np.zeros(1)
    step = 2.0 * spread_deg / n
    return np.radians(-spread_deg + step * (np.arange(n) + 0.5))


def validation_batch(spec: StudySpec, table: list[AgentSpec]) -> RolloutBatch:
    """Every agent's validation flights, agent-major."""
    batch = RolloutBatch()
    for i, agent in enumerate(table):
        for heading in validation_headings(spec.train_heading_spread_deg,
                                           spec.validation_headings):
            params = eval_params(agent.train_start, agent.cues).replace(
                start_heading=float(heading))
            batch.add(i, params)
    return batch


class Validator:
    """Every agent's validation flights, built once, flown for a policy batch."""

    def __init__(self, spec: StudySpec, table: list[AgentSpec]):
        self.batch = validation_batch(spec, table)
        self.n_agents = len(table)
        self.key = jax.random.fold_in(jax.random.PRNGKey(spec.seed), 20_000)
        self.env = flight_env(spec)

    def returns(self, policy) -> np.ndarray:
        """Mean R (J/kg) over each agent's validation flights, (n_agents,)."""
        flown = fly(policy, self.batch, self.key, env=self.env, label="validate")
        return flown["R"].reshape(self.n_agents, -1).mean(axis=1)


def _file(run_path: Path, chunk: int) -> Path:
    return run_path / SELECTION / f"chunk_{chunk:04d}.npz"


def save_snapshot(run_path: Path, chunk: int, state, validator: Validator
                  ) -> np.ndarray:
    """Validate the policies after ``chunk`` and save them with their R (every
    process flies and gathers; process 0 writes)."""
    policy = agents.policy_of(state)
    returns = validator.returns(policy)
    # the batch may hold padding agents after the table's (stages.train): keep
    # the validated ones
    leaves = [x[:len(returns)] for x in to_host(jax.tree.leaves(policy))]
    if not is_main():
        return returns
    path = _file(run_path, chunk)
    path.parent.mkdir(exist_ok=True)
    with atomic_path(path) as tmp:
        np.savez(tmp, validation_R=returns,
                 **{f"leaf_{j}": x for j, x in enumerate(leaves)})
    return returns


def kept_policies(run_path: Path, n_chunks: int, like):
    """(policy batch, kept chunk (n,), its validation R (n,)) over all snapshots.

    ``like``: a policy batch with the snapshots' structure (e.g. the final one).
    Ties keep the later chunk.
    """
    treedef = jax.tree.structure(agents.policy_of(like))
    files = [np.load(_file(run_path, k)) for k in range(n_chunks)]
    returns = np.stack([f["validation_R"] for f in files])  # (chunks, agents)
    kept = n_chunks - 1 - np.argmax(returns[::-1], axis=0)
    agents_ix = np.arange(returns.shape[1])
    leaves = []
    for j in range(treedef.num_leaves):
        stacked = np.stack([f[f"leaf_{j}"] for f in files])  # (chunks, agents, ...)
        leaves.append(stacked[kept, agents_ix])
    policy = jax.tree.unflatten(treedef, leaves)
    return policy, kept, returns[kept, agents_ix]


def with_selection(rows: list[dict], chosen: dict) -> list[dict]:
    """Add each agent's kept chunk and validation R (``chosen``, as saved with
    the policies) to its rows, in place; returns ``rows``."""
    for r in rows:
        r["kept_chunk"] = chosen["kept_chunk"][r["agent"]]
        r["validation_R"] = chosen["validation_R"][r["agent"]]
    return rows
