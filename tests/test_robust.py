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
    # docs/robust-run's turbulence was drawn before the modes' log-k bands
    (["robust", "T/run", "--optimum-from", "R/docs/robust-run", "--out", "T/new"],
     ["'turbulence-light' flew air version 1", "version 2",
      "--own-optimum turbulence-light,turbulence-moderate"]),
    (["robust", "T/run", "--beside", "R/docs/robust-run", "--out", "T/new"],
     ["--beside", "air version 1", "--conditions without"]),
])
def test_bad_input_is_one_line_exit_2_and_writes_nothing(tiny_run, tmp_path, capsys,
                                                         argv, needles):
    (tmp_path / "empty").mkdir()
    run = tmp_path / "run"
    run.symlink_to(tiny_run, target_is_directory=True)
    before = sorted(p.name for p in tmp_path.rglob("*"))
    root = Path(__file__).resolve().parents[1]
    argv = [a.replace("T/", f"{tmp_path}/").replace("R/", f"{root}/") for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("glider-sweep: error: ")
    for needle in needles:
        assert needle.replace("T/", f"{tmp_path}/") in err, (needle, err)
    assert sorted(p.name for p in tmp_path.rglob("*")) == before


@pytest.mark.slow
def test_robust_command_end_to_end(tiny_run, tmp_path):
    """Three conditions (the paper's air, Gedeon, cue noise) on the tiny run's
    agents: every agent, B3 and B2 flown from the eight starts; the paper
    condition's agent rows equal the study's own flights; a resume redoes
    nothing."""
    from sweeps.storage.results import read_csv

    out = tmp_path / "rob"
    assert main(["robust", str(tiny_run), "--conditions", "gedeon,noise-low",
                 "--restarts", "1", "--iterations", "2", "--fine-iterations", "1",
                 "--out", str(out)]) == 0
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
    paper_opt = [r["R"] for r in opt if r["condition"] == "paper"]
    noise_opt = [r["R"] for r in opt if r["condition"] == "noise-low"]
    assert paper_opt == noise_opt  # the same air, the same bound
    report = (out / "report.md").read_text()
    assert "## S5: robustness in real air" in report and "gedeon" in report
    assert (out / "robust.png").read_bytes()[:4] == b"\x89PNG"
    mtimes = {p: p.stat().st_mtime_ns for p in (out / "conditions").iterdir()}
    assert main(["robust", "--resume", str(out)]) == 0
    assert {p: p.stat().st_mtime_ns for p in (out / "conditions").iterdir()} == mtimes
