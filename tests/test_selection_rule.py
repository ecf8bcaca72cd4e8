"""Which snapshot and which seed the study keeps, and where it validates them.

- sweeps.stages.select keeps each agent's snapshot with the highest validation R,
  ties to the later chunk: checked on a validation table written by hand, with
  the expected choice written by hand beside it;
- aggregate.best_s0_agent picks the S0 seed with the highest validation R, ties
  to the lower index (hand-written rows);
- on the tiny run, the training stage's save step keeps a non-final chunk when
  the validation table says so (the run's own snapshots, their validation R
  rewritten on a copy; nothing is retrained);
- the validation flights are never the evaluation flights: with the updraft
  centred at the origin a flight is fixed, up to a rotation about the centre, by
  its distance from the centre and its heading relative to the bearing from the
  centre, and no validation flight shares both with an evaluation flight; for
  every allowed heading spread (a fine grid, and draws off it), every number of
  headings and every training start, each validation start turned by minus its
  heading is at least the documented margin (and 1 deg) from every evaluation
  start, the headings stay near the drawn range, and the ones that were clear of
  the evaluation flights before the rule are where they were.
"""

from __future__ import annotations

import functools
import math
import shutil

import jax
import numpy as np
import pytest

from agents.evaluate import Policy
from agents.spaces import Scaling
from sweeps.analysis import aggregate
from sweeps.spec import (
    EVAL_STARTS,
    MAX_VALIDATION_HEADINGS,
    PRESETS,
    S0_TRAIN_START,
    S4_TRAIN_STARTS,
    preset,
)
from sweeps.stages import select as selection
from sweeps.stages.mask import own_cue_flights

#: Validation R (J/kg), chunks x agents, and the snapshot to keep, by hand: the
#: highest R of each column, the later chunk on a tie.
VALIDATION_R = np.array([
    [900.0, 100.0, 500.0, 200.0, -50.0],
    [300.0, 800.0, 500.0, 200.0, -40.0],
    [400.0, 200.0, 100.0, 200.0, -60.0],
])
KEPT_BY_HAND = [0, 1, 1, 2, 1]


class _TableValidator:
    """Stands in for selection.Validator: returns row k of a table at chunk k."""

    def __init__(self, table):
        self.table, self.calls = table, 0

    def returns(self, policy):
        out = self.table[self.calls]
        self.calls += 1
        return out


def _policy(chunk: int, n_agents: int) -> Policy:
    """A fake policy batch whose every leaf encodes (chunk, agent)."""
    tag = 10.0 * chunk + np.arange(n_agents, dtype=np.float32)
    actor = {"params": {"w": np.repeat(tag[:, None, None], 6, 1).repeat(2, 2),
                        "b": tag[:, None] + np.zeros((1, 3), np.float32)}}
    ones = np.ones((n_agents, 2), np.float32)
    return Policy(actor=actor, scaling=Scaling(ones * chunk, ones, -ones, ones))


def test_kept_snapshot_on_a_hand_written_table(tmp_path):
    n_chunks, n_agents = VALIDATION_R.shape
    validator = _TableValidator(VALIDATION_R)
    for k in range(n_chunks):
        selection.save_snapshot(tmp_path, k, _policy(k, n_agents), validator)
    policy, kept, val = selection.kept_policies(tmp_path, n_chunks,
                                                _policy(0, n_agents))
    assert kept.tolist() == KEPT_BY_HAND
    np.testing.assert_array_equal(val, [900.0, 800.0, 500.0, 200.0, -40.0])
    w = np.asarray(policy.actor["params"]["w"])[:, 0, 0]
    np.testing.assert_array_equal(w, 10.0 * np.array(KEPT_BY_HAND) + np.arange(5))
    np.testing.assert_array_equal(np.asarray(policy.scaling.obs_offset)[:, 0],
                                  KEPT_BY_HAND)


