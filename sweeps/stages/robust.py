"""S5, beyond the paper: every saved agent of a run, the classical pilot (B3) and
the optimum (B2) flown from the eight evaluation starts in real air
(docs/study.md, S5). Each condition changes the paper's task in one way; the
numbers and their sources are in CONDITIONS' descriptions."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import jax
import numpy as np

from glider_jax import GaussianUpdraft
from glider_jax.allen import AllenUpdraft
from glider_jax.shear import ShearedWind
from glider_jax.thermals import GedeonUpdraft, ThermalField
from glider_jax.turbulence import von_karman_turbulence
from glider_jax.varied_air import TYPICAL_CUE_NOISE
from sweeps.spec import (
    AIR_CONDITIONS,
    EVAL_STARTS,
    RETIRED_AIR_CONDITIONS,
    AgentSpec,
    cue_label,
    eval_params,
)
from sweeps.stages.fly import RolloutBatch, flight_labels, fly, rows
from sweeps.stages.pilot import classical_flights

#: Sensor noise std per cue at the "low" level, SI units: glider_jax.varied_air's
#: TYPICAL_CUE_NOISE (about a hobby-grade IMU, pitot and variometer); "high"
#: doubles it.
NOISE_LOW = TYPICAL_CUE_NOISE


@dataclass(frozen=True)
class Condition:
    """An air condition: name, what it is, and its EnvParams changes
    (``changes(key)``; the key is one per evaluation start, so every pilot from a
    start meets the same frozen random field)."""

    name: str
    what: str
    changes: Callable[[jax.Array], dict]
    #: Whether the optimum's open-loop bound differs from the paper's air (cue
    #: noise leaves the air, and so the bound, as it is).
    own_optimum: bool = True
    #: The version of the air this condition draws: raised whenever the same
    #: key draws other air, so that B2 found in an older folder's air is not
    #: reused for it (glider-sweep robust --optimum-from checks it; folders
    #: that predate the field drew version 1).
    air_version: int = 1


def _field(field) -> Callable[[jax.Array], dict]:
    return lambda key: {"updraft": field}


#: Modes of S5's turbulence. Every cue's statistics are the cut spectrum's
#: whatever the count (glider_jax.turbulence); 64 keep B2's gradient descent
#: through the field to about 15 minutes a condition on a 2-core CPU.
TURBULENCE_MODES = 64


def _turbulence(intensity: str) -> Callable[[jax.Array], dict]:
    return lambda key: {"updraft": von_karman_turbulence(
        key, GaussianUpdraft(), intensity, n_modes=TURBULENCE_MODES)}


def _thermals(x, y, w0, radius, east=0.0, drift="none") -> ThermalField:
    return ThermalField(x_c=np.array(x, float), y_c=np.array(y, float),
                        w0=np.array(w0, float), radius=np.array(radius, float),
                        east=east, drift=drift)


CONDITIONS: tuple[Condition, ...] = (
    Condition("paper", "the paper's Gaussian, w0 8 m/s, spread 2500 m^2 (eq. 5)",
              _field(GaussianUpdraft())),
    Condition("gedeon", "Gedeon 1973's bell with its sink ring, w0 8 m/s, R 50 m",
              _field(GedeonUpdraft(w0=8.0, radius=50.0))),
    Condition("allen-100m", "Allen 2006, w* 2.06 m/s, z_i 1496.5 m, start at 100 m",
              _field(AllenUpdraft())),
    Condition("allen-300m", "Allen 2006 as above, start at 300 m",
              lambda key: {"updraft": AllenUpdraft(), "start_altitude": 300.0}),
    Condition("two-thermals", "Gaussians 8 and 6 m/s, R 50 m, at (0, 0) and "
              "(120, 80) m", _field(_thermals([0, 120], [0, 80], [8, 6], [50, 50]))),
    Condition("four-thermals", "Gaussians 8, 6, 5, 7 m/s, R 50, 45, 40, 55 m, at "
              "(0, 0), (120, 80), (-100, 100), (60, -130) m",
              _field(_thermals([0, 120, -100, 60], [0, 80, 100, -130], [8, 6, 5, 7],
                               [50, 45, 40, 55]))),
    Condition("lean-power", "the paper's thermal rising at 8 m/s from a fixed "
              "source, leaning east in a wind that grows with height by the "
              "Hellmann power law (exponent 1/7, 3 m/s at 100 m): its core is 33 m "
              "downwind at 100 m and the air drifts through it",
              _field(ShearedWind(u_ref=3.0, profile="power", carry="plume"))),
    Condition("shear-log", "the paper's thermal as a bubble carried east at the "
              "wind of 100 m, in a log-law wind (roughness 0.03 m, 5 m/s at "
              "100 m): above or below 100 m the air drifts through it",
              _field(ShearedWind(u_ref=5.0, profile="log", carry="bubble",
                                 z_drift=100.0))),
    Condition("turbulence-light", "the paper's thermal plus von Karman turbulence "
              "that varies in space (MIL-F-8785C light sigma_w and L_w at 100 m, "
              "64 modes cut at the span; a frozen field per start)",
              _turbulence("light"), air_version=2),  # 2: modes in log-k bands
    Condition("turbulence-moderate", "as above, moderate", _turbulence("moderate"),
              air_version=2),
    Condition("noise-low", "the paper's air, white noise on every cue (NOISE_LOW)",
              lambda key: {"cue_noise_std": NOISE_LOW}, own_optimum=False),
    Condition("noise-high", "the paper's air, twice NOISE_LOW",
              lambda key: {"cue_noise_std": 2.0 * NOISE_LOW}, own_optimum=False),
    # Retired: a bubble drifting with a uniform wind is the paper's task in the
    # bubble's frame (the glider drifts with it); flown by name only, so that
    # the folders that flew them redraw and resume.
    Condition("wind-2", "the paper's thermal as a bubble drifting east with a "
              "2 m/s wind", _field(_thermals([0], [0], [8], [50], 2.0, "bubble"))),
    Condition("wind-4", "as wind-2 with 4 m/s",
              _field(_thermals([0], [0], [8], [50], 4.0, "bubble"))),
)
NAMES = tuple(c.name for c in CONDITIONS)
assert NAMES == AIR_CONDITIONS + RETIRED_AIR_CONDITIONS, (
    "sweeps.spec.AIR_CONDITIONS and RETIRED_AIR_CONDITIONS list CONDITIONS' names")


def condition_key(seed: int, name: str) -> jax.Array:
    """The key of condition ``name`` in a robust run of ``seed``."""
    return jax.random.fold_in(jax.random.PRNGKey(seed), NAMES.index(name))


def condition_params(condition: Condition, s: int, live, key, start=None) -> object:
    """The EnvParams of a flight from evaluation start ``s`` (or from ``start``,
    m north and east, with start index s) in ``condition`` (its random air from
    fold_in(key, s): the same for every pilot)."""
    changes = condition.changes(jax.random.fold_in(key, s))
    start = EVAL_STARTS[s] if start is None else start
    return eval_params(start, live).replace(**changes).validate()


def agent_flights(condition: Condition, table: list[AgentSpec], key: jax.Array
                  ) -> RolloutBatch:
    """Every agent from the eight starts with its own cues in ``condition``."""
    batch = RolloutBatch()
    for a, agent in enumerate(table):
        for s, start in enumerate(EVAL_STARTS):
            params = condition_params(condition, s, agent.cues, key)
            batch.add(a, params, **flight_labels(condition.name,
                                                 cue_label(agent.cues), s, start))
    return batch


def fly_agents(policy, condition: Condition, table, key, env=None
               ) -> tuple[list[dict], np.ndarray]:
    """The agents' rows in ``condition`` (stage = the condition's name), flown in
    ``env`` (sweeps.recipe.flight_env of the run's spec), and each flight's
    actions (n, T, 2) in [-1, 1] (what B2's warm start replays)."""
    batch = agent_flights(condition, table, key)
    flown = fly(policy, batch, jax.random.fold_in(key, 1), env=env,
                label=condition.name)
    return rows(batch, flown, table), np.asarray(flown["trajectory"]["action"])


def fly_classical(condition: Condition, key) -> tuple[list[dict], np.ndarray]:
    """B3 from the eight starts in ``condition`` (the same air as the agents'):
    its rows and actions (8, T, 2)."""
    starts = range(len(EVAL_STARTS))
    params = [condition_params(condition, s, (), key) for s in starts]
    out, traj = classical_flights(params, list(starts), jax.random.fold_in(key, 2),
                                  stage=condition.name)
    return out, np.asarray(traj["action"])


def optimum_R(condition: Condition, key, restarts: int, iterations: int | None,
              fine_iterations: int | None, init_actions=None) -> np.ndarray:
    """B2's R (8,) from the eight starts in ``condition`` (the same flights' air):
    ``restarts`` random initialisations each, or, given ``init_actions`` (8, m,
    T, 2), those m sequences per start alone (restarts is then ignored)."""
    from pilots.optimum import optimise_starts

    params = [condition_params(condition, s, (), key)
              for s in range(len(EVAL_STARTS))]
    if init_actions is not None:
        restarts = int(np.shape(init_actions)[1])
    result = optimise_starts(params, jax.random.fold_in(key, 7), restarts=restarts,
                             iterations=iterations, fine_iterations=fine_iterations,
                             init_actions=init_actions)
    return np.asarray(result.R, np.float64)


#: The agents' flights per start that seed B2's warm start (the best by R),
#: besides the classical pilot's.
WARM_AGENT_FLIGHTS = 3


def warm_starts(rows: list[dict], actions: np.ndarray, n_starts: int,
                agents_per_start: int = WARM_AGENT_FLIGHTS
                ) -> tuple[np.ndarray, np.ndarray]:
    """The action sequences that seed B2's warm start, (n_starts, m, T, 2) with
    m = agents_per_start + 1: per start, B3's flight and the best agents'
    (padded with the best flight where fewer flew), and the best finite R flown
    from each start (n_starts,), J/kg. ``rows`` and ``actions`` (n, T, 2) are
    the flights in the same order (agents' and B3's)."""
    seeds, best = [], []
    for s in range(n_starts):
        here = [i for i, r in enumerate(rows) if int(r["eval_start"]) == s
                and not r.get("nonfinite") and np.isfinite(r["R"])]
        if not here:
            raise ValueError(f"no finite flight from evaluation start {s}: B2's "
                             "warm start needs one")
        by_r = sorted(here, key=lambda i: -rows[i]["R"])
        pilot = [i for i in by_r if rows[i]["agent_group"] == "B3"][:1]
        agents_here = [i for i in by_r if rows[i]["agent_group"] != "B3"]
        chosen = (pilot + agents_here[:agents_per_start])
        chosen += [by_r[0]] * (agents_per_start + 1 - len(chosen))
        seeds.append(np.clip(actions[chosen], -1.0, 1.0))
        best.append(rows[by_r[0]]["R"])
    return np.stack(seeds), np.asarray(best, np.float64)


def fair_optimum(random_R: np.ndarray, warm_R: np.ndarray, flown_R: np.ndarray
                 ) -> np.ndarray:
    """The reference S5 scores against, (8,) J/kg: per start the best of B2 from
    random restarts, B2 warm-started from the flown flights, and the best flight
    flown there, so at least as good as every pilot flown from that start. An
    open-loop bound with foreknowledge of the air (every gust included)."""
    return np.maximum(np.maximum(random_R, warm_R), flown_R)


__all__ = ["CONDITIONS", "NAMES", "NOISE_LOW", "Condition", "agent_flights",
           "WARM_AGENT_FLIGHTS", "condition_key", "condition_params", "fair_optimum",
           "fly_agents", "fly_classical", "optimum_R", "warm_starts"]
