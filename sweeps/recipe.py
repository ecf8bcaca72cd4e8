"""The study's recipe: the one place that turns a StudySpec into what trains
and flies, the training env, the env its policies fly in, and the learner's
config with the study's settings beyond the learners' defaults.

Everything a spec means for an env or a learner is decided here; the stages
(sweeps.stages) and the commands (sweeps.cli) ask this module and assemble
nothing themselves.
"""

from __future__ import annotations

import dataclasses

import numpy as np

import agents
from glider_jax import ConditionEnv, CueMemory, SoaringEnv
from glider_jax.real_air import AIR_EXTRAS, RealAirDistribution, RealAirEnv
from glider_jax.smooth_breaks import SmoothBreaks
from glider_jax.varied_air import VariedAirEnv
from sweeps import airs
from sweeps.spec import (
    SHAC_CHUNK_STEPS,
    SHAC_LOG_INTERVAL,
    SHAC_STEPS,
    AgentSpec,
    StudySpec,
    eval_params,
    preset,
)

#: Rewards (J/kg per 1 s step, up to ~100) are stored times 0.01, and the TD3
#: settings beyond agents.TD3Config's defaults (agents/README.md, Study settings):
#: the scale measured in docs/learners.md, Reward scale; the others in
#: docs/learners.md, Random start heading.
REWARD_SCALE = 0.01
STUDY_TD3 = {"learning_rate": 1e-3, "policy_noise": 0.1, "noise_clip": 0.25}


def td3_config(spec: StudySpec) -> agents.TD3Config:
    """The study's TD3 configuration (defaults of agents.TD3Config otherwise)."""
    return agents.TD3Config(total_steps=spec.total_steps, reward_scale=REWARD_SCALE,
                            actor_hidden=spec.hidden, critic_hidden=spec.hidden,
                            log_interval=spec.log_interval, critic=spec.critic,
                            update_every=spec.update_every,
                            buffer_size=spec.buffer_size,
                            history_frames=spec.memory_frames, actor=spec.actor,
                            **STUDY_TD3)


#: The study's SHAC settings beyond agents.SHACConfig's defaults (Xu et al.
#: 2022's), measured in docs/learners.md, SHAC (tuning): 16 envs per agent,
#: 100 forward steps (one episode) to stagger them, break margins softened by
#: 0.3 of glider_jax.smooth_breaks' scales (1.0 held every run near 5,700
#: J/kg), step sizes falling linearly to a tenth, action noise 0.1; the
#: simulator's RK4 steps checkpointed (train_params' EnvParams.remat) instead of
#: each agent step: 1.29x the forward and backward rate of one 64 x 32 window
#: (benchmarks/shac_remat.py; docs/learners.md, SHAC against TD3).
STUDY_SHAC = {"num_envs": 16, "stagger_steps": 100, "survival_scale": 0.3,
              "lr_final_fraction": 0.1, "action_noise": 0.1, "remat": False}


def shac_config(spec: StudySpec) -> agents.SHACConfig:
    """The study's SHAC configuration (defaults of agents.SHACConfig otherwise)."""
    return agents.SHACConfig(total_steps=spec.total_steps,
                             reward_scale=REWARD_SCALE, actor_hidden=spec.hidden,
                             critic_hidden=spec.hidden,
                             log_interval=spec.log_interval, critic=spec.critic,
                             **STUDY_SHAC)


def learner_config(spec: StudySpec) -> agents.TD3Config | agents.SHACConfig:
    """The config of the spec's learner (StudySpec.learner): td3_config or
    shac_config; what load_policies needs to read any run's agents."""
    return shac_config(spec) if spec.learner == "shac" else td3_config(spec)


def with_memory(env, spec: StudySpec):
    """``env`` as the study's actors see it: wrapped in CueMemory when the spec
    gives them past frames (StudySpec.memory_frames), else itself."""
    if spec.memory_frames == 0:
        return env
    return CueMemory(env, frames=spec.memory_frames, last_action=False)


def flight_env(spec: StudySpec):
    """The env a study's policies fly in for validation and evaluation:
    SoaringEnv with the spec's actor memory."""
    return with_memory(SoaringEnv(), spec)


