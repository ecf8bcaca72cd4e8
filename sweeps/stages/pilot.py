"""B3: the classical thermalling pilot (pilots.thermalling) from the evaluation
starts, in the agents' air, as rows with the agents' columns."""

from __future__ import annotations

import jax
import numpy as np

from glider_jax import SoaringEnv
from glider_jax.sharding import stack_trees
from pilots.thermalling import ThermallingPilot, fly_pilot
from sweeps.spec import EVAL_STARTS, eval_params
from sweeps.stages.fly import PILOT_IDENTITY, end_reason, flight_labels, row
from sweeps.storage.schema import Flights


def classical_flights(params_list, starts, key: jax.Array, stage: str = "B3"
                      ) -> tuple[list[dict], dict[str, np.ndarray]]:
    """Fly the pilot once per EnvParams of ``params_list``, from ``starts``
    (their indices into EVAL_STARTS), vmapped in one call; its rows (labelled
    ``stage``) and its trajectories."""
    env = SoaringEnv()
    keys = jax.random.split(key, len(starts))
    ret, traj = jax.jit(jax.vmap(lambda p, k: fly_pilot(ThermallingPilot(), env, p,
                                                        k)))(stack_trees(params_list),
                                                             keys)
    ret, traj = np.asarray(ret), jax.tree.map(np.asarray, traj)
    valid = traj["valid"].astype(bool)
    out = []
    for i, s in enumerate(starts):
        last = max(int(valid[i].sum()) - 1, 0)
        broken = bool(traj["nonfinite"][i].any())
        end = end_reason(params_list[i], bool(valid[i].all()), broken,
                         traj["altitude"][i, last], traj["airspeed"][i, last],
                         traj["alpha"][i, last])
        out.append({**row(flight_labels(stage, "classical", s, EVAL_STARTS[s]),
                          PILOT_IDENTITY, ret[i], valid[i].sum(), valid[i].all(),
                          broken), "end": end})
    return out, traj


def pilot_flights(starts, key: jax.Array) -> tuple[list[dict], Flights]:
    """Fly the pilot from ``starts`` (indices into EVAL_STARTS), all cues shown.

    Returns its rows and its flights (positions and valid steps).
    """
    params = [eval_params(EVAL_STARTS[s], ()) for s in starts]
    out, traj = classical_flights(params, starts, key)
    return out, Flights(traj["pos_ned"], traj["valid"])