def test_the_last_rule_keeps_the_final_chunk_whatever_it_scored(tmp_path):
    """StudySpec.snapshot "last" (the real-air preset's): only the final chunk is
    validated, and every agent keeps its policy and reports its validation R."""
    n_chunks, n_agents = VALIDATION_R.shape
    assert list(selection.snapshot_chunks(n_chunks, "last")) == [n_chunks - 1]
    assert list(selection.snapshot_chunks(n_chunks)) == list(range(n_chunks))
    # as train_stage does: only the final chunk is validated and saved
    validator = _TableValidator(VALIDATION_R[-1:])
    selection.save_snapshot(tmp_path, n_chunks - 1, _policy(n_chunks - 1, n_agents),
                            validator)
    assert sorted(p.name for p in (tmp_path / "selection").iterdir()) == [
        f"chunk_{n_chunks - 1:04d}.npz"]
    policy, kept, val = selection.kept_policies(tmp_path, n_chunks,
                                                _policy(0, n_agents), "last")
    assert kept.tolist() == [n_chunks - 1] * n_agents
    np.testing.assert_array_equal(val, np.asarray(VALIDATION_R)[-1])
    w = np.asarray(policy.actor["params"]["w"])[:, 0, 0]
    np.testing.assert_array_equal(w, 10.0 * (n_chunks - 1) + np.arange(n_agents))


def _row(agent: int, validation_r: float, stage: str = "S0") -> dict:
    return {"stage": stage, "agent": agent, "validation_R": validation_r}


@pytest.mark.parametrize(("rows", "best"), [
    ([_row(0, 10.0), _row(1, 30.0), _row(2, 20.0)], 1),
    ([_row(0, 30.0), _row(1, 30.0), _row(2, 20.0)], 0),  # tie: the lower index
    ([_row(2, 30.0), _row(1, 30.0), _row(0, 5.0)], 1),  # whatever the row order
    ([_row(0, 1.0), _row(1, 2.0), _row(5, 99.0, "S4")], 1),  # S0 rows only
])
def test_best_s0_seed_by_hand(rows, best):
    assert aggregate.best_s0_agent(rows) == best


#: The tiny run's four agents over its three chunks, and the choice by hand.
TINY_VALIDATION_R = np.array([
    [900.0, 100.0, 500.0, 200.0, 50.0, 700.0],
    [300.0, 800.0, 500.0, 200.0, 60.0, 100.0],
    [400.0, 200.0, 100.0, 200.0, 40.0, 300.0],
])
TINY_KEPT_BY_HAND = [0, 1, 1, 2, 1, 0]


def test_training_stage_saves_a_non_final_kept_chunk(tiny_run, tmp_path):
    """The train stage re-entered on a copy of the tiny run (every chunk done,
    the agents/ folder removed, the snapshots' validation R rewritten): the saved
    policies are the chosen chunks' snapshots, not the final state."""
    from sweeps import study
    from sweeps.recipe import td3_config
    from sweeps.storage.policies import load_policies, read_selection
    from sweeps.storage.rundir import RunDir
    from sweeps.storage.schema import CHECKPOINTS

    spec = preset("tiny")
    n_chunks = spec.total_steps // spec.chunk_steps
    assert TINY_VALIDATION_R.shape == (n_chunks, len(spec.agents()))
    run = tmp_path / "run"
    last = f"chunk_{n_chunks - 1:04d}"
    shutil.copytree(tiny_run / CHECKPOINTS / last, run / CHECKPOINTS / last)
    shutil.copytree(tiny_run / selection.SELECTION, run / selection.SELECTION)
    snaps = []
    for k in range(n_chunks):
        path = run / selection.SELECTION / f"chunk_{k:04d}.npz"
        data = dict(np.load(path))
        data["validation_R"] = TINY_VALIDATION_R[k]
        np.savez(path, **data)
        snaps.append(data)
    study.train_stage(RunDir(run, {"stage_seconds": {}, "stages_done": []}), spec, None)
    chosen = read_selection(run / study.AGENTS)
    assert chosen["kept_chunk"] == TINY_KEPT_BY_HAND
    np.testing.assert_array_equal(chosen["validation_R"],
                                  [900, 800, 500, 200, 60, 700])
    policy, _, _ = load_policies(run / study.AGENTS, td3_config)
    leaves = [np.asarray(x) for x in jax.tree.leaves(policy)]
    for a, k in enumerate(TINY_KEPT_BY_HAND):
        for j, leaf in enumerate(leaves):
            np.testing.assert_array_equal(leaf[a], snaps[k][f"leaf_{j}"][a])
    # Control: the first chunk's actor is not the final one (training moved it).
    kernel = [j for j, x in enumerate(leaves) if x.ndim == 3]
    assert any(not np.array_equal(snaps[0][f"leaf_{j}"][0],
                                  snaps[n_chunks - 1][f"leaf_{j}"][0])
               for j in kernel)


