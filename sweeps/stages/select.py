"""Keep each agent's best policy snapshot, judged on validation flights.

After every training chunk (after the final one only where the rule is "last",
snapshot_chunks) each agent flies its validation flights: from its
training start with its cues, along ``validation_headings``: ``n =
StudySpec.validation_headings`` headings spread evenly over the drawn range
(+-``train_heading_spread_deg``), or the pair +-EVAL_MARGIN_DEG about the fixed
heading when it is not drawn (spread 0), each moved to the nearest heading at least
EVAL_MARGIN_DEG from every heading along which the flight would be an evaluation
flight turned about the thermal's centre (see validation_headings); so validation
never flies an evaluation flight (tests/test_selection_rule.py). The policies and
their mean validation R (J/kg) are saved as ``selection/chunk_NNNN.npz`` before that
chunk's checkpoint, so a resumed run has every snapshot. The kept policy of an agent
is its snapshot with the highest validation R: the paper's "the one that maximizes
... R is selected" (section 2.3.4), applied to the chunks of a seed as well as to
the seeds (a choice, docs/study.md, Snapshot and seed selection; the evaluation
starts are never used to choose).
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import jax
import numpy as np

import agents
from sweeps.distributed import is_main, to_host
from sweeps.recipe import flight_env
from sweeps.spec import EVAL_STARTS, S0_TRAIN_START, AgentSpec, StudySpec, eval_params
from sweeps.stages.fly import RolloutBatch, fly
from sweeps.storage.atomic import atomic_path

SELECTION = "selection"


#: Least angle (deg) between a validation heading and any heading along which the
#: validation flight is an evaluation flight turned about the thermal's centre.
#: 5 deg is five times the 1 deg within which two such flights are taken for one
#: (tests/test_selection_rule.py); small enough that the headings of every preset
#: (spread 180 deg, 8 or 16 headings: 22.5 or 11.25 deg off those) do not move, so
#: runs made before the rule validate as they did, and that with a fixed heading
#: the pair of validation flights stays within 5 deg of the trained one.
EVAL_MARGIN_DEG = 5.0


def _wrap(deg):
    """Angles (deg) into [-180, 180), rounded to 1e-9 deg (exact ties stay ties)."""
    return np.round((np.asarray(deg, float) + 180.0) % 360.0 - 180.0, 9)


def eval_equivalent_headings(start) -> np.ndarray:
    """Headings (deg, [-180, 180)) along which a flight from ``start`` (m) is an
    evaluation flight turned about the thermal's centre (0, 0): turned by minus
    its heading, it starts at the start's bearing minus the heading and heads +x,
    as the evaluation flights do; so: its bearing minus theirs."""
    own = math.degrees(math.atan2(start[1], start[0]))
    theirs = np.degrees([math.atan2(y, x) for x, y in EVAL_STARTS])
    return np.unique(_wrap(own - theirs))


def _allowed(h: np.ndarray, marks: np.ndarray) -> np.ndarray:
    """Whether each heading of ``h`` (deg) is EVAL_MARGIN_DEG or more from every
    heading of ``marks`` (deg, already repeated over the turns)."""
    return np.min(np.abs(h[:, None] - marks), axis=1) >= EVAL_MARGIN_DEG - 1e-9


@functools.lru_cache(maxsize=256)
def _targets(start: tuple[float, float], half: float) -> tuple[np.ndarray, ...]:
    """(marks over three turns, the allowed headings a disallowed one may move
    to, in the tie order: nearer 0 first, then the positive). Those are the ends of
    the allowed stretches within +-``half`` when there are any, else outside."""
    m = EVAL_MARGIN_DEG
    marks = (eval_equivalent_headings(start)[:, None]
             + 360.0 * np.arange(-1, 2)).ravel()
    ends = np.concatenate([marks - m, marks + m, [-half, half]])
    ends = ends[_allowed(ends, marks)]
    inside = ends[np.abs(ends) <= half + 1e-9]
    pool = inside if inside.size else ends
    return marks, pool[np.lexsort((-pool, np.abs(pool)))]


def _nearest_allowed(even: np.ndarray, start, half: float) -> np.ndarray:
    """Each heading of ``even`` (deg) moved to the nearest one at least
    EVAL_MARGIN_DEG from every eval_equivalent_headings(start), within +-``half``
    when one is; ties go to the one nearer 0, then the positive."""
    marks, pool = _targets(tuple(map(float, start)), float(half))
    gap = np.round(np.abs(even[:, None] - pool), 9)
    keep = _allowed(even, marks) & (np.abs(even) <= half + 1e-9)
    return np.where(keep, even, pool[np.argmin(gap, axis=1)])


def validation_headings(spread_deg: float, n: int, start=S0_TRAIN_START
                        ) -> np.ndarray:
    """Headings (rad) of the validation flights from ``start`` (m).

    ``n`` headings spread evenly over +-``spread_deg`` (the centres of n equal
    parts), or, with a fixed heading (spread 0), the pair +-EVAL_MARGIN_DEG; each
    then moved to the nearest heading at least EVAL_MARGIN_DEG from every
    eval_equivalent_headings(start), within the drawn range when one is there. So
    no validation flight is an evaluation flight, the ones that were not stay as
    they were, and the others move the least (the flown headings are as close to
    the drawn ones as the margin lets them be).
    """
    if spread_deg == 0.0:
        even, half = np.array([-EVAL_MARGIN_DEG, EVAL_MARGIN_DEG]), EVAL_MARGIN_DEG
    else:
        even = 2.0 * spread_deg / n * (np.arange(n) + 0.5 - n / 2.0)
        half = float(spread_deg)
    return np.radians(_nearest_allowed(even, start, half))


def validation_batch(spec: StudySpec, table: list[AgentSpec]) -> RolloutBatch:
    """Every agent's validation flights, agent-major."""
    batch = RolloutBatch()
    for i, agent in enumerate(table):
        for heading in validation_headings(spec.train_heading_spread_deg,
                                           spec.validation_headings,
                                           agent.train_start):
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


