"""Saved agents for evaluation: the policies (actor + scaling) and who they are.

Layout: ``policy/`` (an orbax tree of the batched agents.Policy) and
``agents.json`` (the study spec, the agent table, the TD3 config), written last;
a folder without it is partial and is refused.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import jax
import orbax.checkpoint as ocp

import agents
from agents.checkpoint import abstract_state
from sweeps.distributed import is_main, sync
from sweeps.errors import UsageError
from sweeps.recipe import policy_env
from sweeps.spec import AgentSpec, StudySpec
from sweeps.storage.atomic import atomic_write_text, collective_path
from sweeps.storage.rundir import read_json
from sweeps.storage.schema import (
    AGENT_TABLE,
    AGENTS,
    POLICY,
    AgentTable,
    read_agent_table,
)

META = AGENT_TABLE


def save_policies(path: Path, state, spec: StudySpec, table: list[AgentSpec],
                  config, selection: dict | None = None) -> None:
    """Write the policies of a trained batch to a new folder ``path``.

    ``selection``: per-agent lists (kept_chunk, validation_R) kept beside them.
    Collective over several processes: all call it with the same policies.
    """
    if path.exists():
        raise FileExistsError(f"refusing to overwrite {path}")
    meta = AgentTable(spec=spec.to_dict(), config=config.to_dict(),
                      agents=[a.__dict__ for a in table], selection=selection)
    with collective_path(path) as tmp:
        if is_main():
            tmp.mkdir(parents=True)
        sync(f"policies {path}: folder made")
        with ocp.StandardCheckpointer() as ckptr:
            ckptr.save(tmp.absolute() / "policy", agents.policy_of(state))
            ckptr.wait_until_finished()
        if is_main():
            _without_machine_path(tmp / POLICY)
            atomic_write_text(tmp / META, meta.to_json())


def _without_machine_path(policy: Path) -> None:
    """orbax's commit_success.txt names the absolute temporary folder it wrote;
    a run folder is committed, so it names the folder relative to the run."""
    marker = policy / "commit_success.txt"
    if marker.is_file():
        atomic_write_text(marker, f"Checkpoint commit was successful to "
                                  f"{AGENTS}/{POLICY}")


def read_selection(path: Path) -> dict | None:
    """The per-agent kept_chunk and validation_R lists saved with the policies."""
    return read_agent_table(path).selection


def _read_meta(path: Path) -> tuple[AgentTable, StudySpec, list[AgentSpec]]:
    meta_file = path / META
    allowed = "allowed: a run folder or its 'agents' folder"
    if not path.exists():
        raise UsageError(f"{path} does not exist; {allowed}")
    if not (path / "policy").is_dir() or not meta_file.is_file():
        raise UsageError(f"{path} holds no complete saved agents (need policy/ and "
                         f"{META}); {allowed}")
    try:
        meta = AgentTable.from_json(read_json(meta_file,
                                              f"the {META} save_policies wrote"))
        table = [AgentSpec(a["group"], tuple(a["cues"]), tuple(a["train_start"]),
                           a["seed"]) for a in meta.agents]
        spec = StudySpec.from_dict(meta.spec)
    except KeyError as err:
        raise UsageError(f"{meta_file}: field {err.args[0]!r} is missing; allowed: "
                         f"the {META} save_policies wrote") from err
    except (TypeError, ValueError, AttributeError) as err:
        raise UsageError(f"{meta_file}: {err}") from err
    return meta, spec, table


def read_agents(path: Path) -> list[AgentSpec]:
    """The agent table saved in ``path`` (checked as load_policies checks it),
    without loading the policies."""
    return _read_meta(path)[2]


def read_spec(path: Path) -> StudySpec:
    """The StudySpec saved with the policies in ``path`` (checked as
    load_policies checks it)."""
    return _read_meta(path)[1]


def load_policies(path: Path, config_of: Callable[[StudySpec], Any]
                  ) -> tuple[agents.Policy, list[AgentSpec], StudySpec]:
    """(policy batch, agent table, spec) from a folder written by save_policies.

    ``config_of(spec)`` (recipe.learner_config) must give the saved config
    (a TD3Config or SHACConfig).
    """
    meta, spec, table = _read_meta(path)
    config = config_of(spec)
    if config.to_dict() != meta.config:
        raise UsageError(f"{path} was saved with another TD3 config than its spec "
                         "gives; refusing to load it")
    env = policy_env(spec)
    like = agents.policy_of(abstract_state(config, env, env.default_params,
                                           (len(table),)))
    # Whole on this process's first device (each process of a run reads it all).
    sharding = jax.sharding.SingleDeviceSharding(jax.local_devices()[0])
    like = jax.tree.map(lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype,
                                                       sharding=sharding), like)
    with ocp.StandardCheckpointer() as ckptr:
        policy = ckptr.restore(path.absolute() / "policy", like)
    return policy, table, spec