def _relative_pose(x: float, y: float, heading: float) -> tuple[float, float]:
    """(distance from the updraft centre m, heading - bearing from the centre
    deg in (-180, 180]) of a flight starting at (x, y) heading `heading` rad."""
    rel = math.degrees(heading - math.atan2(y, x))
    rel = (rel + 180.0) % 360.0 - 180.0
    return math.hypot(x, y), rel if rel != -180.0 else 180.0


def _angle_gap(a: float, b: float) -> float:
    return abs((a - b + 180.0) % 360.0 - 180.0)


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_validation_flights_are_never_evaluation_flights(name):
    """Each preset's validation flights (from sweeps.stages.select's own batch) vs
    its evaluation flights (sweeps.stages.mask's): none shares distance and
    relative heading; the closest is half a validation spacing away."""
    spec = PRESETS[name]
    assert spec.train_heading_spread_deg > 0.0
    table = spec.agents()
    val = selection.validation_batch(spec, table).params
    ev = own_cue_flights(table, range(len(table)), "S0", spec.eval_starts).params
    assert len(val) == len(table) * spec.validation_headings
    eval_poses = {_relative_pose(float(p.start_x), float(p.start_y),
                                 float(p.start_heading)) for p in ev}
    assert {round(d, 6) for d, _ in eval_poses} == {round(50 * math.sqrt(2), 6)}
    gaps = []
    for p in val:
        d, rel = _relative_pose(float(p.start_x), float(p.start_y),
                                float(p.start_heading))
        for d_e, rel_e in eval_poses:
            if abs(d - d_e) < 1e-6:
                gaps.append(_angle_gap(rel, rel_e))
    # Evaluation flights sit at multiples of 45 deg; validation headings at odd
    # multiples of half their spacing (spread 180 deg: 360 / n / 2, 11.25 deg
    # for 16 headings), which no multiple of 45 deg is for n = 8 or 16.
    half_spacing = 180.0 / spec.validation_headings
    assert spec.validation_headings in (8, 16)
    assert gaps and min(gaps) == pytest.approx(half_spacing, abs=1e-6)
    # The evaluation flights head along +x from the eight starts.
    assert all(float(p.start_heading) == 0.0 for p in ev)
    assert {(float(p.start_x), float(p.start_y)) for p in ev} == {
        EVAL_STARTS[s] for s in spec.eval_starts}


def test_validation_headings_field():
    """StudySpec.validation_headings: range-checked with the field named; a spec
    saved before the field validates along the 8 headings its run used, and the
    validation batch holds that many flights per agent, evenly spread."""
    from sweeps.spec import StudySpec
    from sweeps.storage.schema import migrate_spec

    spec = PRESETS["tiny"]
    for bad in (0, 65):
        with pytest.raises(ValueError,
                           match=f"validation_headings = {bad} is out of range"):
            StudySpec(**{**spec.__dict__, "validation_headings": bad})
    old = spec.to_dict()
    del old["validation_headings"]
    legacy = StudySpec.from_dict(migrate_spec(old, version=1))  # a schema-1 run
    assert legacy.validation_headings == 8
    for s in (spec, legacy):
        table = s.agents()
        batch = selection.validation_batch(s, table).params
        assert len(batch) == len(table) * s.validation_headings
        headings = np.degrees(selection.validation_headings(
            s.train_heading_spread_deg, s.validation_headings))
        np.testing.assert_allclose(np.diff(headings), 360.0 / s.validation_headings)
        assert headings.mean() == pytest.approx(0.0, abs=1e-9)


