"""B3: the classical thermalling pilot (pilots.thermalling) from the evaluation
starts, in the agents' air, as rows with the agents' columns."""

from __future__ import annotations

import jax
import numpy as np

from glider_jax import SoaringEnv
from glider_jax.sharding import stack_trees
from pilots.thermalling import ThermallingPilot, fly_pilot
from sweeps.spec import EVAL_STARTS, eval_params
from sweeps.stages.fly import PILOT_IDENTITY, flight_labels, row


def pilot_flights(starts, key: jax.Array) -> tuple[list[dict], dict[str, np.ndarray]]:
    """Fly the pilot from ``starts`` (indices into EVAL_STARTS), all cues shown.

    Returns its rows and its trajectories (b3_pos_ned, b3_valid, b3_start).
    """
    env = SoaringEnv()
    params = stack_trees([eval_params(EVAL_STARTS[s], ()) for s in starts])
    keys = jax.random.split(key, len(starts))
    ret, traj = jax.jit(jax.vmap(lambda p, k: fly_pilot(ThermallingPilot(), env, p,
                                                        k)))(params, keys)
    ret, traj = np.asarray(ret), jax.tree.map(np.asarray, traj)
    valid = traj["valid"].astype(bool)
    out = [row(flight_labels("B3", "classical", s, EVAL_STARTS[s]), PILOT_IDENTITY,
               ret[i], valid[i].sum(), valid[i].all())
           for i, s in enumerate(starts)]
    return out, {"b3_pos_ned": traj["pos_ned"], "b3_valid": traj["valid"],
                 "b3_start": np.asarray(starts)}
