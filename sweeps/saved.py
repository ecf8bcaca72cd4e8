"""Saved agents for Python users: load a run's agents and fly them anywhere."""

from __future__ import annotations

from pathlib import Path

import agents
from glider_jax.sharding import stack_trees
from sweeps.recipe import flight_env, learner_config
from sweeps.spec import AgentSpec, eval_params
from sweeps.storage.policies import load_policies, read_spec
from sweeps.storage.schema import agents_folder


def _agents_folder(run_dir: str | Path) -> Path:
    return agents_folder(Path(run_dir))


def load_agents(run_dir: str | Path) -> tuple[agents.Policy, list[AgentSpec]]:
    """The saved agents of a run folder (or its agents/): (policy batch over the
    agents, their table: group, cues, training start, seed). For Python users;
    ``glider-sweep evaluate`` reads the same. They fly in agent_env(run_dir)."""
    policy, table, _ = load_policies(_agents_folder(run_dir), learner_config)
    return policy, table


def agent_env(run_dir: str | Path):
    """The env a run's saved agents fly in: glider_jax.SoaringEnv, wrapped in
    glider_jax.memory.CueMemory when the run's actors remember past frames
    (StudySpec.memory_frames); use it with agents.evaluate."""
    return flight_env(read_spec(_agents_folder(run_dir)))


def flight_params(table: list[AgentSpec], start: tuple[float, float] = (-50.0, -50.0),
                  **fields):
    """EnvParams stacked over ``table``'s agents (n,): each agent's own cues live,
    from ``start`` (m, north and east), with EnvParams ``fields`` changed (e.g.
    ``updraft=GaussianUpdraft(w0=6.0)``); ready for agents.evaluate."""
    return stack_trees([eval_params(start, a.cues).replace(**fields).validate()
                        for a in table])