#: The spreads checked (deg): every allowed value on a 1 deg grid, the ones
#: between the evaluation rotations' multiples (22.5, 67.5, ...), the spreads the
#: issue named (72, 120), a few near 0 and near the margin, and draws off the grid.
SPREADS = np.unique(np.concatenate([
    np.arange(0.0, 181.0), 22.5 * np.arange(1, 9), [72.0, 120.0],
    [1e-3, 0.5, 4.999, 5.0, 5.001, 44.999, 45.001],
    np.random.default_rng(25).uniform(0.0, 180.0, 40)]))
#: The training starts of the spec (S0's and S4's), once each.
TRAIN_STARTS = sorted({S0_TRAIN_START, *S4_TRAIN_STARTS})
#: Evaluation-start positions (m), and their distance from the centre.
EVAL_XY = np.array(EVAL_STARTS)
EVAL_RADIUS = 50.0 * math.sqrt(2.0)


def _turned_back(start, headings: np.ndarray) -> np.ndarray:
    """Each flight's start (m) turned about the centre by minus its heading
    (rad): where the same flight starts when it heads +x, (n, 2)."""
    c, s = np.cos(-headings), np.sin(-headings)
    x, y = start
    return np.stack([c * x - s * y, s * x + c * y], axis=1)


def _gap_to_eval_deg(points: np.ndarray) -> np.ndarray:
    """Angle (deg) about the centre from each point to the nearest evaluation
    start; the points lie on the evaluation starts' circle."""
    np.testing.assert_allclose(np.hypot(*points.T), EVAL_RADIUS, rtol=1e-12)
    cross = points[:, None, 0] * EVAL_XY[None, :, 1] - (
        points[:, None, 1] * EVAL_XY[None, :, 0])
    dot = points @ EVAL_XY.T
    return np.degrees(np.abs(np.arctan2(cross, dot))).min(axis=1)


def _all_headings(start) -> tuple[np.ndarray, list]:
    """The validation headings (rad) of every spread of SPREADS and every number
    1..MAX_VALIDATION_HEADINGS from ``start``, concatenated, and per config
    (spread, n, headings)."""
    configs = [(float(s), n, selection.validation_headings(float(s), n, start))
               for s in SPREADS for n in range(1, MAX_VALIDATION_HEADINGS + 1)]
    return np.concatenate([h for *_, h in configs]), configs


@pytest.mark.parametrize("start", TRAIN_STARTS)
def test_no_validation_flight_is_an_evaluation_flight(start):
    """Every spread x every number of headings: each validation flight, turned
    to head +x, starts at least the margin (>= 1 deg) from every evaluation
    start; n flights (2 with a fixed heading)."""
    assert math.hypot(*start) == pytest.approx(EVAL_RADIUS)
    everything, configs = _all_headings(start)
    gaps = _gap_to_eval_deg(_turned_back(start, everything))
    assert selection.EVAL_MARGIN_DEG >= 1.0
    assert gaps.min() >= selection.EVAL_MARGIN_DEG - 1e-6
    for spread, n, headings in configs:
        assert len(headings) == (2 if spread == 0.0 else n)
    # Control: the old rule (n even headings, [0] at spread 0) flew evaluation
    # flights, which this check sees.
    old = np.concatenate([np.zeros(1), _even_deg(120.0, 3)])
    assert _gap_to_eval_deg(_turned_back(start, np.radians(old))).min() < 1e-6


def _even_deg(spread: float, n: int) -> np.ndarray:
    """n headings (deg) evenly over +-spread: the centres of n equal parts."""
    return -spread + 2.0 * spread / n * (np.arange(n) + 0.5)


