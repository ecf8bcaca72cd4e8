"""The rollouts of S0-S4 (STUDY.md): which cues are live and what the rest show."""

from __future__ import annotations

import numpy as np

from glider_jax import CUE_NAMES, cue_mask_from_names, make_env_params
from sweeps.spec import ALL_CUES, EVAL_STARTS, FIXED_CHOICES, AgentSpec
from sweeps.stages.fly import RolloutBatch

#: S3's pairs: tau + X and a_w + X for every other cue X (tau + a_w once).
PAIR_ANCHORS = ("tau", "a_w")
ALL_STARTS = tuple(range(len(EVAL_STARTS)))


def eval_params(start, live: tuple[str, ...], fixed: np.ndarray | None = None):
    """EnvParams for an evaluation flight from ``start`` with ``live`` cues."""
    return make_env_params(start_x=start[0], start_y=start[1],
                           cue_mask=cue_mask_from_names(live),
                           cue_fixed=np.zeros(len(CUE_NAMES)) if fixed is None
                           else fixed)


def _label(live: tuple[str, ...]) -> str:
    return "all" if tuple(live) == ALL_CUES else "+".join(live)


def own_cue_flights(table: list[AgentSpec], indices, stage: str,
                    starts=ALL_STARTS) -> RolloutBatch:
    """Each listed agent from the evaluation starts (indices into EVAL_STARTS),
    with the cues it was trained on."""
    batch = RolloutBatch()
    for a in indices:
        for s in starts:
            start = EVAL_STARTS[s]
            batch.add(a, eval_params(start, table[a].cues), stage=stage,
                      cues_live=_label(table[a].cues), held_cue="",
                      fixed_choice="live", eval_start=s,
                      eval_start_x=start[0], eval_start_y=start[1])
    return batch


def _held(batch, agent, live, candidates, s, k, stage, held=""):
    """All cues not in ``live`` show candidate k of start s."""
    fixed = candidates[s, :, k]
    start = EVAL_STARTS[s]
    batch.add(agent, eval_params(start, live, fixed), stage=stage,
              cues_live=_label(live) if live else "none", held_cue=held,
              fixed_choice=FIXED_CHOICES[k], eval_start=s,
              eval_start_x=start[0], eval_start_y=start[1])


def s3_pairs() -> list[tuple[str, str]]:
    """(anchor, other) pairs of S3: tau + X, then a_w + X, without repeats."""
    pairs = []
    for anchor in PAIR_ANCHORS:
        for other in CUE_NAMES:
            pair = tuple(sorted((anchor, other), key=CUE_NAMES.index))
            if other != anchor and pair not in pairs:
                pairs.append(pair)
    return pairs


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
