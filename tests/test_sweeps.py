"""End-to-end checks of glider-sweep on the tiny preset (a few agents and chunks).

The run itself is the session fixture ``tiny_run`` (tests/conftest.py), shared
with tests/test_study_numbers.py and tests/test_selection_rule.py.
"""

from __future__ import annotations

import json

import jax
import numpy as np
import pytest

import agents
from sweeps.cli import main
from sweeps.recipe import flight_env, td3_config
from sweeps.spec import EVAL_STARTS, FIXED_CHOICES, eval_params, preset
from sweeps.storage.policies import load_policies
from sweeps.storage.results import read_csv

FIGURES = ("fig07_reference_flight", "fig08_missing_cue", "fig10_single_cue",
           "fig12_tau_pairs", "fig13_aw_pairs", "fig14_attitude", "fig16_retrained",
           "fig17_trajectories", "fig_yardsticks", "training_curves")


def test_every_output_exists_and_parses(tiny_run):
    manifest = json.loads((tiny_run / "manifest.json").read_text())
    assert manifest["stages_done"] == ["train", "evaluate", "optimum", "figures",
                                       "report"]
    for key in ("versions", "git_revision", "spec", "stage_seconds"):
        assert manifest[key]
    rows = read_csv(tiny_run / "results.csv")
    spec = preset("tiny")
    n_agents = len(spec.agents())
    n_starts, n_k = len(spec.eval_starts), len(FIXED_CHOICES)
    expected = (n_agents * n_starts  # S1-S3 on every S0 seed:
                + spec.s0_seeds * n_starts * n_k * (12 + 13 + 21)
                + n_starts)  # the classical pilot (B3)
    assert len(rows) == expected
    assert all(np.isfinite(r["R"]) for r in rows)
    summary = json.loads((tiny_run / "results.json").read_text())["summary"]
    assert set(summary["table5"]) >= {"tau+V_w", "tau+a_w", "all"}
    traj = np.load(tiny_run / "trajectories.npz")
    assert traj["candidates"].shape == (len(EVAL_STARTS), 12, n_k)
    for name in FIGURES:
        png = (tiny_run / "figures" / f"{name}.png").read_bytes()
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 5000
    report = (tiny_run / "report.md").read_text()
    assert "| tau+V_w |" in report and "paper" in report
    assert "classical pilot" in report and "R / optimum" in report
    opt = read_csv(tiny_run / "optimum" / "optimum.csv")
    assert len(opt) == n_starts and all(np.isfinite(r["R"]) for r in opt)


def test_candidates_are_statistics_of_the_reference_flight(tiny_run):
    traj = np.load(tiny_run / "trajectories.npz")
    for i, s in enumerate(traj["reference_start"]):
        obs = traj["reference_obs"][i][traj["reference_valid"][i].astype(bool)]
        cand = traj["candidates"][s]
        np.testing.assert_allclose(cand[:, 0], obs.max(0))
        np.testing.assert_allclose(cand[:, 1], obs.min(0))
        np.testing.assert_allclose(cand[:, 3], obs.mean(0), rtol=1e-6)
        assert np.all(cand[:, 4] == 0.0)


def test_csv_returns_equal_agents_evaluate(tiny_run):
    """R in the CSV equals agents.evaluate for the saved agents and the same
    starts, cue masks and fixed values (held cues from the candidates)."""
    policy, table, spec = load_policies(tiny_run / "agents", td3_config)
    rows = read_csv(tiny_run / "results.csv")
    traj = np.load(tiny_run / "trajectories.npz")
    cand = {int(a): c for a, c in zip(traj["candidates_agent"],
                                      traj["candidates_by_agent"], strict=True)}
    best = json.loads((tiny_run / "results.json").read_text())["best_s0_agent"]
    np.testing.assert_array_equal(cand[best], traj["candidates"])
    picked = [r for r in rows if r["stage"] in ("S0", "S4")][:6]
    picked += [r for r in rows if r["stage"] in ("S1", "S2", "S3")][::60]
    env = flight_env(spec)  # SoaringEnv with the actors' memory
    off = []
    for r in picked:
        start = EVAL_STARTS[r["eval_start"]]
        if r["fixed_choice"] == "live":
            live, fixed = table[r["agent"]].cues, None
        else:
            live = () if r["cues_live"] == "none" else tuple(r["cues_live"].split("+"))
            fixed = cand[r["agent"]][r["eval_start"], :,
                                     FIXED_CHOICES.index(r["fixed_choice"])]
        one = jax.tree.map(lambda x, a=r["agent"]: x[a], policy)
        got = agents.evaluate(one, env, eval_params(start, live, fixed),
                              jax.random.PRNGKey(1), episodes=1)
        # float32: g h ~ 1e3 J/kg carries ~1e-4 J/kg rounding per step, and
        # batched and single rollouts round differently over 100 steps; an
        # untrained tiny agent flying near a stall bound amplifies it (measured
        # up to 3.5e-4 relative; 0.95 J/kg of an R of 199 J/kg, 4.8e-3, for
        # one flight of the tiny run trained on one device of an AVX-512 CPU).
        # A wrong agent, start or cue mask moves R by far more: every flight
        # within 0.2 m of altitude (2 J/kg), all but one within the tight bound.
        diff = abs(float(got[0]) - r["R"])
        assert diff <= 2.0, (r, float(got[0]))
        off.append(diff > 1e-3 * abs(r["R"]) + 0.02)
    assert sum(off) <= 1, off
    assert {r["agent"] for r in picked if r["stage"] == "S1"} == set(cand)