#: A fine grid of headings (deg) for the brute-force nearest allowed heading.
FINE = np.arange(-180.0, 180.0, 0.01)


@functools.cache
def _fine_allowed(start) -> np.ndarray:
    """Whether each heading of FINE from ``start`` is the margin or more from
    every evaluation flight."""
    gaps = _gap_to_eval_deg(_turned_back(start, np.radians(FINE)))
    return gaps >= selection.EVAL_MARGIN_DEG - 1e-9


def _brute_force_gap(start, even_deg: np.ndarray, half: float) -> np.ndarray:
    """Distance (deg) from each heading to the nearest allowed heading of FINE,
    within +-half if there is one there (else anywhere)."""
    ok = _fine_allowed(start)
    inside = ok & (np.abs(FINE) <= half + 1e-9)
    pool = FINE[inside] if inside.any() else FINE[ok]
    return np.abs(even_deg[:, None] - pool).min(axis=1)


@pytest.mark.parametrize("start", [*TRAIN_STARTS, (70.0, 10.0)])
@pytest.mark.parametrize("spread", [0.0, 0.5, 3.0, 7.0, 22.5, 44.0, 45.0, 46.0,
                                    72.0, 90.0, 120.0, 135.0, 160.0, 180.0])
def test_validation_headings_stay_near_the_drawn_ones(start, spread):
    """Each heading is the even heading of the drawn range (with a fixed one, of
    +-margin) where that is clear of the evaluation flights, else the nearest
    clear one, within the range when it holds one; so from the spec's starts all
    lie within +-max(spread, margin), symmetric about +x for even n. (70, 10) is
    on the evaluation circle at a bearing off the 45 deg lattice."""
    margin = selection.EVAL_MARGIN_DEG
    half = spread or margin
    for n in (1, 2, 3, 5, 8, 16, 17, 33, 64):
        got = np.degrees(selection.validation_headings(spread, n, start))
        even = _even_deg(spread, n) if spread else np.array([-margin, margin])
        moved, best = np.abs(got - even), _brute_force_gap(start, even, half)
        assert np.all(moved <= best + 1e-9), (n, got, even)  # none nearer
        assert np.all(moved >= best - 0.011), (n, got, even)  # FINE's step
        gap = _gap_to_eval_deg(_turned_back(start, np.radians(even)))
        clear = gap >= margin - 1e-9
        np.testing.assert_allclose(got[clear], even[clear], atol=1e-9)
        if start in TRAIN_STARTS:
            assert np.all(np.abs(got) <= max(spread, margin) + 1e-9), (n, got)
            if n % 2 == 0 or spread == 0.0:
                np.testing.assert_allclose(np.sort(got), -np.sort(got)[::-1],
                                           atol=1e-9)


@pytest.mark.parametrize(("spread", "n"), [(0.0, 16), (72.0, 8), (120.0, 3),
                                           (90.0, 4), (45.0, 1), (180.0, 64)])
def test_validation_batch_flies_no_evaluation_flight(spread, n):
    """The flights sweeps.stages.select builds (S0 and every S4 training start):
    each agent's from its own start, none an evaluation flight turned."""
    import dataclasses

    spec = dataclasses.replace(PRESETS["tiny"], train_heading_spread_deg=spread,
                               validation_headings=n,
                               s4_train_starts=S4_TRAIN_STARTS)
    table = spec.agents()
    batch = selection.validation_batch(spec, table)
    per_agent = 2 if spread == 0.0 else n
    assert len(batch) == len(table) * per_agent
    for k, p in enumerate(batch.params):
        start = table[batch.agent_index[k]].train_start
        assert (float(p.start_x), float(p.start_y)) == start
        assert float(p.start_heading_spread) == 0.0
        turned = _turned_back(start, np.array([float(p.start_heading)]))
        assert _gap_to_eval_deg(turned)[0] >= selection.EVAL_MARGIN_DEG - 1e-4
