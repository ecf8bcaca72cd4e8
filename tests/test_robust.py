"""S5 (glider-sweep robust): the conditions, their shared random air, bad input,
and (slow) the command end to end on the tiny run."""

from __future__ import annotations

import json
from pathlib import Path

import jax
import numpy as np
import pytest

from glider_jax import GaussianUpdraft
from sweeps.analysis import robust as analysis
from sweeps.cli import main
from sweeps.spec import EVAL_STARTS, eval_params
from sweeps.stages import robust

DATA = Path(__file__).resolve().parent / "data"


def test_every_condition_changes_the_paper_task_and_validates():
    key = jax.random.PRNGKey(0)
    paper = eval_params(EVAL_STARTS[0], ("tau",))
    leaves = jax.tree.leaves(paper)
    assert robust.NAMES[0] == "paper"
    for c in robust.CONDITIONS:
        p = robust.condition_params(c, 0, ("tau",), key)
        same = (jax.tree.structure(p) == jax.tree.structure(paper) and all(
            np.array_equal(a, b) for a, b in zip(jax.tree.leaves(p), leaves,
                                                  strict=True)))
        assert same == (c.name == "paper"), c.name


def test_random_air_is_shared_by_every_pilot_from_a_start():
    """Turbulence: the same frozen field for two cue sets from start 3, another
    one from start 4."""
    c = next(c for c in robust.CONDITIONS if c.name == "turbulence-light")
    key = jax.random.PRNGKey(5)
    a = robust.condition_params(c, 3, ("tau",), key).updraft
    b = robust.condition_params(c, 3, ("tau", "V_w"), key).updraft
    d = robust.condition_params(c, 4, ("tau",), key).updraft
    assert np.array_equal(a.wavevector, b.wavevector)
    assert np.array_equal(a.amp_cos, b.amp_cos)
    assert not np.array_equal(a.wavevector, d.wavevector)
    assert isinstance(a.field, GaussianUpdraft)


def test_summary_ranks_and_collapse_on_hand_made_rows():
    """Two cue sets and the classical pilot in two conditions: the means,
    fractions, ranks and the collapse verdict, by hand."""
    rows = []
    values = {("a", "paper"): [100.0, 300.0], ("b", "paper"): [50.0, 50.0],
              ("a", "wind"): [10.0, 30.0], ("b", "wind"): [60.0, 40.0]}
    for (cues, cond), rs in values.items():
        for agent, r in enumerate(rs):  # one start per agent: agent mean = r
            rows.append({"agent_group": "S4", "agent_cues": cues, "stage": cond,
                         "agent": agent + (0 if cues == "a" else 10), "R": r})
    for cond, r in (("paper", 20.0), ("wind", 5.0)):
        rows.append({"agent_group": "B3", "agent_cues": "classical", "stage": cond,
                     "agent": -1, "R": r})
    optimum = {"paper": np.array([400.0]), "wind": np.array([200.0])}
    summary = analysis.table(rows, optimum, ("paper", "wind"))
    assert summary["a"]["paper"]["R"] == 200.0
    assert summary["a"]["paper"]["fraction"] == 0.5
    assert summary["a"]["wind"]["fraction"] == 0.1
    assert summary[analysis.CLASSICAL]["wind"]["R"] == 5.0
    assert analysis.ranks(summary, ("paper", "wind")) == {
        "paper": {"a": 1, "b": 2}, "wind": {"b": 1, "a": 2}}
    lines = analysis.verdicts(summary, ("paper", "wind"))
    assert "a: rank 1" in lines[0] and "collapses (below 50% of its paper " \
        "fraction) in wind" in lines[0]
    assert "b: rank 2" in lines[1] and "collapses nowhere" in lines[1]


