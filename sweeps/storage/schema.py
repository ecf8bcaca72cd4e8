"""The run folder's one owner: every file name a run writes, the typed records in
them, the schema version, and the one migration path for older folders.

A run folder (schema 3; paths relative to it):

====================================  ==============================================
``manifest.json``                     Manifest: command, spec, provenance, stages
``agents/agents.json``                AgentTable: spec, learner config, agents,
                                      selection (beside ``agents/policy/``, orbax)
``results.csv``                       one row per flight (RESULT_COLUMNS)
``results.json``                      Results: the rows, the kept S0 agent, the
                                      summary of the paper's study
``trajectories.npz``                  Trajectories: the flights the figures draw
``optimum/optimum.csv``, ``..npz``    B2 per start (sweeps.stages.optimum)
``summary.json``                      B1's or S5's summary (analysis)
``robust.csv``, ``conditions/``       S5's rows and per-condition files
``beside.json``                       S5: the summary of the folder it is put
                                      beside (robust --beside)
``selection/``, ``checkpoints/``,     training's snapshots, resumable state and
``train_metrics/``                    metrics (stages.select, storage.checkpoints)
``figures/``, ``report.md``           analysis; ``notes.md`` is hand-written and
                                      never written by a run
``.lock``                             held by the command writing the folder
====================================  ==============================================

Schema 1 is every folder written before the schema had a number (the first
docs/paper-run, full-run and robust-run, all since made again or retired): its study
spec may lack fields that were added later, its agents.json's learner config leaves
out fields that held their first value, and its manifest records neither the tree's
state nor the commit of each stage. ``migrate_*`` fill what it lacks with the values
those runs ran with; nothing else reads an old folder. Schema 2 lacks
StudySpec.snapshot (its runs kept the best snapshot). Schema 3 and older TD3 configs
lack the policy's window (TD3Config.history_frames, history_last_action,
final_capacity): their actors saw StudySpec.memory_frames past frames through
CueMemory, the window TD3 now keeps itself, so they read as that window.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sweeps.spec import declarations
from sweeps.storage.results import to_json, write_npz

#: 1: the first runs (no number written); 2: whole specs and configs, typed
#: records; 3: StudySpec.snapshot; 4: TD3Config.history_frames (the policy's
#: window, kept by the learner; older runs kept the same window in CueMemory
#: around the env, StudySpec.memory_frames frames without the last action); 5:
#: StudySpec.actor and TD3Config.actor, actor_gru_width (older runs: the MLP);
#: 6: StudySpec.sampled_air (older runs read the air at every RK4 stage).
SCHEMA_VERSION = 6

MANIFEST = "manifest.json"
AGENTS = "agents"
AGENT_TABLE = "agents.json"
POLICY = "policy"
RESULTS_CSV = "results.csv"
RESULTS_JSON = "results.json"
TRAJECTORIES = "trajectories.npz"
OPTIMUM = "optimum"
OPTIMUM_CSV = "optimum.csv"
OPTIMUM_TRAJECTORIES = "optimum_trajectories.npz"
SUMMARY = "summary.json"
ROBUST_CSV = "robust.csv"
CONDITIONS = "conditions"
SELECTION = "selection"
CHECKPOINTS = "checkpoints"
TRAIN_METRICS = "train_metrics"
ROBUST_FIGURE = "robust.png"
FIGURES = "figures"
REPORT = "report.md"
#: The folder of a real-air B1 run that holds its S5 (a robust folder of its own,
#: sweeps.full_study.s5_stage).
S5_FOLDER = "robust"
#: The stage that writes it (redrawn when a resumed B1 gets --beside).
REPORT_STAGE = "report"
NOTES = "notes.md"
#: A robust folder's copy of the folder it is put beside (glider-sweep robust
#: --beside): {"folder", "agents", "summary"}.
BESIDE = "beside.json"
#: The lock a command holds on the folder it writes (sweeps.storage.lock).
RUN_LOCK = ".lock"

def spec_added_in(cls: type | None = None) -> dict[int, dict[str, Any]]:
    """Study-spec fields by the schema that added them -> the value the older
    runs that lack them ran with, as each field of ``cls`` (default StudySpec)
    declares it (sweeps.spec.declare)."""
    out: dict[int, dict[str, Any]] = {}
    for name, d in declarations(cls).items():
        if d.added_in > 1:
            out.setdefault(d.added_in, {})[name] = d.before
    return dict(sorted(out.items()))


SPEC_ADDED_IN: dict[int, dict[str, Any]] = spec_added_in()
#: What a schema-1 spec may lack, and a schema-2 spec.
SPEC_ADDED_LATER: dict[str, Any] = {
    k: v for fields in SPEC_ADDED_IN.values() for k, v in fields.items()}
SPEC_ADDED_SINCE_2: dict[str, Any] = SPEC_ADDED_IN[3]
#: TD3Config fields a schema-1 agents.json leaves out while they held these
#: values (agents.TD3Config.to_dict then skipped them).
CONFIG_ADDED_LATER: dict[str, Any] = {"critic": "symmetric",
                                      "lr_final_fraction": None, "update_every": 1}
#: The commands whose manifest spec is a study spec (sweeps.spec.StudySpec).
STUDY_COMMANDS = ("paper", "full", "train")


def agents_folder(path: Path) -> Path:
    """The folder of saved agents: a run folder's ``agents/``, or ``path`` itself
    when it is one."""
    return path / AGENTS if (path / AGENTS).is_dir() else path


def schema_of(record: dict) -> int:
    """The schema version a manifest or agents.json was written with."""
    return int(record.get("schema_version", 1))


def migrate_spec(spec: dict, version: int) -> dict:
    """A study spec as read from a folder of schema ``version``, with the fields
    its runs predate filled with the values they ran with."""
    added = {k: v for v_added, fields in SPEC_ADDED_IN.items() if v_added > version
             for k, v in fields.items()}
    return {**{k: v for k, v in added.items() if k not in spec}, **spec}


def migrate_config(config: dict, version: int, spec: dict) -> dict:
    """A learner config (agents.json's "config") in today's full form; ``spec``
    the migrated study spec it was trained with."""
    if "policy_delay" not in config:  # not TD3's
        return dict(config)
    added = {} if version >= 2 else CONFIG_ADDED_LATER
    if version < 4:
        added = {**added, "history_frames": spec["memory_frames"],
                 "history_last_action": False, "final_capacity": None}
    if version < 5:
        added = {**added, "actor": "mlp", "actor_gru_width": 64}
    return {**{k: v for k, v in added.items() if k not in config}, **config}


def robust_built_on(spec: dict) -> dict[str, str]:
    """The runs a robust folder (S5) takes from: its agents' and, where it reuses
    one, B2's or the whole reference's (a schema-1 manifest says so only in its
    spec)."""
    out = {"agents": spec["run"]}
    if spec.get("optimum_from"):
        own = spec.get("own_optimum") or []
        reused = [c for c in spec["conditions"] if c not in own]
        out["optimum"] = f"{spec['optimum_from']} ({', '.join(reused)})"
    if spec.get("reference_from"):
        out["reference"] = spec["reference_from"]
    return out


@dataclass
class Manifest:
    """manifest.json: what made a run and how far it got.

    ``git_dirty``: whether the tree had uncommitted changes (None: not recorded,
    schema 1); ``stage_commits``: per finished stage the commit that ran it
    (``"+dirty"`` appended for a dirty tree); ``built_on``: what this run took
    from other runs (e.g. {"optimum": "docs/paper-run/robust"}); ``devices``: the
    devices it computed on (None: it computed nothing, or schema 1);
    ``allow_dirty``: the command was given --allow-dirty on a dirty tree, and
    ``dirty_diff_sha256`` is the hash of the uncommitted changes it ran with
    (sweeps.storage.rundir.provenance); ``stage_peak_memory_mib``: per finished
    stage the peak resident memory (MiB) of the process that finished it, since
    that process started (empty: the code that ran it recorded none);
    ``timed_chunks``: per chunked stage the chunks whose time ``stage_seconds``
    holds (each added when its checkpoint is saved; absent: the stage's time is
    that of the process that finished it alone).
    """

    command: str
    spec: dict
    versions: dict = field(default_factory=dict)
    git_revision: str = "unknown"
    git_dirty: bool | None = None
    created: float = 0.0
    stages_done: list = field(default_factory=list)
    stage_seconds: dict = field(default_factory=dict)
    stage_commits: dict = field(default_factory=dict)
    devices: list | None = None
    processes: int | None = None
    built_on: dict = field(default_factory=dict)
    allow_dirty: bool = False
    dirty_diff_sha256: str | None = None
    stage_peak_memory_mib: dict = field(default_factory=dict)
    timed_chunks: dict = field(default_factory=dict)
    schema_version: int = SCHEMA_VERSION

    @classmethod
    def from_json(cls, d: dict) -> Manifest:
        """A manifest read back (any schema), migrated to this one."""
        version = schema_of(d)
        known = {f.name for f in dataclasses.fields(cls)}
        fields = {k: v for k, v in d.items() if k in known}
        if fields.get("command") in STUDY_COMMANDS:
            fields["spec"] = migrate_spec(fields["spec"], version)
        if fields.get("command") == "robust" and not fields.get("built_on"):
            fields["built_on"] = robust_built_on(fields["spec"])
        fields["schema_version"] = version
        return cls(**fields)

    @classmethod
    def read(cls, run_path: Path) -> Manifest:
        """The manifest of a run folder (sweeps.storage.rundir.RunDir checks it
        for the command line)."""
        return cls.from_json(json.loads((run_path / MANIFEST).read_text()))

    def to_json(self) -> str:
        return json.dumps(dataclasses.asdict(self), indent=1, sort_keys=True)


@dataclass
class AgentTable:
    """agents/agents.json: the study spec (dict), the learner config (dict), one
    entry per agent (group, cues, train_start, seed) and the selection (per agent
    kept_chunk and validation_R, or None)."""

    spec: dict
    config: dict
    agents: list
    selection: dict | None = None
    schema_version: int = SCHEMA_VERSION

    @classmethod
    def from_json(cls, d: dict) -> AgentTable:
        """Read back (KeyError naming a missing field), migrated to this schema."""
        version = schema_of(d)
        for name in ("spec", "config", "agents"):
            if name not in d:
                raise KeyError(name)
        spec = migrate_spec(d["spec"], version)
        return cls(spec=spec, config=migrate_config(d["config"], version, spec),
                   agents=d["agents"],
                   selection=d.get("selection"), schema_version=version)

    def to_json(self) -> str:
        return json.dumps(dataclasses.asdict(self), indent=1)


def read_agent_table(folder: Path) -> AgentTable:
    """The AgentTable of an agents folder (``run/agents``)."""
    return AgentTable.from_json(json.loads((folder / AGENT_TABLE).read_text()))


@dataclass
class Results:
    """results.json: every flight's row, the kept S0 agent (index into the agent
    table) and the summaries the report and figures show
    (sweeps.analysis.aggregate.summaries)."""

    rows: list
    best_s0_agent: int
    summary: dict

    @classmethod
    def read(cls, run_path: Path) -> Results:
        return cls.from_json_obj(json.loads((run_path / RESULTS_JSON).read_text()))

    @classmethod
    def from_json_obj(cls, d: dict) -> Results:
        return cls(d["rows"], d["best_s0_agent"], d["summary"])

    def as_written(self) -> Results:
        """This record as results.json gives it back (keys as strings, arrays
        as lists), for one computed in memory."""
        return self.from_json_obj(json.loads(to_json(self.to_json_obj())))

    def to_json_obj(self) -> dict:
        return dataclasses.asdict(self)


@dataclass
class Flights:
    """Flights on a common time axis: per flight the NED position (m) and whether
    each step was flown, plus whatever else a flight recorded (arrays)."""

    pos_ned: np.ndarray
    valid: np.ndarray
    extra: dict = field(default_factory=dict)

    def arrays(self) -> dict[str, np.ndarray]:
        return {"pos_ned": self.pos_ned, "valid": self.valid, **self.extra}

    @classmethod
    def of(cls, arrays: dict) -> Flights:
        rest = {k: v for k, v in arrays.items() if k not in ("pos_ned", "valid")}
        return cls(arrays["pos_ned"], arrays["valid"], rest)

    def flown(self, i: int) -> np.ndarray:
        """Flight i's positions over its valid steps, (n, 3) m."""
        return self.pos_ned[i][self.valid[i].astype(bool)]


