"""S5, beyond the paper: every saved agent of a run, the classical pilot (B3) and
the optimum (B2) flown from the eight evaluation starts in real air
(docs/study.md, S5). A condition is an air of the one registry (sweeps.airs),
each changing the paper's task in one way; the numbers and their sources are
in the entries' descriptions."""

from __future__ import annotations

import jax
import numpy as np

from glider_jax.varied_air import TYPICAL_CUE_NOISE
from sweeps.airs import AIR_TABLE, NAMES, TURBULENCE_MODES, Air
from sweeps.spec import EVAL_STARTS, AgentSpec, cue_label, eval_params
from sweeps.stages.fly import RolloutBatch, flight_labels, fly, rows
from sweeps.stages.pilot import classical_flights

#: Sensor noise std per cue at the "low" level, SI units: glider_jax.varied_air's
#: TYPICAL_CUE_NOISE (about a hobby-grade IMU, pitot and variometer); "high"
#: doubles it.
NOISE_LOW = TYPICAL_CUE_NOISE

#: S5's conditions are the airs of the one registry (sweeps.airs): every entry,
#: in the order that gives each its key.
CONDITIONS: tuple[Air, ...] = AIR_TABLE


def condition_key(seed: int, name: str) -> jax.Array:
    """The key of condition ``name`` in a robust run of ``seed``."""
    return jax.random.fold_in(jax.random.PRNGKey(seed), NAMES.index(name))


def condition_params(condition: Air, s: int, live, key, start=None) -> object:
    """The EnvParams of a flight from evaluation start ``s`` (or from ``start``,
    m north and east, with start index s) in ``condition`` (its random air from
    fold_in(key, s): the same for every pilot)."""
    changes = condition.changes(jax.random.fold_in(key, s))
    start = EVAL_STARTS[s] if start is None else start
    return eval_params(start, live).replace(**changes).validate()


def agent_flights(condition: Air, table: list[AgentSpec], key: jax.Array
                  ) -> RolloutBatch:
    """Every agent from the eight starts with its own cues in ``condition``."""
    batch = RolloutBatch()
    for a, agent in enumerate(table):
        for s, start in enumerate(EVAL_STARTS):
            params = condition_params(condition, s, agent.cues, key)
            batch.add(a, params, **flight_labels(condition.name,
                                                 cue_label(agent.cues), s, start))
    return batch


def fly_agents(policy, condition: Air, table, key, env=None
               ) -> tuple[list[dict], np.ndarray]:
    """The agents' rows in ``condition`` (stage = the condition's name), flown in
    ``env`` (sweeps.recipe.flight_env of the run's spec), and each flight's
    actions (n, T, 2) in [-1, 1] (what B2's warm start replays)."""
    batch = agent_flights(condition, table, key)
    flown = fly(policy, batch, jax.random.fold_in(key, 1), env=env,
                label=condition.name)
    return rows(batch, flown, table), np.asarray(flown["trajectory"]["action"])


def fly_classical(condition: Air, key) -> tuple[list[dict], np.ndarray]:
    """B3 from the eight starts in ``condition`` (the same air as the agents'):
    its rows and actions (8, T, 2)."""
    starts = range(len(EVAL_STARTS))
    params = [condition_params(condition, s, (), key) for s in starts]
    out, traj = classical_flights(params, list(starts), jax.random.fold_in(key, 2),
                                  stage=condition.name)
    return out, np.asarray(traj["action"])


def _optimise(condition: Air, key, restarts: int, iterations: int | None,
              fine_iterations: int | None, init_actions=None):
    """B2 from the eight starts in ``condition``: (their EnvParams, the
    OptimumResult over the starts)."""
    from pilots.optimum import optimise_starts

    params = [condition_params(condition, s, (), key)
              for s in range(len(EVAL_STARTS))]
    if init_actions is not None:
        restarts = int(np.shape(init_actions)[1])
    return params, optimise_starts(
        params, jax.random.fold_in(key, 7), restarts=restarts, iterations=iterations,
        fine_iterations=fine_iterations, init_actions=init_actions)


def optimum_R(condition: Air, key, restarts: int, iterations: int | None,
              fine_iterations: int | None, init_actions=None) -> np.ndarray:
    """B2's R (8,) from the eight starts in ``condition`` (the same flights' air):
    ``restarts`` random initialisations each, or, given ``init_actions`` (8, m,
    T, 2), those m sequences per start alone (restarts is then ignored)."""
    result = _optimise(condition, key, restarts, iterations, fine_iterations,
                       init_actions)[1]
    return np.asarray(result.R, np.float64)


def warm_optimum(condition: Air, key, iterations: int | None,
                 fine_iterations: int | None, init_actions, window_steps: int
                 ) -> tuple[np.ndarray, np.ndarray | None]:
    """B2 warm-started from ``init_actions`` (8, m, T, 2) alone, then (window_steps
    > 0) its best sequence refined in receding windows of that many steps
    (pilots.receding): (warm R (8,), refined R (8,) or None), J/kg."""
    params, result = _optimise(condition, key, 0, iterations, fine_iterations,
                               init_actions)
    warm = np.asarray(result.R, np.float64)
    if window_steps <= 0:
        return warm, None
    from pilots.receding import WindowSettings, refine_starts

    ws = WindowSettings(steps=window_steps, stride=max(1, window_steps // 2))
    refined = np.asarray(refine_starts(params, result.actions, ws)[1], np.float64)
    return warm, refined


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


def fair_optimum(random_R: np.ndarray, warm_R: np.ndarray, flown_R: np.ndarray,
                 refined_R: np.ndarray | None = None) -> np.ndarray:
    """The reference S5 scores against, (8,) J/kg: per start the best of B2 from
    random restarts, B2 warm-started from the flown flights (and refined in
    receding windows, where given), and the best flight flown there, so at least
    as good as every pilot flown from that start. An open-loop bound with
    foreknowledge of the air (every gust included)."""
    fair = np.fmax(np.fmax(random_R, warm_R), flown_R)  # fmax: a NaN source loses
    return fair if refined_R is None else np.fmax(fair, refined_R)


__all__ = ["CONDITIONS", "NAMES", "NOISE_LOW", "TURBULENCE_MODES", "Air",
           "agent_flights", "WARM_AGENT_FLIGHTS", "condition_key",
           "condition_params", "fair_optimum", "fly_agents", "fly_classical",
           "optimum_R", "warm_optimum", "warm_starts"]
