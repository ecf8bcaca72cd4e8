"""Summarise real_air_probe.py results: python real_air_summary.py RUN [RUN...]

Per run: per chunk the training metrics (episodes per seed, mean episode length,
last training-episode R), validation R in the paper's air, the in-distribution R
and end reasons per kind of air; then S5 per evaluated chunk (mean and per-seed
R / B2) and the issue's bars; and the snapshot each selection rule keeps.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

KINDS = ("paper", "gaussian", "gedeon", "allen")
REASONS = ("survived", "low", "slow", "fast", "stall", "other")
NON_PAPER = ("gedeon", "allen-100m", "allen-300m", "two-thermals", "four-thermals",
             "wind-2", "wind-4", "turbulence-light", "turbulence-moderate",
             "noise-low", "noise-high")
B2 = {"paper": 6362, "gedeon": 3899, "allen-100m": 1371, "allen-300m": 1563,
      "two-thermals": 6328, "four-thermals": 6377, "wind-2": 6362, "wind-4": 6362,
      "turbulence-light": 4422, "turbulence-moderate": 2011, "noise-low": 6362,
      "noise-high": 6362}


def dist_table(d):
    R = np.asarray(d["R"])  # (seeds, draws)
    reason = np.asarray(d["reason"])
    kind = np.asarray(d["kind"])
    rec = np.asarray(d["record"])
    out = {}
    groups = {k: kind == i for i, k in enumerate(KINDS)}
    groups["turb>0.5"] = rec[:, 3] > 0.5
    groups["turb<=0.5"] = rec[:, 3] <= 0.5
    groups["multi"] = rec[:, 1] > 1
    for name, sel in groups.items():
        if sel.sum() == 0:
            continue
        r = reason[:, sel]
        out[name] = (int(sel.sum()), float(R[:, sel].mean()),
                     {REASONS[i]: round(float((r == i).mean()), 2)
                      for i in range(len(REASONS)) if (r == i).any()})
    return out


def bars(s5):
    ratio = {k: np.asarray(v["ratio"]) for k, v in s5.items()}
    med = {k: float(np.median(v)) for k, v in ratio.items()}
    mean = {k: float(np.mean(v)) for k, v in ratio.items()}
    non = [k for k in NON_PAPER if k in ratio]
    return {"median>=0.6 everywhere": all(med[k] >= 0.6 for k in non),
            "worst median": min(((med[k], k) for k in non), default=None),
            "mean over non-paper": (float(np.mean([mean[k] for k in non]))
                                    if non else None),
            "paper mean": mean.get("paper")}


def show(path: Path):
    r = json.loads((path / "result.json").read_text())
    print(f"=== {path.name}: {r['args'].get('air')} {r['args'].get('cues')} "
          f"seeds {r['args'].get('seeds')} steps {r['args'].get('steps')}; "
          f"wall {r.get('wall_s', 0):.0f}s train {r.get('train_wall_s', 0):.0f}s")
    for c in r.get("chunks", []):
        ep = np.asarray(c["episodes"]).sum(axis=1)
        mr = np.asarray(c["mean_return"])
        print(f" chunk {c['chunk']}: {c['train_s']:.0f}s episodes/seed {ep.mean():.0f}"
              f" (len {5000 / ep.mean():.0f}) train R {mr[:, -1].mean():.0f} "
              f"val-paper {np.round(c['validation_paper']).astype(int).tolist()}")
        if "dist" in c:
            for k, v in dist_table(c["dist"]).items():
                print(f"    {k:10s} n {v[0]:3d} R {v[1]:6.0f} {v[2]}")
    finals = r.get("s5") or ({"final": r["final"]} if "final" in r else {})
    sets = [",".join(c) for c in r.get("agent_cues", [])]
    labels = sorted(set(sets)) if len(set(sets)) > 1 else [None]
    for k, v in finals.items():
      for lab in labels:
        s5 = v["s5"]
        if lab is not None:
            ix = [i for i, c in enumerate(sets) if c == lab]
            s5 = {n: {"R": [x["R"][i] for i in ix],
                      "ratio": [x["ratio"][i] for i in ix]}
                  for n, x in s5.items()}
        print(f" S5 at chunk {k}{' ' + lab if lab else ''}:")
        for name, x in s5.items():
            print(f"   {name:20s} R {np.mean(x['R']):6.0f} ratio "
                  f"{np.mean(x['ratio']):5.2f}"
                  f" median {np.median(x['ratio']):5.2f} seeds "
                  f"{np.round(x['ratio'], 2).tolist()}")
        print("   bars:", bars(s5))
    chunks = r.get("chunks", [])
    if chunks:
        val = np.asarray([c["validation_paper"] for c in chunks])  # (chunks, seeds)
        kept = len(chunks) - 1 - np.argmax(val[::-1], axis=0)
        print(" kept by paper validation:", kept.tolist())
        if "dist" in chunks[0]:
            dv = np.asarray([np.mean(c["dist"]["R"], axis=1) for c in chunks])
            print(" kept by in-distribution validation:",
                  (len(chunks) - 1 - np.argmax(dv[::-1], axis=0)).tolist())




def table(paths, label_set=None):
    """Markdown: one row per run (and cue set), R / B2 mean (median) per condition
    at its last evaluated chunk."""
    names = list(B2)
    print("| run | " + " | ".join(names) + " | mean non-paper |")
    print("|---|" + "---:|" * (len(names) + 1))
    for p in paths:
        r = json.loads((Path(p) / "result.json").read_text())
        fin = r["final"]["s5"] if "final" in r else r["s5"][max(r["s5"], key=int)]["s5"]
        sets = [",".join(c) for c in r.get("agent_cues", [])]
        for lab in (sorted(set(sets)) if len(set(sets)) > 1 else [None]):
            ix = ([i for i, c in enumerate(sets) if c == lab] if lab else
                  list(range(len(next(iter(fin.values()))["ratio"]))))
            cells, non = [], []
            for n in names:
                if n not in fin:
                    cells.append("")
                    continue
                x = np.asarray(fin[n]["ratio"])[ix]
                cells.append(f"{x.mean():.2f} ({np.median(x):.2f})")
                if n != "paper":
                    non.append(x.mean())
            print(f"| {Path(p).name}{' ' + lab if lab else ''} | " + " | ".join(cells)
                  + f" | {np.mean(non):.2f} |")


if __name__ == "__main__":
    if sys.argv[1] == "--table":
        table(sys.argv[2:])
    else:
        for p in sys.argv[1:]:
            show(Path(p))
