"""No silent wrong numbers: a flight that meets a non-finite state is flagged by
agents.acting, marked in the results' column nonfinite, reported by the
command, and the command exits 3 unless --allow-nonfinite."""

from __future__ import annotations

import jax
import numpy as np
from test_td3_helpers import tiny_config

import agents
from glider_jax import GaussianUpdraft, SoaringEnv
from glider_jax.sharding import stack_trees
from sweeps.cli import evaluate as evaluate_cli
from sweeps.cli import main
from sweeps.storage.results import read_csv

PLANTED = (50.0, 50.0)  # the start whose flights get a NaN updraft


def test_a_planted_nan_flags_that_flight_alone():
    """Three flights of one policy, the second in an updraft of NaN strength:
    only it is flagged, at its first step, and a clean flight never is."""
    env = SoaringEnv()
    base = env.default_params
    nan_air = base.replace(updraft=GaussianUpdraft(w0=float("nan")))
    params = stack_trees([base, nan_air, base.replace(start_x=30.0)])
    init, _, _ = agents.make_train_chunks(tiny_config(), env, base, 100)
    policy = agents.policy_of(jax.jit(init)(jax.random.PRNGKey(0)))
    out = agents.evaluate_batch(policy, env, params, jax.random.PRNGKey(1),
                                max_steps=100, trajectories=True)
    flagged = np.asarray(out["nonfinite"])[:, 0]
    assert flagged.tolist() == [False, True, False]
    steps = np.asarray(out["trajectory"]["nonfinite"])[1, 0]
    assert steps[0] and steps.sum() == 1  # at its first step, then it is over
    alone = agents.evaluate_batch(policy, env, base, jax.random.PRNGKey(7),
                                  max_steps=100)
    assert not bool(np.asarray(alone["nonfinite"]).any())


def _planting(monkeypatch):
    real = evaluate_cli.eval_params

    def planted(start, live):
        p = real(start, live)
        if tuple(start) == PLANTED:
            return p.replace(start_airspeed=float("nan"))
        return p

    monkeypatch.setattr(evaluate_cli, "eval_params", planted)


def test_evaluate_reports_a_planted_nan_and_exits_3(tiny_run, tmp_path, capsys,
                                                    monkeypatch):
    _planting(monkeypatch)
    starts = "--starts=-50,-50;50,50"
    out = tmp_path / "e.csv"
    assert main(["evaluate", str(tiny_run), starts, "--out", str(out)]) == 3
    err = capsys.readouterr().err
    rows = read_csv(out)  # written all the same, the column says which
    bad = [r for r in rows if r["nonfinite"]]
    n_agents = len({r["agent"] for r in rows})
    assert len(bad) == n_agents and len(rows) == 2 * n_agents
    assert all((r["eval_start_x"], r["eval_start_y"]) == PLANTED for r in bad)
    assert not any(r["survived"] for r in bad)
    assert f"{n_agents} of {2 * n_agents} flights" in err and "non-finite" in err
    again = tmp_path / "allowed.csv"
    assert main(["evaluate", str(tiny_run), starts, "--out", str(again),
                 "--allow-nonfinite"]) == 0
    assert "non-finite" in capsys.readouterr().err  # still said


def test_a_clean_run_has_no_nonfinite_flight(tiny_run):
    rows = read_csv(tiny_run / "results.csv")
    assert rows and all(r["nonfinite"] is False for r in rows)
