"""What one B1 cue set has that another lacks: both sets' agents flown from the
same evaluation starts with the same keys, their ground tracks, distance to the
thermal's centre, bank and cue traces side by side (issue 33 item 2: B1's best
pair against the paper's tau + V_w).

    python research/pair_traces.py RUN SET_A SET_B --out DIR

RUN is a finished B1 folder with its agents (glider-sweep full); SET_A and
SET_B are results.csv labels such as tau+V_h. Writes DIR/pair_traces.png and
DIR/pair_traces.md (per set and start: R, the mean distance to the centre over
the last 50 s and the mean bank over them, of the flights that flew all 100 s).
The paper's thermal is centred at (0, 0) (glider_jax.updraft).
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

import jax
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from glider_jax import CUE_NAMES  # noqa: E402
from sweeps.analysis.combinatorial import cues_of  # noqa: E402
from sweeps.recipe import flight_env, learner_config  # noqa: E402
from sweeps.spec import EVAL_STARTS, StudySpec  # noqa: E402
from sweeps.stages.fly import fly  # noqa: E402
from sweeps.stages.mask import own_cue_flights  # noqa: E402
from sweeps.storage.policies import load_policies  # noqa: E402
from sweeps.storage.rundir import RunDir  # noqa: E402
from sweeps.storage.schema import AGENTS  # noqa: E402

#: The last seconds of a flight that its circling statistics cover.
LATE_S = 50
#: The key of every flight here (the same for both sets: the same air and noise).
SEED = 33


def _flights(run: Path, label: str) -> dict:
    """Every agent of the set ``label`` flown from every evaluation start."""
    spec = StudySpec.from_dict(RunDir.spec_of(run))
    policy, table, _ = load_policies(run / AGENTS, learner_config)
    cues = cues_of(label)
    chosen = [i for i, a in enumerate(table) if frozenset(a.cues) == cues]
    if not chosen:
        sys.exit(f"{label!r}: no agent of {run} has these cues")
    batch = own_cue_flights(table, chosen, "B1", spec.eval_starts)
    flown = fly(policy, batch, jax.random.PRNGKey(SEED), env=flight_env(spec),
                label=label)
    info, valid = flown["trajectory"]["info"], flown["trajectory"]["valid"]
    return {"R": flown["R"],
            "start": np.array([lab["eval_start"] for lab in batch.labels]),
            "pos": info["pos_ned"], "euler": info["euler"],
            "cues": info["cues_si"], "valid": valid.astype(bool),
            "live": [CUE_NAMES.index(c) for c in sorted(cues)]}


def _distance_bank(f: dict) -> tuple[np.ndarray, np.ndarray]:
    """Per flight and step: distance to the centre (m) and |bank| (deg), NaN
    after the flight ended."""
    dist = np.linalg.norm(f["pos"][..., :2], axis=-1)
    bank = np.degrees(np.abs(f["euler"][..., 0]))
    return np.where(f["valid"], dist, np.nan), np.where(f["valid"], bank, np.nan)


def _late_stats(f: dict) -> dict[str, np.ndarray]:
    """Per flight: distance to the centre (m) and |bank| (deg), means over the
    last LATE_S steps it flew; NaN for a flight that ended before them."""
    dist, bank = _distance_bank(f)
    late = f["valid"].copy()
    late[:, :-LATE_S] = False
    late &= f["valid"][:, -1:]  # flights that reached the end
    with warnings.catch_warnings():  # a flight that ended early: NaN
        warnings.simplefilter("ignore", RuntimeWarning)
        return {"distance_m": np.nanmean(np.where(late, dist, np.nan), 1),
                "bank_deg": np.nanmean(np.where(late, bank, np.nan), 1)}


def _table(name: str, f: dict) -> list[str]:
    stats = _late_stats(f)
    full = f["valid"][:, -1]
    lines = [f"### {name}", "", "| start | flights | flew 100 s | mean R (J/kg) | "
             "distance to "
             f"centre, last {LATE_S} s (m) | bank, last {LATE_S} s (deg) |",
             "|---:|---:|---:|---:|---:|---:|"]
    for s in sorted(set(f["start"].tolist())):
        m = f["start"] == s
        lines.append(f"| {s} | {m.sum()} | {full[m].sum()} | {f['R'][m].mean():,.0f} | "
                     f"{np.nanmean(stats['distance_m'][m]):.0f} | "
                     f"{np.nanmean(stats['bank_deg'][m]):.1f} |")
    lines.append(f"| all | {len(f['R'])} | {full.sum()} | {f['R'].mean():,.0f} | "
                 f"{np.nanmean(stats['distance_m']):.0f} | "
                 f"{np.nanmean(stats['bank_deg']):.1f} |")
    return lines + [""]


def _draw(sets: dict[str, dict], out: Path) -> None:
    """Ground tracks of each set's best flight per start, distance and bank
    over time (medians over the set's flights), and the cue traces of the best
    flight from start 0."""
    fig, ax = plt.subplots(2, 3, figsize=(15, 9))
    for col, (name, f) in enumerate(sets.items()):
        for s in sorted(set(f["start"].tolist())):
            m = np.flatnonzero(f["start"] == s)
            best = m[np.argmax(f["R"][m])]
            p = f["pos"][best][f["valid"][best]]
            ax[0, col].plot(p[:, 1], p[:, 0], lw=0.8, label=f"start {s}")
        ax[0, col].set(title=f"{name}: best flight per start (north up)",
                       xlabel="east (m)", ylabel="north (m)", aspect="equal")
        t = np.arange(f["pos"].shape[1])
        dist, bank = _distance_bank(f)
        ax[1, 0].plot(t, np.nanmedian(dist, 0), label=name)
        ax[1, 1].plot(t, np.nanmedian(bank, 0), label=name)
        first = np.flatnonzero(f["start"] == f["start"].min())
        best = first[np.argmax(f["R"][first])]
        for c in f["live"]:
            ax[0, 2].plot(t, f["cues"][best, :, c], label=f"{name}: {CUE_NAMES[c]}")
    ax[1, 0].set(title="distance to the centre, median (m)", xlabel="t (s)")
    ax[1, 1].set(title="|bank|, median (deg)", xlabel="t (s)")
    ax[0, 2].set(title="live cues of each set's best flight from the first start "
                 "(SI)", xlabel="t (s)")
    for a in (ax[1, 0], ax[1, 1], ax[0, 2], ax[0, 0]):
        a.legend(fontsize=7)
    ax[1, 2].axis("off")
    fig.tight_layout()
    fig.savefig(out, dpi=90)
    plt.close(fig)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("run", type=Path)
    parser.add_argument("set_a")
    parser.add_argument("set_b")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)
    sets = {label: _flights(args.run, label) for label in (args.set_a, args.set_b)}
    args.out.mkdir(parents=True, exist_ok=True)
    _draw(sets, args.out / "pair_traces.png")
    starts = ", ".join(f"{k}: ({x:.0f}, {y:.0f}) m" for k, (x, y)
                       in enumerate(EVAL_STARTS))
    lines = [f"# {args.set_a} beside {args.set_b}", "",
             f"Every agent of each set in {args.run} from its evaluation starts "
             f"({starts}), the same key {SEED} for both; research/pair_traces.py.",
             "", *[line for name, f in sets.items() for line in _table(name, f)]]
    (args.out / "pair_traces.md").write_text("\n".join(lines))
    print(f"wrote {args.out / 'pair_traces.md'}")


if __name__ == "__main__":
    main()