def snapshot_chunks(n_chunks: int, rule: str = "best") -> range:
    """The chunks whose snapshots ``rule`` (StudySpec.snapshot) can keep, so the
    ones validated and saved: every chunk for "best", the final one for "last"
    (validating the others would cost about 15 % of a real-air chunk for R
    that no rule reads)."""
    return range(n_chunks - 1, n_chunks) if rule == "last" else range(n_chunks)


def kept_policies(run_path: Path, n_chunks: int, like, rule: str = "best"):
    """(policy batch, kept chunk (n,), its validation R (n,)) over the snapshots
    of snapshot_chunks(n_chunks, rule).

    ``like``: a policy batch with the snapshots' structure (e.g. the final one).
    ``rule`` (StudySpec.snapshot): "best" keeps the highest validation R, ties
    the later chunk; "last" keeps the final chunk.
    """
    treedef = jax.tree.structure(agents.policy_of(like))
    chunks = snapshot_chunks(n_chunks, rule)
    files = [np.load(_file(run_path, k)) for k in chunks]
    returns = np.stack([f["validation_R"] for f in files])  # (chunks, agents)
    best = len(files) - 1 - np.argmax(returns[::-1], axis=0)  # ties: the later
    kept = np.asarray(chunks)[best]
    agents_ix = np.arange(returns.shape[1])
    leaves = []
    for j in range(treedef.num_leaves):
        stacked = np.stack([f[f"leaf_{j}"] for f in files])  # (chunks, agents, ...)
        leaves.append(stacked[best, agents_ix])
    policy = jax.tree.unflatten(treedef, leaves)
    return policy, kept, returns[best, agents_ix]


def with_selection(rows: list[dict], chosen: dict) -> list[dict]:
    """Add each agent's kept chunk and validation R (``chosen``, as saved with
    the policies) to its rows, in place; returns ``rows``."""
    for r in rows:
        r["kept_chunk"] = chosen["kept_chunk"][r["agent"]]
        r["validation_R"] = chosen["validation_R"][r["agent"]]
    return rows