def test_evaluate_command_writes_the_same_tidy_csv(tiny_run, tmp_path):
    out = tmp_path / "eval.csv"
    assert main(["evaluate", str(tiny_run), "--starts=-50,-50;50,50",
                 "--out", str(out)]) == 0
    rows = read_csv(out)
    assert len(rows) == 2 * len(preset("tiny").agents())
    own = {(r["agent"], r["eval_start"]): r["R"]
           for r in read_csv(tiny_run / "results.csv") if r["stage"] in ("S0", "S4")}
    for r in rows:  # (-50,-50) and (50,50) are evaluation starts 0 and 4
        assert r["R"] == pytest.approx(own[(r["agent"], 4 * r["eval_start"])],
                                       rel=1e-5, abs=0.02)


@pytest.mark.slow  # 16 s; keeps the default suite under 10 min
def test_evaluate_flies_in_an_s5_condition(tiny_run, tmp_path):
    """--air gedeon: rows labelled with the condition, R equal to agents.evaluate
    in S5's Gedeon thermal (w0 8 m/s, R 50 m) from the same start."""
    from glider_jax import GedeonUpdraft

    out = tmp_path / "gedeon.csv"
    assert main(["evaluate", str(tiny_run), "--air", "gedeon", "--starts=-50,-50",
                 "--out", str(out)]) == 0
    rows = read_csv(out)
    assert {r["stage"] for r in rows} == {"gedeon"}
    policy, table, spec = load_policies(tiny_run / "agents", td3_config)
    one = jax.tree.map(lambda x: x[0], policy)
    params = eval_params((-50.0, -50.0), table[0].cues).replace(
        updraft=GedeonUpdraft(w0=8.0, radius=50.0))
    got = agents.evaluate(one, flight_env(spec), params, jax.random.PRNGKey(1),
                          episodes=1)
    row = next(r for r in rows if r["agent"] == 0)
    np.testing.assert_allclose(float(got[0]), row["R"], rtol=1e-3, atol=0.02)


def _listing(path):
    return sorted((p.relative_to(path), p.stat().st_mtime_ns)
                  for p in path.rglob("*"))


