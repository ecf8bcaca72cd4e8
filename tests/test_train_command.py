"""glider-sweep train (one cue set, no study) and the Python loaders of saved
agents (sweeps.load_agents, sweeps.flight_params)."""

from __future__ import annotations

import csv
import json

import jax
import numpy as np
import pytest

import agents
import sweeps
from glider_jax import NUM_CUES, GaussianUpdraft
from sweeps.cli import main
from sweeps.spec import EVAL_STARTS
from sweeps.storage.policies import read_spec
from sweeps.storage.results import read_csv


def test_load_agents_flies_the_saved_agents_as_the_study_did(tiny_run):
    """The README's three lines: the loaded agents, flown by agents.evaluate
    from evaluation start 0 with their own cues, give results.csv's R there."""
    policy, table = sweeps.load_agents(tiny_run)
    saved = json.loads((tiny_run / "agents" / "agents.json").read_text())["agents"]
    assert [a.__dict__ for a in table] == [{**a, "cues": tuple(a["cues"]),
                                            "train_start": tuple(a["train_start"])}
                                           for a in saved]
    params = sweeps.flight_params(table, start=EVAL_STARTS[0])
    env = sweeps.agent_env(tiny_run)  # the tiny preset's actors remember frames
    frames = read_spec(tiny_run / "agents").memory_frames
    assert frames > 0
    assert env.observation_space(env.default_params).shape == ((1 + frames)
                                                               * NUM_CUES,)
    got = agents.evaluate(policy, env, params, jax.random.PRNGKey(0),
                          episodes=1)[:, 0]
    study = {r["agent"]: r["R"] for r in read_csv(tiny_run / "results.csv")
             if r["stage"] in ("S0", "S4") and r["eval_start"] == 0}
    np.testing.assert_allclose(np.asarray(got), [study[a] for a in range(len(table))],
                               rtol=1e-3, atol=0.05)  # as test_sweeps' check
    # a custom updraft changes the flights (the fields reach the env)
    weak = sweeps.flight_params(table, start=EVAL_STARTS[0],
                                updraft=GaussianUpdraft(w0=2.0))
    other = agents.evaluate(policy, env, weak, jax.random.PRNGKey(0),
                            episodes=1)[:, 0]
    assert float(np.mean(other)) < float(np.mean(got)) - 50.0


def test_flight_params_refuses_a_bad_field(tiny_run):
    _, table = sweeps.load_agents(tiny_run)
    with pytest.raises(ValueError, match="start_altitude"):
        sweeps.flight_params(table, start_altitude=-5.0)


@pytest.mark.slow
def test_train_then_evaluate_one_cue_set(tmp_path, capsys):
    """Two tau + V_w agents trained (privileged critic, the default), then
    flown by evaluate from the eight starts; a resume of the finished run
    changes nothing."""
    run = tmp_path / "tv"
    assert main(["train", "--cues", "tau,V_w", "--seeds", "2", "--steps", "1000",
                 "--out", str(run)]) == 0
    manifest = json.loads((run / "manifest.json").read_text())
    assert manifest["command"] == "train" and manifest["stages_done"] == ["train"]
    meta = json.loads((run / "agents" / "agents.json").read_text())
    assert meta["config"]["critic"] == "privileged"
    assert [a["cues"] for a in meta["agents"]] == [["tau", "V_w"]] * 2
    assert [a["seed"] for a in meta["agents"]] == [0, 1]
    assert "kept the snapshot" in capsys.readouterr().err
    out = tmp_path / "e.csv"
    assert main(["evaluate", str(run), "--out", str(out)]) == 0
    rows = list(csv.DictReader(out.open()))
    assert len(rows) == 2 * len(EVAL_STARTS)
    assert {r["cues_live"] for r in rows} == {"tau+V_w"}
    assert all(np.isfinite(float(r["R"])) for r in rows)
    printed = capsys.readouterr().out
    assert "tau+V_w: 2 agent(s), mean R over 8 starts: median" in printed
    def listing():
        return sorted((str(p.relative_to(run)), p.stat().st_mtime_ns)
                      for p in run.rglob("*") if p.name != "manifest.json")

    before = listing()
    assert main(["train", "--resume", str(run)]) == 0
    assert listing() == before  # nothing retrained or rewritten
    assert json.loads((run / "manifest.json").read_text())["stages_done"] == [
        "train"]
