"""The rollouts of S0-S4 (docs/study.md, S0-S4): which cues are live and what the
rest show."""

from __future__ import annotations

import numpy as np

from glider_jax import CUE_NAMES
from sweeps.spec import (
    EVAL_STARTS,
    FIXED_CHOICES,
    AgentSpec,
    cue_label,
    eval_params,
    s3_pairs,
)
from sweeps.stages.fly import RolloutBatch, cue_candidates, flight_labels, merge

ALL_STARTS = tuple(range(len(EVAL_STARTS)))


def own_cue_flights(table: list[AgentSpec], indices, stage: str,
                    starts=ALL_STARTS) -> RolloutBatch:
    """Each listed agent from the evaluation starts (indices into EVAL_STARTS),
    with the cues it was trained on."""
    batch = RolloutBatch()
    for a in indices:
        for s in starts:
            start = EVAL_STARTS[s]
            batch.add(a, eval_params(start, table[a].cues),
                      **flight_labels(stage, cue_label(table[a].cues), s, start))
    return batch


def own_flights(table: list[AgentSpec], starts=ALL_STARTS) -> RolloutBatch:
    """S0 and S4: S0's agents, then S4's, with their own cues, as one batch."""
    s0 = [i for i, a in enumerate(table) if a.group == "S0"]
    s4 = [i for i, a in enumerate(table) if a.group == "S4"]
    return merge(own_cue_flights(table, s0, "S0", starts),
                 own_cue_flights(table, s4, "S4", starts))


def candidate_table(reference: dict, starts=ALL_STARTS) -> np.ndarray:
    """(8 starts, 12 cues, 5 choices): the fixed-value candidates of each listed
    start from the reference flight from it (stages.fly.trajectories, one flight
    per listed start, in order); zeros at starts not listed."""
    out = np.zeros((len(EVAL_STARTS), reference["obs"].shape[-1],
                    len(FIXED_CHOICES)))
    for i, s in enumerate(starts):
        out[s] = cue_candidates(reference["obs"][i], reference["valid"][i])
    return out


def _held(batch: RolloutBatch, agent: int, live: tuple[str, ...],
          candidates: np.ndarray, s: int, k: int, stage: str, held: str = "") -> None:
    """All cues not in ``live`` show candidate k of start s."""
    fixed = candidates[s, :, k]
    start = EVAL_STARTS[s]
    batch.add(agent, eval_params(start, live, fixed),
              **flight_labels(stage, cue_label(live), s, start, held_cue=held,
                              fixed_choice=FIXED_CHOICES[k]))


def masking_flights(agent: int, candidates: np.ndarray,
                    starts=ALL_STARTS) -> RolloutBatch:
    """S1 (one cue held), S2 (one cue live, incl. all held), S3 (pairs live).

    candidates (8 starts, 12 cues, 5 choices) in observation units; only the
    listed starts (indices into EVAL_STARTS) are flown.
    """
    batch = RolloutBatch()
    for s in starts:
        for k in range(len(FIXED_CHOICES)):
            for cue in CUE_NAMES:
                live = tuple(n for n in CUE_NAMES if n != cue)
                _held(batch, agent, live, candidates, s, k, "S1", held=cue)
            _held(batch, agent, (), candidates, s, k, "S2")
            for cue in CUE_NAMES:
                _held(batch, agent, (cue,), candidates, s, k, "S2")
            for pair in s3_pairs():
                _held(batch, agent, pair, candidates, s, k, "S3")
    return batch