@dataclass
class Trajectories:
    """trajectories.npz: the flights the paper study's figures draw.

    ``reference``: the kept S0 agent from each of ``reference_start`` (indices
    into EVAL_STARTS); ``s4``: every S4 agent's flights, agent ``s4_agent``;
    ``b3``: the classical pilot from ``b3_start``; ``candidates``: the held-cue
    values of S1-S3 of the kept agent (``candidates_by_agent`` of each S0 seed,
    ``candidates_agent``).
    """

    reference: Flights
    reference_start: np.ndarray
    s4: Flights
    s4_agent: np.ndarray
    b3: Flights
    b3_start: np.ndarray
    candidates: np.ndarray
    candidates_agent: np.ndarray
    candidates_by_agent: np.ndarray

    _GROUPS = ("reference", "s4", "b3")

    def save(self, path: Path) -> None:
        """Flat npz keys ``<group>_<array>`` (what schema-1 folders hold too)."""
        flat = {f"{g}_{k}": v for g in self._GROUPS
                for k, v in getattr(self, g).arrays().items()}
        rest = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)
                if f.name not in self._GROUPS}
        write_npz(path, **flat, **rest)

    @classmethod
    def load(cls, path: Path) -> Trajectories:
        with np.load(path) as f:
            d = dict(f)
        groups = {g: Flights.of({k[len(g) + 1:]: v for k, v in d.items()
                                 if k.startswith(g + "_") and k != f"{g}_start"
                                 and k != f"{g}_agent"}) for g in cls._GROUPS}
        rest = {f.name: d[f.name] for f in dataclasses.fields(cls)
                if f.name not in cls._GROUPS}
        return cls(**groups, **rest)


def read_summary(run_path: Path) -> dict:
    """summary.json of a B1 or S5 folder (sweeps.analysis)."""
    return json.loads((run_path / SUMMARY).read_text())
