"""The paper's figures from a run folder (matplotlib, Agg). Degrees at this edge."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from sweeps.spec import EVAL_STARTS, S4_COMBOS, cue_label  # noqa: E402
from sweeps.storage.checkpoints import load_metrics  # noqa: E402

FIGURES = "figures"


def _save(fig, folder: Path, name: str) -> None:
    fig.tight_layout()
    fig.savefig(folder / name, dpi=110)
    plt.close(fig)


def _valid(traj, key, i):
    """Steps of flight i that belong to its episode (key 'reference_*'/'s4_*')."""
    prefix = key.split("_")[0]
    return traj[key][i][traj[f"{prefix}_valid"][i].astype(bool)]


def _ref(traj, start: int) -> int:
    """Row of the reference flights that flew evaluation start ``start``."""
    return int(np.flatnonzero(traj["reference_start"] == start)[0])


def fig07_reference(traj, folder: Path) -> None:
    """Side and top view of the all-cue agent from (-50, -50), by airspeed."""
    i = _ref(traj, 0)
    pos, v = _valid(traj, "reference_pos_ned", i), _valid(traj, "reference_airspeed",
                                                         i)
    fig, (side, top) = plt.subplots(1, 2, figsize=(11, 4.5))
    sc = side.scatter(pos[:, 0], -pos[:, 2], c=v, s=8, cmap="viridis")
    side.set(xlabel="x north (m)", ylabel="altitude (m)", title="(a) side view")
    top.scatter(pos[:, 1], pos[:, 0], c=v, s=8, cmap="viridis")
    top.set(xlabel="y east (m)", ylabel="x north (m)", title="(b) top view",
            aspect="equal")
    fig.colorbar(sc, ax=[side, top], label="airspeed (m/s)")
    fig.savefig(folder / "fig07_reference_flight.png", dpi=110)
    plt.close(fig)


def _strip(ax, table: dict, title: str, ylabel: str = "R (J/kg)") -> None:
    labels = list(table)
    for i, k in enumerate(labels):
        r = np.asarray(table[k], float)
        ax.scatter(np.full(r.shape, i), r, s=14, alpha=0.8)
        ax.plot([i - 0.3, i + 0.3], [np.nanmean(r)] * 2, "k-", lw=1.5)
    ax.set_xticks(range(len(labels)), labels, rotation=60, fontsize=8)
    ax.set(title=title, ylabel=ylabel)
    ax.grid(axis="y", alpha=0.3)


def fig_strips(summary: dict, folder: Path) -> None:
    """Figs. 8, 10, 12, 13: R over the eight starts per cue setting."""
    pairs = summary["s3_pairs"]
    specs = [
        ("fig08_missing_cue.png", summary["s1_missing"],
         "Fig. 8: one cue held (R_avg over the five fixed values)"),
        ("fig10_single_cue.png", summary["s2_single"],
         "Fig. 10: one cue live (best fixed value)"),
        ("fig12_tau_pairs.png", {k: v for k, v in pairs.items() if "tau" in
                                 k.split("+")}, "Fig. 12: tau + X live"),
        ("fig13_aw_pairs.png", {k: v for k, v in pairs.items() if "a_w" in
                                k.split("+")}, "Fig. 13: a_w + X live"),
    ]
    for name, table, title in specs:
        fig, ax = plt.subplots(figsize=(9, 4))
        _strip(ax, table, title)
        _save(fig, folder, name)


def fig14_attitude(traj, folder: Path) -> None:
    """Pitch and roll over time from (-50, -50) and (50, 50)."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    for ax, s in zip(axes, (0, 4), strict=True):
        e = np.degrees(_valid(traj, "reference_euler", _ref(traj, s)))
        t = np.arange(1, len(e) + 1)
        ax.plot(t, e[:, 1], label="pitch theta")
        ax.plot(t, e[:, 0], label="roll")
        ax.set(title=f"start {EVAL_STARTS[s]}", xlabel="t (s)", ylabel="deg")
        ax.legend()
    _save(fig, folder, "fig14_attitude.png")


