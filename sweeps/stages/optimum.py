"""B2: the reachable bound R for each of the eight evaluation starts (paper Fig. 6;
docs/study.md, B2).

``run_optimum(out_dir)`` optimises the 100 open-loop setpoint pairs from every start
in one compiled call (pilots.optimum.optimise_starts) and writes

- ``optimum.csv``: one row per start: start_x, start_y (m), R (J/kg, exact), steps
  (the steps R sums), init_R (J/kg, the best initialisation), pitch_deg and
  roll_deg (JSON lists of the 100 setpoints, degrees at this edge only);
- ``optimum_trajectories.npz``: per start (leading axis 8) pos_ned (m), altitude
  (m), airspeed (m/s), alpha (rad), euler (rad), reward (J/kg), counted, actions
  and setpoints_rad (rad), with the start coordinates.

For two CPU cores, set XLA_FLAGS=--xla_force_host_platform_device_count=2 before
jax is imported: the starts are then sharded over both.
"""

from __future__ import annotations

import csv
import json
import time
from pathlib import Path

import numpy as np

from sweeps.spec import EVAL_STARTS
from sweeps.storage.schema import OPTIMUM_CSV, OPTIMUM_TRAJECTORIES

CSV_NAME = OPTIMUM_CSV
TRAJECTORIES_NAME = OPTIMUM_TRAJECTORIES
COLUMNS = ("start_x", "start_y", "R", "steps", "init_R", "pitch_deg", "roll_deg")


def _result_rows(result, starts) -> list[dict]:
    deg = 180.0 / np.pi
    setpoints = np.asarray(result.setpoints_rad, np.float64) * deg
    rows = []
    for i, (x, y) in enumerate(starts):
        rows.append({
            "start_x": float(x), "start_y": float(y),
            "R": float(result.R[i]), "steps": int(result.steps[i]),
            "init_R": float(result.init_R[i]),
            "pitch_deg": json.dumps(np.round(setpoints[i, :, 0], 4).tolist()),
            "roll_deg": json.dumps(np.round(setpoints[i, :, 1], 4).tolist()),
        })
    return rows


def _save_trajectories(path: Path, result, starts) -> None:
    traj = result.trajectory
    np.savez_compressed(
        path, start_xy=np.asarray(starts, np.float64),
        R=np.asarray(result.R), actions=np.asarray(result.actions),
        setpoints_rad=np.asarray(result.setpoints_rad),
        **{name: np.asarray(getattr(traj, name)) for name in
           ("pos_ned", "altitude", "airspeed", "alpha", "euler", "reward",
            "counted")},
    )


def run_optimum(out_dir: Path, *, restarts: int = 64, iterations: int | None = None,
                fine_iterations: int | None = None, key_seed: int = 0,
                starts=EVAL_STARTS, **settings) -> list[dict]:
    """Optimise from each start, write optimum.csv and optimum_trajectories.npz in
    out_dir, and return the CSV rows (dicts keyed by COLUMNS, R in J/kg).

    restarts: initialisations per start; iterations / fine_iterations: Adam steps of
    the coarse / fine phase (None: pilots.optimum's defaults); key_seed: the
    seed of the restarts' key. Raises FileExistsError if optimum.csv exists.
    """
    out_dir = Path(out_dir)
    csv_path = out_dir / CSV_NAME
    if csv_path.exists():
        raise FileExistsError(f"{csv_path} already exists; refusing to overwrite "
                              "it: choose a new output folder")
    import jax

    from glider_jax import make_env_params
    from pilots.optimum import optimise_starts
    from sweeps.distributed import is_main, to_host

    params = [make_env_params(start_x=x, start_y=y) for x, y in starts]
    t0 = time.perf_counter()
    result = optimise_starts(params, jax.random.PRNGKey(key_seed), restarts=restarts,
                             iterations=iterations, fine_iterations=fine_iterations,
                             **settings)
    result = to_host(result)  # gathered when the starts span several processes
    seconds = time.perf_counter() - t0
    rows = _result_rows(result, starts)
    if is_main():  # process 0 writes
        out_dir.mkdir(parents=True, exist_ok=True)
        _save_trajectories(out_dir / TRAJECTORIES_NAME, result, starts)
        with csv_path.open("x", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=COLUMNS)
            writer.writeheader()
            writer.writerows(rows)
    for row in rows:
        row["seconds"] = seconds
    return rows