@pytest.mark.parametrize("argv, needle", [
    (["paper", "--preset", "huge"], "unknown preset 'huge'"),
    (["evaluate", "RUN", "--starts", "1,2,3", "--out", "OUT"], "--starts"),
    (["evaluate", "RUN", "--cues", "tau+lift", "--out", "OUT"], "cue 'lift'"),
    (["evaluate", "RUN", "--updraft", "w0=8,spread=-1", "--out", "OUT"],
     "GaussianUpdraft.spread"),
    (["paper", "--preset", "tiny", "--train-heading-spread-deg", "200", "--out",
      "OUT"], "train_heading_spread_deg = 200"),
    (["paper", "--resume", "RUN", "--train-heading-spread-deg", "90"],
     "resume it with the same"),
])
def test_bad_input_is_one_line_and_exit_2(tiny_run, tmp_path, capsys, argv, needle):
    before = _listing(tiny_run)
    argv = [str(tiny_run) if a == "RUN" else str(tmp_path / "o.csv") if a == "OUT"
            else a for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and len(err.splitlines()) == 1
    assert _listing(tiny_run) == before


def test_existing_output_folder_is_refused_untouched(tiny_run, capsys):
    before = _listing(tiny_run)
    assert main(["paper", "--preset", "tiny", "--out", str(tiny_run)]) == 2
    assert "already exists" in capsys.readouterr().err
    assert _listing(tiny_run) == before


def test_checkpoint_from_another_config_is_refused(tiny_run, tmp_path, capsys):
    import shutil

    copy = tmp_path / "agents"
    shutil.copytree(tiny_run / "agents", copy)
    meta = json.loads((copy / "agents.json").read_text())
    meta["config"]["batch_size"] = 7
    (copy / "agents.json").write_text(json.dumps(meta))
    assert main(["evaluate", str(copy), "--out", str(tmp_path / "o.csv")]) == 2
    assert "another TD3 config" in capsys.readouterr().err
    assert not (tmp_path / "o.csv").exists()


def test_kept_policy_is_the_best_validated_snapshot(tiny_run):
    """Each saved agent is its snapshot with the highest validation R, and that R
    is what agents.evaluate gives for it from its training start along the
    validation headings."""
    from sweeps.stages.select import SELECTION, validation_headings
    from sweeps.storage.policies import read_selection

    policy, table, spec = load_policies(tiny_run / "agents", td3_config)
    chosen = read_selection(tiny_run / "agents")
    files = sorted((tiny_run / SELECTION).glob("chunk_*.npz"))
    assert len(files) == spec.total_steps // spec.chunk_steps
    val = np.stack([np.load(f)["validation_R"] for f in files])
    np.testing.assert_array_equal(chosen["kept_chunk"],
                                  len(files) - 1 - np.argmax(val[::-1], axis=0))
    leaves = jax.tree.leaves(policy)
    env = flight_env(spec)
    tight = []
    for a, agent in enumerate(table):
        k = chosen["kept_chunk"][a]
        snap = np.load(files[k])
        for j, leaf in enumerate(leaves):
            np.testing.assert_array_equal(np.asarray(leaf[a]), snap[f"leaf_{j}"][a])
        one = jax.tree.map(lambda x, a=a: x[a], policy)
        got = np.array([float(agents.evaluate(
            one, env, eval_params(agent.train_start, agent.cues).replace(
                start_heading=float(h)), jax.random.PRNGKey(2), episodes=1)[0])
            for h in validation_headings(spec.train_heading_spread_deg,
                                         spec.validation_headings)])
        # One flight at a time against the study's sharded blocks: float32
        # rounding apart, which a flight amplifies. R is a difference of specific
        # energies of order 1e4 J/kg, so the rounding scales with those: 0.026
        # J/kg was measured at R = -203 (1e-5 of 1e4 J/kg is 0.1). Where an
        # agent's flights swing from -300 to 6,000 J/kg with the heading, a
        # rounding step grows along the flight: 1.5 J/kg in the mean of 16
        # was measured on an AVX-512 CPU, 2.5e-4 of its largest flight.
        diff = abs(np.mean(got) - chosen["validation_R"][a])
        tight.append(diff <= 0.1 + 1e-4 * abs(chosen["validation_R"][a]))
        bound = 1e-3 * np.max(np.abs(got))
        assert diff <= bound, (a, got, chosen["validation_R"][a])
        # and the snapshots differ by far more than that bound
        others = np.delete(val[:, a], k)
        assert np.min(np.abs(others - val[k, a])) > 10 * bound
    assert np.mean(tight) >= 0.5  # most agents agree to the rounding alone


def test_rollouts_compile_once_across_stages(tiny_run):
    """Validation, evaluation and later calls share one compiled rollout block,
    although each creates its own env (SoaringEnv with the actors' memory)."""
    from agents.evaluate import batched_rollouts
    from sweeps.stages.fly import RolloutBatch, fly

    policy, table, spec = load_policies(tiny_run / "agents", td3_config)
    compiled = batched_rollouts(flight_env(spec), 100, True)
    before = compiled._cache_size()  # the stages' (and other tests' fields) so far
    sizes = []
    for n in (3, 5):
        batch = RolloutBatch()
        for a in range(n):
            batch.add(a % len(table), eval_params(EVAL_STARTS[a % 8], ()))
        fly(policy, batch, jax.random.PRNGKey(n), env=flight_env(spec))
        sizes.append(compiled._cache_size())
    assert sizes[0] == sizes[1] <= before + 1


def test_every_figure_is_written_and_strips_put_the_baseline_first(tiny_run):
    """Figs. 8-13: 'all live' first, then by mean R (highest first), 'none' last;
    the order read from the function that draws them."""
    from sweeps.analysis.figures import BASELINE, NONE, category_order, strip_tables

    made = {p.name for p in (tiny_run / "figures").glob("*.png")}
    assert made == {f"{name}.png" for name in FIGURES}
    summary = json.loads((tiny_run / "results.json").read_text())["summary"]
    tables = strip_tables(summary)
    assert NONE in tables["fig10_single_cue.png"][0]
    for name, (table, title, _, caption) in tables.items():
        order = category_order(table)
        assert sorted(order) == sorted(table) and order[0] == BASELINE, name
        assert NONE not in order or order[-1] == NONE
        means = [np.nanmean(table[k]) for k in order if k not in (BASELINE, NONE)]
        assert means == sorted(means, reverse=True), name
        assert title.startswith("Fig.") and "dot: one evaluation start" in caption


def _md_table(report: str, heading: str) -> list[list[str]]:
    """The cells of the first table after the line starting with ``heading``."""
    lines = report.splitlines()
    i = next(i for i, line in enumerate(lines) if line.startswith(heading))
    rows = []
    for line in lines[i + 1:]:
        if line.startswith("|"):
            rows.append([c.strip() for c in line.strip("|").split("|")])
        elif rows:
            break
    return rows[2:]  # without the header and the alignment row


def test_report_times_and_s1_s2_tables_match_the_summaries(tiny_run):
    import re

    from sweeps.analysis.report import seconds

    report = (tiny_run / "report.md").read_text()
    assert not re.search(r"\d\.\d{3,}", report)  # no 15-digit floats
    times = json.loads((tiny_run / "manifest.json").read_text())["stage_seconds"]
    for stage in ("train", "evaluate", "optimum", "figures"):
        assert f"| {stage} | {seconds(times[stage])} |" in report
    summary = json.loads((tiny_run / "results.json").read_text())["summary"]
    for heading, key, baseline, ascending in [
            ("## Fig. 8: one cue missing (S1)", "s1_missing", "all live", True),
            ("## Fig. 10: one cue live (S2)", "s2_single", "none", False)]:
        rows = _md_table(report, heading)
        assert rows[0][1] == f"{baseline} (baseline)"
        ours = {r[1].replace(" (baseline)", ""): r for r in rows}
        assert set(ours) == set(summary[key])
        for cue, r in summary[key].items():
            r = np.asarray(r, float)
            assert ours[cue][2:4] == [f"{np.nanmean(r):.0f}", f"{np.nanmax(r):.0f}"]
        ranked = [float(r[2]) for r in rows[1:]]
        assert ranked == sorted(ranked, reverse=not ascending)
    n_rows = len(read_csv(tiny_run / "results.csv"))
    assert f"`results.csv`: every rollout, one row per flight ({n_rows} rows)" in report


def test_animate_writes_one_frame_per_drawn_step_and_refuses_bad_input(
        tiny_run, tmp_path, capsys):
    from PIL import Image

    from sweeps.analysis.animation import frame_steps
    from sweeps.study import ANIMATION

    assert not (tiny_run / "figures" / ANIMATION).exists()  # not for tiny
    best = json.loads((tiny_run / "results.json").read_text())["best_s0_agent"]
    steps = {r["eval_start"]: r["steps"] for r in read_csv(tiny_run / "results.csv")
             if r["stage"] == "S0" and r["agent"] == best}
    out = tmp_path / "flight.gif"
    before = _listing(tiny_run)
    assert main(["animate", str(tiny_run), "--start", "0,4", "--stride", "30",
                 "--out", str(out)]) == 0
    printed = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    expected = len(frame_steps(max(steps[0], steps[4]), 30))
    with Image.open(out) as gif:
        assert gif.n_frames == printed["frames"] == expected
    n_agents = len(preset("tiny").agents())
    for argv, needle in [(["--start", "8"], "--start 8"),
                         (["--agent", str(n_agents)], f"--agent {n_agents}"),
                         (["--out", str(out)], "already exists")]:
        argv = ["animate", str(tiny_run), "--out", str(tmp_path / "bad.gif"), *argv]
        assert main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert needle in err and len(err.splitlines()) == 1
    assert not (tmp_path / "bad.gif").exists() and _listing(tiny_run) == before


def test_paper_stage_animates_the_all_cue_agent(tiny_run, tmp_path, monkeypatch):
    """The stage the quick and paper presets run after the figures (the tiny
    preset skips it), here on a copy of the tiny run, every 25th step."""
    import shutil

    from PIL import Image

    from sweeps import study
    from sweeps.analysis.animation import frame_steps
    from sweeps.storage.rundir import RunDir

    run = tmp_path / "run"
    shutil.copytree(tiny_run / "agents", run / "agents")
    shutil.copy(tiny_run / "results.json", run / "results.json")
    (run / "figures").mkdir()
    monkeypatch.setattr(study, "ANIMATION_STRIDE", 25)
    study._animation(RunDir(run, {}), preset("tiny"))
    gif = run / "figures" / study.ANIMATION
    best = json.loads((run / "results.json").read_text())["best_s0_agent"]
    n = max(r["steps"] for r in read_csv(tiny_run / "results.csv")
            if r["stage"] == "S0" and r["agent"] == best)
    with Image.open(gif) as im:  # steps 0, 25, ... and the last
        assert im.n_frames == len(frame_steps(n, 25))
    assert gif.stat().st_size < 600_000