def test_soaring_and_the_stress_case_on_hand_made_rows():
    """A cue set soars everywhere where its median agent keeps 0.6 of the
    optimum in every condition but the stress case, whatever it does there; a
    worst of 0.5996 does not round up to a pass."""
    conds = ("paper", "gedeon", "turbulence-moderate")
    optimum = {c: np.array([1000.0]) for c in conds}
    fractions = {"tau": {"paper": [0.9, 0.7, 0.1], "gedeon": [0.6, 0.65, 0.0],
                         "turbulence-moderate": [0.0, 0.0, 0.0]},
                 "tau+V_w": {"paper": [0.9] * 3, "gedeon": [0.5996] * 3,
                             "turbulence-moderate": [0.9] * 3},
                 "all": {"paper": [0.95] * 3, "gedeon": [0.8] * 3,
                         "turbulence-moderate": [0.2] * 3}}
    rows = [{"agent_group": "S4", "agent_cues": p, "stage": c, "agent": i,
             "R": f * 1000.0, "survived": f > 0.5}
            for p, by in fractions.items() for c, fs in by.items()
            for i, f in enumerate(fs)]
    rows += [{"agent_group": "B3", "agent_cues": "classical", "stage": c,
              "agent": -1, "R": 300.0, "survived": True} for c in conds]
    lines = analysis.soaring_section(analysis.agent_fractions(rows, optimum, conds),
                                     conds)
    text = "\n".join(lines)
    assert "| tau | 1 | 0.600 | gedeon | 0.650 | yes |" in text
    assert "| tau+V_w | 2 | 0.600 | gedeon | 0.750 | no |" in text
    assert "| all | 12 | 0.800 | gedeon | 0.875 | yes |" in text
    assert "The smallest cue sets that soar everywhere (1 cue): tau." in text
    # the paper's answer, in its order, for the sets flown (tau + a_w was not)
    assert ("here: worst tau+V_w 0.600 in gedeon; tau 0.600 in gedeon." in text)
    stress = "\n".join(analysis.stress_section(
        rows, analysis.table(rows, optimum, conds), conds))
    assert "| tau+V_w | 3 of 3 | 900 | 300 |" in stress
    assert "| tau | 0 of 3 | 0 | 300 |" in stress


def _old_robust_folder(path: Path) -> None:
    """A finished robust folder as S5 wrote it before the winds that replaced
    wind-2 and wind-4 and before air version 2: the manifest of the retired
    docs/robust-run (schema 1, no air_versions: version 1)."""
    from sweeps.storage.schema import MANIFEST

    path.mkdir()
    (path / MANIFEST).write_bytes(DATA.joinpath("schema1_robust_manifest.json")
                                  .read_bytes())


