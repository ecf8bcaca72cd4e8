"""The study in real air (issue 23): what `--air real` and the real-air preset
train in, and what they keep. No training here (tests/test_cli_errors.py has the
bad inputs; the slow suite's tests/test_real_air_mixture.py the draws)."""

from __future__ import annotations

import argparse
import dataclasses

import pytest

from glider_jax import CueMemory, SoaringEnv
from glider_jax.real_air import AIR_EXTRAS, RealAirEnv
from sweeps.cli.train import train_spec
from sweeps.recipe import REAL_AIR_MODES, td3_config, training_env
from sweeps.spec import PRESETS, StudySpec


def test_the_real_air_preset_is_the_paper_study_in_real_air():
    """Only the air (and that training reads it once per RK4 step), the snapshot
    rule and the seeds differ from the paper preset: the same starts, budget and
    learner (an update each step included), and the paper's first 88 agents (7 S0
    seeds, 3 per S4 combination and start)."""
    paper, real = PRESETS["paper"].to_dict(), PRESETS["real-air"].to_dict()
    differ = {k for k in paper if paper[k] != real[k]}
    assert differ == {"preset", "air", "sampled_air", "snapshot", "s0_seeds",
                      "s4_seeds"}
    assert (real["air"], real["update_every"], real["snapshot"],
            real["sampled_air"]) == ("real", 1, "last", True)
    assert len(PRESETS["real-air"].agents()) == 88


def test_real_air_training_env_shows_the_critic_the_air_and_td3_keeps_the_memory():
    spec = PRESETS["real-air"]
    env = training_env(spec)
    assert isinstance(env, RealAirEnv)
    # TD3 keeps the actors' two past frames itself (agents/td3/replay.py)
    assert isinstance(env.inner, SoaringEnv)
    config = td3_config(spec)
    assert config.history_frames == 2 and not config.history_last_action
    assert env.critic_air == tuple(AIR_EXTRAS) and env.obs_bounds == "paper"
    dist = env.distribution
    assert dist.turbulence_modes == REAL_AIR_MODES
    assert dist.ramp_steps == 20_000  # 4/7 of the 35k steps
    assert dist.p_paper == 0.4
    assert float(dist.difficulty(dist.ramp_steps // 2)) == pytest.approx(0.5)
    # the actor's observation is the paper-air actor's: same size and bounds
    flight = SoaringEnv()
    p = flight.default_params
    box, own = env.observation_space(p), flight.observation_space(p)
    assert box.shape == own.shape
    assert (box.low == own.low).all() and (box.high == own.high).all()
    # the critic sees more than the inner env's privileged view: the air extras
    extra = sum(size for size, _ in AIR_EXTRAS.values())
    assert (env.critic_observation_space(p).shape[0]
            == flight.critic_observation_space(p).shape[0] + extra)
    assert config.update_every == 1  # the study's one learner
    # SHAC still trains on CueMemory's window
    shac = training_env(dataclasses.replace(spec, learner="shac"))
    assert isinstance(shac.inner.inner, CueMemory) and shac.inner.inner.frames == 2


def _train_args(**given) -> argparse.Namespace:
    base = {"cues": "tau,V_w", "seeds": None, "steps": None, "train_start": None,
            "critic": None, "train_heading_spread_deg": None, "air": None,
            "update_every": None, "memory_frames": None, "learner": None,
            "snapshot": None}
    return argparse.Namespace(**{**base, **given})


def test_train_in_real_air_takes_the_real_air_presets_settings_unless_given():
    spec = train_spec(_train_args(air="real"))
    assert (spec.air, spec.update_every, spec.snapshot) == ("real", 1, "last")
    assert spec.total_steps == PRESETS["real-air"].total_steps
    spec = train_spec(_train_args(air="real", update_every=2, snapshot="best"))
    assert (spec.update_every, spec.snapshot) == (2, "best")
    assert train_spec(_train_args()).snapshot == "best"  # paper air as before


def test_unknown_snapshot_rule_is_refused_naming_the_field():
    with pytest.raises(ValueError, match="snapshot = 'first' is unknown; allowed: "
                       "best, last"):
        StudySpec(snapshot="first")


def test_the_committed_real_air_run_loads_and_flies_as_it_reports():
    """docs/real-air-run's agents load through sweeps.load_agents (88, trained in
    real air, the last snapshot kept) and fly in agent_env: the kept all-cue
    agent, flown again from start 0 in the paper's air, scores what results.csv
    recorded for that flight (a physical replay, not a stored number read back)."""
    import csv
    from pathlib import Path

    import jax
    import numpy as np

    import agents
    from sweeps.saved import agent_env, flight_params, load_agents
    from sweeps.storage.schema import read_agent_table

    root = Path(__file__).resolve().parents[1] / "docs/real-air-run"
    policy, table = load_agents(root)
    saved = read_agent_table(root / "agents")
    assert len(table) == 88 and saved.spec["air"] == "real"
    assert set(saved.selection["kept_chunk"]) == {6}  # 35k / 5k chunks, the last
    with open(root / "results.csv") as f:
        row = next(r for r in csv.DictReader(f) if r["stage"] == "S0"
                   and r["eval_start"] == "0" and r["cues_live"] == "all")
    i = int(row["agent"])
    one = jax.tree.map(lambda x: np.asarray(x)[i:i + 1], policy)
    params = flight_params(table[i:i + 1], start=(-50.0, -50.0))
    R = agents.evaluate(one, agent_env(root), params, jax.random.PRNGKey(0),
                        episodes=1)
    # 1 %: results.csv was flown on another machine (float32, other CPU kernels);
    # a policy read wrong (scaling, memory, another agent) is off by far more
    assert float(np.asarray(R).ravel()[0]) == pytest.approx(float(row["R"]), rel=0.01)