def policy_env(spec: StudySpec):
    """The env the spec's learner trains its policy on in the paper's air:
    SoaringEnv for TD3, whose policy keeps its own window of past frames
    (TD3Config.history_frames, agents/td3/replay.py), flight_env for SHAC."""
    return SoaringEnv() if spec.learner == "td3" else flight_env(spec)


#: The difficulty of real air reaches 1 after this fraction of the training
#: steps (20k of 35k: favoured over no ramp by four-seed probes, not told apart
#: at seven seeds; docs/learners.md, Real air).
REAL_AIR_RAMP_FRACTION = 4 / 7
#: Gust modes of real air in training (S5 flies 64). With the modes in log-k
#: bands 32 keep a glide's mean std of a_w within 10 % of 2,048 modes' (-5 %;
#: 8 modes gave -18 %, 16 -12 %: docs/conventions.md, Turbulence). The modes are
#: most of a turbulent flight's cost: 64 gliders x 20 s took 3.1x the Gaussian's
#: time with 8 modes and 12.7x with 32 (benchmarks/turbulence.py, one run), which
#: the real-air preset's training cuts about fourfold by reading the air once per
#: RK4 step (StudySpec.sampled_air).
REAL_AIR_MODES = 32


def real_air_distribution(spec: StudySpec) -> RealAirDistribution:
    """glider_jax.real_air's mixture as the study trains in it: the defaults of
    RealAirDistribution (40 % the paper's air; Allen, Gaussian and Gedeon thermals,
    wind, turbulence, cue noise) with REAL_AIR_MODES gust modes and the
    difficulty ramped over REAL_AIR_RAMP_FRACTION of spec.total_steps."""
    ramp = round(REAL_AIR_RAMP_FRACTION * spec.total_steps)
    return RealAirDistribution(turbulence_modes=REAL_AIR_MODES, ramp_steps=ramp)


def real_air_env(spec: StudySpec) -> RealAirEnv:
    """RealAirEnv around the spec's policy_env (its frames see the drawn air),
    the critic seeing the drawn air too (every AIR_EXTRAS name; only a
    privileged critic reads it), the paper's observation bounds."""
    return RealAirEnv(policy_env(spec), real_air_distribution(spec),
                      critic_air=tuple(AIR_EXTRAS), obs_bounds="paper")


def training_env(spec: StudySpec):
    """The env of the spec's air (sweeps.airs): SoaringEnv in the paper's air,
    VariedAirEnv in varied air (a new draw each episode), real_air_env in real
    air, and in any other air ConditionEnv around policy_env (the air's
    changes drawn per episode). TD3 keeps the spec's actor memory itself
    (td3_config's history_frames), SHAC trains on CueMemory's (with_memory)
    and with the smooth break margins its loss weights rewards by
    (glider_jax.smooth_breaks)."""
    if spec.air == "real":
        env = real_air_env(spec)
    elif spec.air == "varied":
        env = VariedAirEnv()
        env = env if spec.learner == "td3" else with_memory(env, spec)
    elif spec.air == "paper":
        env = policy_env(spec)
    else:
        env = ConditionEnv(policy_env(spec), airs.air(spec.air).changes)
    return SmoothBreaks(env) if spec.learner == "shac" else env


def train_params(spec: StudySpec, agent: AgentSpec):
    """EnvParams of an agent's training episodes (its start, cues, heading
    spread; for SHAC, which differentiates them, each RK4 step checkpointed;
    the air read once per RK4 step if the spec says so, StudySpec.sampled_air)."""
    spread = spec.train_heading_spread_deg * np.pi / 180.0
    return eval_params(agent.train_start, agent.cues).replace(
        start_heading_spread=spread, remat=spec.learner == "shac",
        sampled_air=spec.sampled_air).validate()


def learner_preset(learner: str, air: str | None) -> StudySpec:
    """The spec glider-sweep train starts from: the paper preset (the real-air
    preset in real air), with SHAC's budget, chunk and metrics interval (whole
    windows) for learner 'shac'."""
    base = preset("real-air" if air == "real" else "paper")
    if learner != "shac":
        return base
    return dataclasses.replace(base, total_steps=SHAC_STEPS,
                               chunk_steps=SHAC_CHUNK_STEPS,
                               log_interval=SHAC_LOG_INTERVAL)