@pytest.mark.parametrize(("argv", "needles"), [
    (["robust", "T/empty", "--out", "T/new"], ["T/empty", "no complete saved"]),
    (["robust", "--out", "T/new"], ["RUN_DIR and --out DIR are required"]),
    (["robust", "T/run", "--conditions", "storm", "--out", "T/new"],
     ["--conditions 'storm'", "'storm'", "gedeon"]),
    (["robust", "T/run", "--restarts", "0", "--out", "T/new"],
     ["--restarts", "'0'", "integer >= 1"]),
    (["robust", "T/run", "--out", "T/run"], ["already exists"]),
    (["robust", "T/run", "--optimum-from", "T/run", "--out", "T/new"],
     ["--optimum-from", "not a robust folder"]),
    # a folder whose turbulence was drawn before the modes' log-k bands
    (["robust", "T/run", "--optimum-from", "T/old", "--conditions",
      "gedeon,turbulence-light,turbulence-moderate", "--out", "T/new"],
     ["'turbulence-light' flew air version 1", "version 2",
      "--own-optimum turbulence-light,turbulence-moderate"]),
    (["robust", "T/run", "--beside", "T/old", "--conditions",
      "turbulence-light", "--out", "T/new"],
     ["--beside", "air version 1", "--conditions without"]),
    # the winds that replaced wind-2 and wind-4 were never flown there
    (["robust", "T/run", "--optimum-from", "T/old", "--out", "T/new"],
     ["no condition 'lean-power'", "--own-optimum"]),
    (["robust", "T/run", "--reference-from", "T/old", "--out", "T/new"],
     ["--reference-from", "no condition 'lean-power'"]),
    (["robust", "T/run", "--reference-from", "T/old", "--optimum-from", "T/old",
      "--conditions", "gedeon", "--out", "T/new"],
     ["--reference-from", "with --optimum-from", "allowed: one of them"]),
])
def test_bad_input_is_one_line_exit_2_and_writes_nothing(tiny_run, tmp_path, capsys,
                                                         argv, needles):
    (tmp_path / "empty").mkdir()
    run = tmp_path / "run"
    run.symlink_to(tiny_run, target_is_directory=True)
    _old_robust_folder(tmp_path / "old")
    before = sorted(p.name for p in tmp_path.rglob("*"))
    argv = [a.replace("T/", f"{tmp_path}/") for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("glider-sweep: error: ")
    for needle in needles:
        assert needle.replace("T/", f"{tmp_path}/") in err, (needle, err)
    assert sorted(p.name for p in tmp_path.rglob("*")) == before


@pytest.mark.slow
def test_robust_command_end_to_end(tiny_run, tmp_path, monkeypatch):
    """Three conditions (the paper's air, Gedeon, cue noise) on the tiny run's
    agents: every agent, B3 and B2 flown from the eight starts; the paper
    condition's agent rows equal the study's own flights; the compiled code is
    dropped after each condition; a resume redoes nothing."""
    import jax

    from sweeps.storage.results import read_csv

    clears = []
    clear_caches = jax.clear_caches
    monkeypatch.setattr(jax, "clear_caches",
                        lambda: (clears.append(1), clear_caches())[1])
    out = tmp_path / "rob"
    assert main(["robust", str(tiny_run), "--conditions", "gedeon,noise-low",
                 "--restarts", "1", "--iterations", "2", "--fine-iterations", "1",
                 "--refine-windows", "50", "--out", str(out)]) == 0
    assert len(clears) == 3
    rows = read_csv(out / "robust.csv")
    n_agents = len(json.loads((tiny_run / "agents" / "agents.json").read_text())
                   ["agents"])
    assert len(rows) == 3 * (n_agents + 1) * len(EVAL_STARTS)
    study = {(r["agent"], r["eval_start"]): r["R"]
             for r in read_csv(tiny_run / "results.csv") if r["stage"] in
             ("S0", "S4")}
    for r in rows:
        if r["stage"] == "paper" and r["agent"] >= 0 and (
                r["agent"], r["eval_start"]) in study:
            assert r["R"] == pytest.approx(study[(r["agent"], r["eval_start"])],
                                           rel=1e-3, abs=0.05)
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary[analysis.CLASSICAL]) == {"paper", "gedeon", "noise-low"}
    opt = read_csv(out / "optimum.csv")
    paper = [r for r in opt if r["condition"] == "paper"]
    noise = [r for r in opt if r["condition"] == "noise-low"]
    # the same air: the same random-restart bound, and the paper's reference
    # bounds the noisy flights too
    assert [r["R_random"] for r in paper] == [r["R_random"] for r in noise]
    assert all(n["R"] >= p["R"] for p, n in zip(paper, noise, strict=True))
    for r in opt:  # the reference is the best of its sources
        sources = [r[c] for c in ("R_random", "R_warm", "R_flown", "R_refined")]
        assert r["R"] == max(sources) or r["condition"] == "noise-low"
        # the windows keep a change only where the exact R rises (the same
        # sequence scored in another compiled batch: float-level differences)
        assert r["R_refined"] >= r["R_warm"] - 1e-4 * abs(r["R_warm"]) - 0.01
        flown = [f["R"] for f in rows if f["stage"] == r["condition"]
                 and f["eval_start"] == r["eval_start"]]
        assert r["R_flown"] == pytest.approx(max(flown))
    report = (out / "report.md").read_text()
    assert "## S5: robustness in real air" in report and "gedeon" in report
    assert (out / "robust.png").read_bytes()[:4] == b"\x89PNG"
    mtimes = {p: p.stat().st_mtime_ns for p in (out / "conditions").iterdir()}
    assert main(["robust", "--resume", str(out)]) == 0
    assert {p: p.stat().st_mtime_ns for p in (out / "conditions").iterdir()} == mtimes
    assert len(clears) == 3  # nothing flown, nothing compiled to drop
    _reference_taken_whole(tiny_run, out, tmp_path / "taken", monkeypatch)


def _reference_taken_whole(tiny_run: Path, earlier: Path, out: Path,
                           monkeypatch) -> None:
    """--reference-from: the same agents in the same air fly the same flights,
    so the reference taken whole equals the one searched, and no B2 runs."""
    from sweeps.stages import robust as stage
    from sweeps.storage.results import read_csv

    def no_search(*args, **kwargs):
        raise AssertionError("B2 searched with --reference-from")

    monkeypatch.setattr(stage, "optimum_R", no_search)
    monkeypatch.setattr(stage, "warm_optimum", no_search)
    assert main(["robust", str(tiny_run), "--conditions", "gedeon,noise-low",
                 "--reference-from", str(earlier), "--out", str(out)]) == 0
    assert read_csv(out / "robust.csv") == read_csv(earlier / "robust.csv")
    for new, old in zip(read_csv(out / "optimum.csv"),
                        read_csv(earlier / "optimum.csv"), strict=True):
        assert new["R"] == new["R_reference"] == old["R"]
        assert new["R_random"] == old["R_random"]
        assert new["R_flown"] == old["R_flown"] and new["R_warm"] is None
    assert (json.loads((out / "summary.json").read_text())
            == json.loads((earlier / "summary.json").read_text()))
    assert f"taken whole from {earlier}" in (out / "report.md").read_text()
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["built_on"]["reference"] == str(earlier)