def fig16_retrained(summary: dict, folder: Path) -> None:
    """Grouped bars: mean R over the eight starts per combo and training start."""
    groups = summary["s4_groups"]
    order = [cue_label(c) for c in S4_COMBOS]
    combos = sorted(dict.fromkeys(k.split("@")[0] for k in groups),
                    key=lambda c: order.index(c) if c in order else len(order))
    starts = list(dict.fromkeys(k.split("@")[1] for k in groups))
    width = 0.8 / max(len(starts), 1)
    fig, ax = plt.subplots(figsize=(10, 4))
    for j, s in enumerate(starts):
        vals = [groups.get(f"{c}@{s}", {}).get("best_mean", np.nan) for c in combos]
        ax.bar(np.arange(len(combos)) + j * width, vals, width, label=f"trained at {s}")
    ax.set_xticks(np.arange(len(combos)) + 0.4 - width / 2, combos, rotation=30)
    ax.set(ylabel="mean R over 8 starts (J/kg)", title="Fig. 16: retrained agents")
    ax.legend(fontsize=8)
    _save(fig, folder, "fig16_retrained.png")


def fig17_trajectories(summary: dict, traj, folder: Path) -> None:
    """Top views of the best tau+V_w and tau+a_w agents from the eight starts."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 5))
    agents = traj["s4_agent"]
    for ax, combo in zip(axes, ("tau+V_w", "tau+a_w"), strict=True):
        best = [v for k, v in summary["s4_groups"].items() if k.startswith(combo + "@")]
        ax.set(title=combo, xlabel="y east (m)", ylabel="x north (m)", aspect="equal")
        if not best:
            continue
        agent = max(best, key=lambda g: g["best_mean"])["best_agent"]
        for i in np.flatnonzero(agents == agent):
            p = _valid(traj, "s4_pos_ned", i)
            ax.plot(p[:, 1], p[:, 0], lw=0.8)
        ax.plot(0, 0, "k+", ms=12)
    _save(fig, folder, "fig17_trajectories.png")


def fig_yardsticks(run_path: Path, traj, folder: Path) -> None:
    """Top views from two starts: the optimum (B2), the best all-cue agent and
    the classical pilot (B3)."""
    opt_file = run_path / "optimum" / "optimum_trajectories.npz"
    opt = dict(np.load(opt_file)) if opt_file.is_file() else None
    fig, axes = plt.subplots(1, 2, figsize=(11, 5))
    for ax, s in zip(axes, (0, 4), strict=True):
        start = EVAL_STARTS[s]
        p = _valid(traj, "reference_pos_ned", _ref(traj, s))
        ax.plot(p[:, 1], p[:, 0], label="best all-cue agent")
        b = int(np.flatnonzero(traj["b3_start"] == s)[0])
        q = _valid(traj, "b3_pos_ned", b)
        ax.plot(q[:, 1], q[:, 0], label="classical pilot (B3)")
        if opt is not None:
            i = int(np.argmin(np.abs(opt["start_xy"] - start).sum(axis=1)))
            o = opt["pos_ned"][i]
            ax.plot(o[:, 1], o[:, 0], "k--", lw=1, label="optimum (B2)")
        ax.plot(0, 0, "r+", ms=12)
        ax.set(title=f"start {start[0]:.0f}, {start[1]:.0f} m", xlabel="y east (m)",
               ylabel="x north (m)", aspect="equal")
        ax.legend(fontsize=8)
    _save(fig, folder, "fig_yardsticks.png")


def training_curves(run_path: Path, folder: Path) -> None:
    metrics = load_metrics(run_path)
    meta = json.loads((run_path / "agents" / "agents.json").read_text())
    fig, ax = plt.subplots(figsize=(9, 4))
    labels = [cue_label(a["cues"]) for a in meta["agents"]]
    for label in dict.fromkeys(labels):
        rows = [i for i, lab in enumerate(labels) if lab == label]
        curve = np.nanmean(metrics["mean_return"][rows], axis=0)
        steps = np.arange(1, len(curve) + 1) * meta["config"]["log_interval"]
        ax.plot(steps, curve, label=label)
    ax.set(xlabel="environment steps per agent (1 s each)",
           ylabel="mean training-episode R (J/kg)",
           title="Training curves (mean over the group's agents)")
    ax.legend(fontsize=7, ncol=2)
    _save(fig, folder, "training_curves.png")


def make_all(run_path: Path) -> list[Path]:
    """Write every figure into run_path/figures; returns their paths."""
    folder = run_path / FIGURES
    folder.mkdir(exist_ok=True)
    summary = json.loads((run_path / "results.json").read_text())["summary"]
    traj = dict(np.load(run_path / "trajectories.npz"))
    fig07_reference(traj, folder)
    fig_strips(summary, folder)
    fig14_attitude(traj, folder)
    fig16_retrained(summary, folder)
    fig17_trajectories(summary, traj, folder)
    fig_yardsticks(run_path, traj, folder)
    training_curves(run_path, folder)
    return sorted(folder.glob("*.png"))
