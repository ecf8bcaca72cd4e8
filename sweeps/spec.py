"""What the paper's study trains and flies (docs/study.md, S0-S4), and its presets.

Imports neither JAX nor the simulator at module level, so that the command line
builds its parser (and answers --help) without them: eval_params imports the
simulator when called, the few simulator constants named here are copies
(tests/test_spec.py checks them), and what a spec means for an env or a learner
is sweeps.recipe's.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

# Every air a study trains or flies in, from the one registry (sweeps.airs,
# which imports the simulator only when an air is drawn): AIRS for
# StudySpec.air, AIR_CONDITIONS for S5's 'all', the retired ones by name only.
from sweeps.airs import AIR_CONDITIONS, AIRS, RETIRED_AIR_CONDITIONS  # noqa: F401

if TYPE_CHECKING:
    import numpy as np

    from glider_jax import EnvParams

#: The 12 cues in observation order (a copy of glider_jax.CUE_NAMES).
CUE_NAMES: tuple[str, ...] = (
    "p", "q", "r", "V_h", "V_a", "alpha", "beta", "theta", "roll", "a_w", "V_w", "tau",
)
#: The paper's Gaussian updraft (eq. 5): w0 in m/s, x_c and y_c in m (north,
#: east), spread in m^2 (a copy of glider_jax.GaussianUpdraft's defaults).
PAPER_UPDRAFT: dict[str, float] = {"w0": 8.0, "x_c": 0.0, "y_c": 0.0,
                                   "spread": 2500.0}

_R = 50.0 * math.sqrt(2.0)
#: The eight evaluation starts (paper Fig. 6; docs/study.md, Starts), m (north,
#: east); heading +x.
EVAL_STARTS: tuple[tuple[float, float], ...] = (
    (-50.0, -50.0), (0.0, -_R), (50.0, -50.0), (_R, 0.0),
    (50.0, 50.0), (0.0, _R), (-50.0, 50.0), (-_R, 0.0),
)
#: The S0 training start and the three S4 training starts (Fig. 15), m.
S0_TRAIN_START = (-50.0, -50.0)
S4_TRAIN_STARTS: tuple[tuple[float, float], ...] = (
    (-50.0, -50.0), (50.0, -50.0), (50.0, 50.0),
)
#: The nine cue combinations retrained in S4 (paper section 3.3.2).
S4_COMBOS: tuple[tuple[str, ...], ...] = (
    ("tau",), ("a_w",), ("tau", "p"), ("tau", "theta"), ("tau", "V_w"),
    ("tau", "a_w"), ("a_w", "V_a"), ("a_w", "q"), ("a_w", "roll"),
)
#: The names of a study's retrained agents (StudySpec.group).
GROUPS: tuple[str, ...] = ("S4", "B1")
#: The critics a study may train (agents.TD3Config.critic).
CRITICS: tuple[str, ...] = ("privileged", "symmetric")
#: The learners a study may train with (StudySpec.learner; agents.LEARNERS):
#: TD3, or SHAC through the simulator's gradients.
LEARNERS: tuple[str, ...] = ("td3", "shac")
#: SHAC's step budget per agent (every env of it), chunk and metrics interval for
#: glider-sweep train (sweeps.recipe.learner_preset): whole windows of num_envs x
#: horizon = 16 x 32 = 512 env steps (sweeps.recipe.shac_config), a metrics row
#: per 8 windows; the budget is 128 windows (docs/learners.md, SHAC against TD3).
SHAC_STEPS = 65_536
SHAC_CHUNK_STEPS = 8_192
SHAC_LOG_INTERVAL = 4_096
#: Most past frames an actor may remember (a copy of glider_jax.memory.MAX_FRAMES).
MAX_MEMORY_FRAMES = 16
#: Most validation flights per agent (StudySpec.validation_headings).
MAX_VALIDATION_HEADINGS = 64
#: TD3's actors (StudySpec.actor; a copy of agents.td3.validate.ACTORS).
ACTORS: tuple[str, ...] = ("mlp", "gru")
#: Which snapshot of each agent a study keeps (StudySpec.snapshot).
SNAPSHOTS: tuple[str, ...] = ("best", "last")
#: The five candidate fixed values of a held cue (paper section 3.1).
FIXED_CHOICES: tuple[str, ...] = ("max", "min", "median", "mean", "zero")
ALL_CUES: tuple[str, ...] = CUE_NAMES
#: S3's pairs: tau + X and a_w + X for every other cue X (tau + a_w once).
PAIR_ANCHORS = ("tau", "a_w")


def cue_label(cues: Sequence[str], explicit: bool = False) -> str:
    """A set of live cues as results.csv names it: 'all', 'none', or the names
    joined by '+' in the given order. ``explicit``: join the names even when all
    or none are live (the column of ``glider-sweep evaluate``)."""
    cues = tuple(cues)
    if not explicit and cues == ALL_CUES:
        return "all"
    if not explicit and not cues:
        return "none"
    return "+".join(cues)


def s3_pairs() -> list[tuple[str, str]]:
    """(anchor, other) pairs of S3: tau + X, then a_w + X, without repeats."""
    pairs = []
    for anchor in PAIR_ANCHORS:
        for other in CUE_NAMES:
            pair = tuple(sorted((anchor, other), key=CUE_NAMES.index))
            if other != anchor and pair not in pairs:
                pairs.append(pair)
    return pairs


def full_cue_sets() -> tuple[tuple[str, ...], ...]:
    """B1's 91 cue sets (docs/study.md, B1), in this order: the 12 single cues,
    the 66 pairs, the 12 leave-one-out sets (all cues but one) and all 12; the
    cues of each set in CUE_NAMES order."""
    singles = tuple((c,) for c in CUE_NAMES)
    pairs = tuple(itertools.combinations(CUE_NAMES, 2))
    leave_one_out = tuple(tuple(c for c in CUE_NAMES if c != left)
                          for left in CUE_NAMES)
    return singles + pairs + leave_one_out + (CUE_NAMES,)


def real_air_cue_sets() -> tuple[tuple[str, ...], ...]:
    """The 79 cue sets trained in real air (issue 35): full_cue_sets without the
    leave-one-out sets, i.e. the 12 single cues, the 66 pairs and all 12."""
    return tuple(s for s in full_cue_sets() if len(s) <= 2 or len(s) == len(CUE_NAMES))


def eval_start_index(xy, tol: float = 1e-3) -> int | None:
    """Index in EVAL_STARTS of the start at ``xy`` (m), or None."""
    for i, (x, y) in enumerate(EVAL_STARTS):
        if abs(float(xy[0]) - x) + abs(float(xy[1]) - y) < tol:
            return i
    return None


def eval_params(start, live: Sequence[str],
                fixed: np.ndarray | None = None) -> EnvParams:
    """EnvParams of a flight from ``start`` (m) with ``live`` cues; the others
    show ``fixed`` (obs units, default 0). Every flight of the study starts here."""
    import numpy as np

    from glider_jax import cue_mask_from_names, make_env_params

    return make_env_params(start_x=start[0], start_y=start[1],
                           cue_mask=cue_mask_from_names(live),
                           cue_fixed=np.zeros(len(CUE_NAMES)) if fixed is None
                           else fixed)


@dataclass(frozen=True)
class Declared:
    """What a StudySpec field declares beside its default, in one place: the
    run-folder schema that added it and the value older runs ran with (their
    migration, sweeps.storage.schema), and its command-line option: the flag,
    the commands that take it ("paper", "train"), the help (the default is
    added), choices, the parser of its value ("count", "frames" or "number",
    sweeps.cli.options) and the metavar."""

    added_in: int = 1
    before: object = None
    option: str | None = None
    commands: tuple[str, ...] = ()
    help: str = ""
    choices: tuple[str, ...] | None = None
    kind: str | None = None
    metavar: str | None = None


def declare(default, **declared):
    """A StudySpec field with ``default`` and its Declared metadata."""
    return dataclasses.field(default=default,
                             metadata={"declared": Declared(**declared)})


def declarations(cls: type | None = None) -> dict[str, Declared]:
    """Each field of ``cls`` (default StudySpec) with what it declares."""
    cls = StudySpec if cls is None else cls
    return {f.name: f.metadata.get("declared", Declared())
            for f in dataclasses.fields(cls)}


def options_of(command: str, cls: type | None = None) -> dict[str, Declared]:
    """The fields ``command`` ("paper" or "train") takes as options."""
    return {name: d for name, d in declarations(cls).items()
            if d.option and command in d.commands}


@dataclass(frozen=True)
class AgentSpec:
    """One agent to train: its group, live cues, training start and seed."""

    group: str  # "S0" or "S4"
    cues: tuple[str, ...]
    train_start: tuple[float, float]
    seed: int


@dataclass(frozen=True)
class StudySpec:
    """A preset of the study: how long and how many agents to train.

    The defaults are the paper preset's (``StudySpec()`` is PRESETS["paper"]);
    every other preset lists only what it changes, so a default lives here alone.

    total_steps: environment steps (1 s each) per agent; chunk_steps: steps per
    compiled chunk (a checkpoint and a progress update after each); hidden: the
    actor and critic MLP widths; seed: the root of every random choice.
    """

    preset: str = "paper"
    total_steps: int = declare(
        35_000, option="--steps", commands=("paper",), kind="count", metavar="N",
        help="environment steps (1 s each) per agent, a whole number of the "
             "preset's chunks (5,000 steps; tiny 200); in real air the "
             "difficulty ramp spans 4/7 of them")
    chunk_steps: int = 5_000
    #: The paper's 3 S0 seeds kept an all-cue agent above 6,400 J/kg for 79 %
    #: of the seed triples measured, 7 for 99 % (docs/study.md); 6 make the
    #: batch 168 agents, an even split over 2, 4 or 8 devices.
    s0_seeds: int = 6
    #: Seeds per S4 combination and training start: the paper's 3 left 7 of S4's
    #: 8 adjacent ranks inside each other's intervals (docs/study.md, S4); 6
    #: give each set 18 agents, and the preset trains in under an hour on 2 cores.
    s4_seeds: int = 6
    hidden: tuple[int, ...] = (64, 64)
    log_interval: int = 1000
    seed: int = 0
    s4_combos: tuple[tuple[str, ...], ...] = S4_COMBOS
    s4_train_starts: tuple[tuple[float, float], ...] = S4_TRAIN_STARTS
    #: Indices into EVAL_STARTS that are flown (all eight unless a test preset
    #: trims them; 0 and 4 are needed by Fig. 14).
    eval_starts: tuple[int, ...] = declare(tuple(range(len(EVAL_STARTS))),
                                           added_in=2, before=list(range(8)))
    #: B2, the optimum per start: restarts and Adam iterations (coarse, fine;
    #: None = pilots.optimum's defaults).
    optimum_restarts: int = 32
    optimum_iterations: int | None = None
    optimum_fine_iterations: int | None = None
    #: Training starts head within +-this of +x, in degrees: anywhere on the
    #: circle (beyond the paper, whose S0 start heads along +x: 0 restores it).
    train_heading_spread_deg: float = declare(
        180.0, option="--train-heading-spread-deg", commands=("paper", "train"),
        kind="number", metavar="DEG",
        help="training starts head within +-this of +x, in degrees (0 to 180; 0 = "
             "the paper's fixed heading)")
    #: The critics' observation (agents.TD3Config.critic): "privileged" (the
    #: 12 cues unmasked and the altitude, glider_jax.SoaringEnv.critic_observation)
    #: or "symmetric" (the actor's own cues, as in the paper).
    critic: str = declare(
        "privileged", added_in=2, before="symmetric", option="--critic",
        commands=("paper", "train"), choices=CRITICS,
        help="what the critics see in training: 'privileged' (all 12 cues and the "
             "altitude; the actor still sees only its own cues) or 'symmetric' "
             "(the actor's cues, as in the paper)")
    #: The training air (AIRS, sweeps.airs): "paper" (the Gaussian of eq. 5),
    #: "varied" (drawn per episode, glider_jax.varied_air: domain randomisation,
    #: beyond the paper), "real" (glider_jax.real_air: a mixture that keeps the
    #: paper's air, with a difficulty ramp and the air in the critic's view;
    #: sweeps.recipe.real_air_env) or any of S5's conditions (its air drawn per
    #: episode, glider_jax.condition_env). Validation and evaluation flights fly
    #: the paper's air either way.
    air: str = declare(
        "paper", added_in=2, before="paper", option="--air", commands=("train",),
        choices=AIRS,
        help="training air: 'paper' (the Gaussian, eq. 5), 'varied' (drawn anew "
             "each episode: Gaussian or Gedeon thermals drifting in wind, von "
             "Karman turbulence, cue noise; glider_jax.varied_air), 'real' (a "
             "mixture keeping 40 %% the paper's air: Allen, Gaussian and Gedeon "
             "thermals, wind, von Karman turbulence, cue noise, harder as training "
             "goes on; the critic sees the drawn air; glider_jax.real_air; with "
             "the real-air preset's snapshot unless given) or any of S5's "
             "conditions (docs/study.md, S5); validation flies the paper's air")
    #: Env steps per critic update (agents.TD3Config.update_every), one for
    #: every preset: 1 (the paper updates every 2 s; at the same wall time 1 s
    #: is ahead for tau + V_w, docs/learners.md, One learner), and replay
    #: transitions kept per agent (the replay holds min(buffer_size, total_steps)).
    update_every: int = declare(
        1, added_in=2, before=1, option="--update-every", commands=("train",),
        kind="count", metavar="N",
        help="env steps (1 s each) per critic update; 2 is the paper's 2 s update "
             "interval and about halves the update cost")
    buffer_size: int = declare(100_000, added_in=2, before=100_000)
    #: The results' name of the retrained agents: "S4" (the paper's study) or
    #: "B1" (the full combinatorial study, glider-sweep full).
    group: str = declare("S4", added_in=2, before="S4")
    #: Past observations each actor sees beside the present one
    #: (glider_jax.memory.CueMemory, frame stacking of its own cues; beyond the
    #: paper, whose actor sees the present only: 0). With tau alone a memoryless
    #: actor cannot tell the near side of the core from the far one
    #: (docs/learners.md, Memory); with two past frames it also sees V_w's trend.
    memory_frames: int = declare(
        2, added_in=2, before=0, option="--memory-frames",
        commands=("paper", "train"), kind="frames", metavar="N",
        help="past observations (1 s apart) each actor sees beside the present "
             "one, its own cues only (frame stacking; 0 = the paper's memoryless "
             "actor)")
    #: Validation flights per agent when the training heading is drawn: headings
    #: spread evenly over the drawn range (sweeps.stages.select). With 16 the
    #: snapshots' validation R follows their eight-start R more closely than with
    #: 8 (docs/study.md, Snapshot and seed selection).
    validation_headings: int = declare(
        16, added_in=2, before=8,
        help="validation flights per agent, its headings spread evenly over the "
             "training range; the kept snapshot is the one that flies them best")
    #: The learner (LEARNERS): "td3" (agents.TD3Config, the study's) or "shac"
    #: (agents.SHACConfig: short-horizon actor-critic through the simulator's
    #: gradients, sweeps.recipe.shac_config).
    learner: str = declare(
        "td3", added_in=2, before="td3", option="--learner", commands=("train",),
        choices=LEARNERS,
        help="'td3' (the study's) or 'shac' (short-horizon actor-critic through "
             "the simulator's gradients, agents.shac; its --steps count every env "
             f"of an agent: {SHAC_LOG_INTERVAL}, {2 * SHAC_LOG_INTERVAL}, ... "
             f"{SHAC_CHUNK_STEPS}, then multiples of {SHAC_CHUNK_STEPS}; default "
             f"{SHAC_STEPS})")
    #: The snapshot each agent keeps (SNAPSHOTS): "best", the one with the
    #: highest validation R in the paper's air (sweeps.stages.select), or "last",
    #: the final chunk's (real air: validation in the paper's air would prefer
    #: snapshots from before the air got hard; docs/learners.md, Real air).
    snapshot: str = declare(
        "best", added_in=3, before="best", option="--snapshot",
        commands=("paper", "train"), choices=SNAPSHOTS,
        help="the snapshot each agent keeps: 'best' (highest validation R in the "
             "paper's air) or 'last' (the final chunk's)")
    #: TD3's actor (ACTORS, agents.TD3Config.actor): "mlp", an MLP of its
    #: window (frame stacking, the study's), or "gru", a GRU over the window's
    #: frames, oldest first, then the MLP (agents.networks.RecurrentActor).
    actor: str = declare(
        "mlp", added_in=5, before="mlp", option="--actor", choices=ACTORS,
        commands=("paper", "train"), help="TD3's actor: 'mlp' (frame stacking) or "
        "'gru' (a GRU over the --memory-frames frames, oldest first, then the MLP)")
    #: Training episodes read the air once per RK4 step, linear in time between
    #: the samples (glider_jax EnvParams.sampled_air), not at every RK4 stage:
    #: about 3 times the rate in turbulence of 32 modes, millimetres of error
    #: over 10 s (tests/test_sampled_air.py). Validation and evaluation read
    #: every stage. The real-air preset's; older runs read every stage.
    sampled_air: bool = declare(False, added_in=6, before=False)

    def __post_init__(self):
        spread = self.train_heading_spread_deg
        if not 0.0 <= spread <= 180.0:
            raise ValueError(f"train_heading_spread_deg = {spread!r} is out of range;"
                             " allowed: 0 to 180 (degrees)")
        if self.actor == "gru" and self.learner != "td3":
            raise ValueError(f"actor = 'gru' with learner = {self.learner!r}; "
                             "allowed: the gru actor with learner 'td3'")
        for name, allowed in (("air", AIRS), ("critic", CRITICS), ("actor", ACTORS),
                              ("learner", LEARNERS), ("group", GROUPS),
                              ("snapshot", SNAPSHOTS)):
            if getattr(self, name) not in allowed:
                raise ValueError(f"{name} = {getattr(self, name)!r} is unknown; "
                                 f"allowed: {', '.join(allowed)}")
        if not 0 <= self.memory_frames <= MAX_MEMORY_FRAMES:
            raise ValueError(f"memory_frames = {self.memory_frames!r} is out of "
                             f"range; allowed: 0 to {MAX_MEMORY_FRAMES}")
        if not 1 <= self.validation_headings <= MAX_VALIDATION_HEADINGS:
            raise ValueError(f"validation_headings = {self.validation_headings!r} is"
                             f" out of range; allowed: 1 to {MAX_VALIDATION_HEADINGS}")
        if self.update_every < 1 or self.buffer_size < 1:
            raise ValueError(f"update_every = {self.update_every!r}, buffer_size = "
                             f"{self.buffer_size!r}; allowed: integers >= 1")
        if self.total_steps < 1 or self.chunk_steps < 1 or (
                self.total_steps % self.chunk_steps):
            raise ValueError(f"total_steps = {self.total_steps!r} is not a whole "
                             f"number of chunks of chunk_steps = {self.chunk_steps!r};"
                             " allowed: a positive multiple of chunk_steps")

    def agents(self) -> list[AgentSpec]:
        """S0's seeds first, then S4's combos x training starts x seeds."""
        table = [AgentSpec("S0", ALL_CUES, S0_TRAIN_START, s)
                 for s in range(self.s0_seeds)]
        for combo in self.s4_combos:
            for start in self.s4_train_starts:
                table += [AgentSpec(self.group, combo, start, s)
                          for s in range(self.s4_seeds)]
        return table

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> StudySpec:
        """Inverse of to_dict (JSON lists back to tuples); ValueError naming the
        field when one is missing, unknown or of the wrong kind."""
        _check_fields(d)
        tuples = {"hidden": tuple(d["hidden"]),
                  "s4_combos": tuple(tuple(c) for c in d["s4_combos"]),
                  "s4_train_starts": tuple(tuple(s) for s in d["s4_train_starts"]),
                  "eval_starts": tuple(d["eval_starts"])}
        return cls(**{**d, **tuples})


#: What a preview preset (quick, full-quick) changes: one training start, a
#: metrics row per 500 steps and a shorter B2 search.
_PREVIEW: dict[str, object] = {
    "s4_train_starts": (S0_TRAIN_START,), "log_interval": 500,
    "optimum_restarts": 8, "optimum_iterations": 40, "optimum_fine_iterations": 10}
#: What a test preset (tiny, full-tiny) changes: tiny nets, short chunks, one
#: training start, two evaluation starts (0 and 4, for Fig. 14), a token B2.
_TEST: dict[str, object] = {
    "chunk_steps": 200, "hidden": (16, 16), "log_interval": 100,
    "s4_train_starts": (S0_TRAIN_START,), "eval_starts": (0, 4),
    "optimum_restarts": 1, "optimum_iterations": 2, "optimum_fine_iterations": 1}

#: The paper study's presets, by --preset; the first is the default.
PRESETS: dict[str, StudySpec] = {
    # The paper's study with seeds enough to rank it: 9 combos x 3 starts x 6
    # seeds and 6 S0 seeds, 168 agents: StudySpec's defaults, see README.
    "paper": StudySpec(),
    # A preview in under 10 minutes: 3 all-cue agents and the paper's top three
    # S4 cue sets (3 seeds each, one training start), trained long enough to soar
    # (12 agents: an even split over 2 or 4 devices).
    "quick": dataclasses.replace(
        StudySpec(), preset="quick", total_steps=20_000, s0_seeds=3, s4_seeds=3,
        s4_combos=(("tau", "V_w"), ("tau", "a_w"), ("tau",)), **_PREVIEW),
    # The paper's first scale, 88 agents (7 S0 seeds, 3 per S4 combination and
    # start), trained in real air (issue 23; docs/real-air-run), the last
    # snapshot kept.
    "real-air": dataclasses.replace(
        StudySpec(), preset="real-air", air="real", s0_seeds=7, s4_seeds=3,
        snapshot="last", sampled_air=True),
    # For the end-to-end tests: a handful of agents, a few chunks.
    "tiny": dataclasses.replace(
        StudySpec(), preset="tiny", total_steps=600, s0_seeds=2, s4_seeds=2,
        s4_combos=(("tau",), ("tau", "V_w")), **_TEST),
}


FULL_STEPS = 30_000
#: The full combinatorial study (B1, glider-sweep full): the 91 cue sets of
#: full_cue_sets() from S4's three training starts x 3 seeds (819 agents) with
#: the study's learner (StudySpec's: privileged critic, two past frames, an
#: update each step, 16 validation headings), 30,000 steps each. Keyed by
#: --preset; saved as "full", "full-quick" and "full-tiny".
_FULL = dataclasses.replace(
    StudySpec(), preset="full", total_steps=FULL_STEPS, s0_seeds=0, s4_seeds=3,
    s4_combos=full_cue_sets(), buffer_size=FULL_STEPS, group="B1")
#: Which cues a glider needs in real air (issue 35, glider-sweep full --preset
#: real-air): the 79 sets of real_air_cue_sets() x 3 seeds from the paper's
#: training start (237 agents), trained by the real-air preset's recipe (its
#: mixture and ramp, the last snapshot kept), B1's 30,000 steps each (the
#: real-air preset's 35,000 would take the command over its 90-minute budget on
#: the 2-core CPU); then S5 of every agent against docs/real-air-run/robust's
#: reference (sweeps.full_study.s5_stage).
_FULL_REAL_AIR = dataclasses.replace(
    _FULL, preset="full-real-air", air="real", snapshot="last", sampled_air=True,
    s4_combos=real_air_cue_sets(),
    s4_train_starts=(S0_TRAIN_START,))
#: B1's presets, by --preset; the first is the default.
FULL_PRESETS: dict[str, StudySpec] = {
    "full": _FULL,
    # Every output at a small budget: 91 sets x 1 start x 2 seeds (intervals
    # need two agents a set), 10k steps.
    "quick": dataclasses.replace(_FULL, preset="full-quick", total_steps=10_000,
                                 s4_seeds=2, buffer_size=10_000, **_PREVIEW),
    # For the end-to-end test: every set, tiny nets, two chunks.
    "tiny": dataclasses.replace(_FULL, preset="full-tiny", total_steps=400,
                                s4_seeds=2, buffer_size=400, **_TEST),
    "real-air": _FULL_REAL_AIR,
    # For the end-to-end test: every set in real air, tiny nets, two chunks.
    "real-air-tiny": dataclasses.replace(
        _FULL_REAL_AIR, preset="full-real-air-tiny", total_steps=400, s4_seeds=2,
        buffer_size=400, **_TEST),
}


def _check_fields(d: dict) -> None:
    """Every field of StudySpec present, none unknown, each of a JSON kind some
    preset has for it (lists for tuples, numbers, null). A spec from an older run
    folder is migrated first (sweeps.storage.schema.migrate_spec)."""
    names = [f.name for f in dataclasses.fields(StudySpec)]
    for name in names:
        if name not in d:
            raise ValueError(f"spec field {name!r} is missing; allowed: the fields "
                             "StudySpec.to_dict() writes")
    unknown = [k for k in d if k not in names]
    if unknown:
        raise ValueError(f"spec field {unknown[0]!r} is unknown; allowed: "
                         f"{', '.join(names)}")
    for name in names:
        kinds = {_kind(getattr(p, name))
                 for p in (*PRESETS.values(), *FULL_PRESETS.values())}
        if _kind(d[name]) not in kinds and not (
                kinds == {"a number"} and _kind(d[name]) == "an integer"):
            raise ValueError(f"spec field {name!r} = {d[name]!r} is "
                             f"{_kind(d[name])}; allowed: {' or '.join(sorted(kinds))}")


def _kind(value) -> str:
    """The JSON kind of a spec value, in words (tuples and lists alike)."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, int):
        return "an integer"
    if isinstance(value, float):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, list | tuple):
        return "a list"
    return type(value).__name__


def preset(name: str | None, presets: dict[str, StudySpec] = PRESETS) -> StudySpec:
    """The named preset (of ``presets``: PRESETS or FULL_PRESETS; None: the first,
    the command line's default); ValueError listing the allowed names otherwise."""
    if name is None:
        name = next(iter(presets))
    if name not in presets:
        raise ValueError(f"unknown preset {name!r}; allowed: {', '.join(presets)}")
    return presets[name]