def _flight(start: int, group: str, r: float, nonfinite: bool = False) -> dict:
    return {"eval_start": start, "agent_group": group, "R": r,
            "nonfinite": nonfinite}


def test_warm_starts_seed_with_b3_and_the_best_agents_by_hand():
    """Start 0: B3 and four agents (one non-finite); start 1: B3 and one agent,
    padded with the best flight. Each flight's actions hold its row index."""
    rows = [_flight(0, "S4", 10.0), _flight(0, "S4", 50.0), _flight(0, "B3", 20.0),
            _flight(0, "S4", 900.0, nonfinite=True), _flight(0, "S4", 30.0),
            _flight(1, "S4", 5.0), _flight(1, "B3", 40.0)]
    actions = np.arange(len(rows), dtype=float)[:, None, None] * np.ones((1, 3, 2))
    actions /= 10.0
    seeds, best = robust.warm_starts(rows, actions, 2, agents_per_start=3)
    assert seeds.shape == (2, 4, 3, 2)
    assert np.round(seeds[0, :, 0, 0] * 10).tolist() == [2, 1, 4, 0]
    assert np.round(seeds[1, :, 0, 0] * 10).tolist() == [6, 5, 6, 6]
    assert best.tolist() == [50.0, 40.0]
    with pytest.raises(ValueError, match="start 2"):
        robust.warm_starts(rows, actions, 3)


def test_the_reference_is_at_least_every_source():
    random_R, warm_R, flown_R = (np.array([5.0, 1.0, 2.0]), np.array([1.0, 6.0, 2.0]),
                                 np.array([0.0, 2.0, 7.0]))
    assert robust.fair_optimum(random_R, warm_R, flown_R).tolist() == [5, 6, 7]
    refined = np.array([4.0, 6.5, np.nan])  # the windows' result; a NaN source loses
    assert robust.fair_optimum(random_R, warm_R, flown_R, refined).tolist() == [
        5, 6.5, 7]


def _classical_flights(name: str):
    """(condition params from starts 0 and 1, B3's rows, its actions) in ``name``."""
    condition = {c.name: c for c in robust.CONDITIONS}[name]
    key = robust.condition_key(0, name)
    rows, actions = robust.fly_classical(condition, key)
    params = [robust.condition_params(condition, s, (), key) for s in (0, 1)]
    return params, rows, actions


# turbulence: 196 s of the default suite under load, so behind the slow marker
@pytest.mark.parametrize("name", ["paper", pytest.param("turbulence-light",
                                                        marks=pytest.mark.slow)])
def test_a_flown_flight_replayed_open_loop_scores_its_R(name):
    """B3's flights from two starts, their actions replayed open loop by B2's
    exact scorer, give the flights' own R (the air is frozen per start); B2
    refuses seeds that are not one set per start, before it compiles."""
    from pilots.optimum import optimise_starts, rollout

    params, rows, actions = _classical_flights(name)
    for s in (0, 1):
        replayed, _ = rollout(params[s], jax.numpy.asarray(actions[s]))
        assert float(replayed) == pytest.approx(rows[s]["R"], rel=1e-4, abs=0.5)
    with pytest.raises(ValueError, match="one set per start"):
        optimise_starts(params, jax.random.PRNGKey(1), restarts=1, iterations=2,
                        fine_iterations=1, init_actions=actions[:3, None])


# B2's gradient compile: about 60 s of the default suite, so behind the slow marker
@pytest.mark.slow
@pytest.mark.parametrize("name", ["paper", "turbulence-light"])
def test_B2_warm_started_from_flown_flights_keeps_at_least_them(name):
    """B2 warm-started from B3's flights alone scores them as flown and keeps at
    least that."""
    from pilots.optimum import optimise_starts

    params, rows, actions = _classical_flights(name)
    result = optimise_starts(params, jax.random.PRNGKey(1), restarts=1,
                             iterations=2, fine_iterations=1,
                             init_actions=actions[:2, None])
    for s in (0, 1):
        # B2 keeps the best of what it scored, its seed included; the seed's
        # score in a batch of two starts differs from the flight's alone at
        # float level, and that grows chaotically in turbulence (seen: -0.8 of
        # 3,728 J/kg from start 0, +5.9 of 4,535 from start 1: 0.13 %)
        assert float(result.R[s]) >= float(result.init_R[s])
        assert float(result.init_R[s]) == pytest.approx(rows[s]["R"], rel=1e-2)
