"""B1 beside an earlier B1 (glider-sweep full --beside DIR): the settings that
differ, what each sets, and every cue set's rank and mean R then and now, the
earlier run's best five first (the report's last section, beside.json)."""

from __future__ import annotations

import json
import math

import numpy as np

from sweeps.analysis.combinatorial import interval_text
from sweeps.spec import declarations

#: The earlier run's best sets the report lists first.
BESIDE_TOP = 5
#: Sets listed where the mean R moved most, each way.
MOVED_N = 5
#: Spec fields that name the run, not how it learned.
NOT_SETTINGS = ("preset", "chunk_steps", "log_interval", "eval_starts")


def beside_record(folder: str, git_revision: str, spec: dict, summary: dict
                  ) -> dict:
    """What the report keeps of an earlier, finished B1 folder (beside.json):
    where it lay, its commit and spec, and its ranking, best pair and n."""
    return {"folder": folder, "git_revision": git_revision, "spec": spec,
            "ranking": summary["ranking"], "best_pair": summary["best_pair"],
            "n_agents": summary["n_agents"],
            "optimum_mean": summary["optimum_mean"]}


def changed_settings(then: dict, now: dict) -> list[dict]:
    """The study fields whose value differs (as JSON keeps them: tuples are
    lists), with what each sets (its help)."""
    helps = {name: d.help for name, d in declarations().items()}
    then, now = json.loads(json.dumps(then)), json.loads(json.dumps(now))
    return [{"field": k, "then": then.get(k), "now": now.get(k),
             "sets": helps.get(k, "")}
            for k in sorted(set(then) | set(now))
            if k not in NOT_SETTINGS and then.get(k) != now.get(k)]


def set_by_set(then: list[dict], now: list[dict]) -> list[dict]:
    """Every set in both rankings: its rank (1 = best) and mean R (J/kg, with
    the 95 % interval) then and now, in the earlier run's order."""
    rank_now = {r["group"]: (k + 1, r) for k, r in enumerate(now)}
    out = []
    for k, r in enumerate(then):
        if r["group"] in rank_now:
            j, s = rank_now[r["group"]]
            out.append({"set": r["group"], "rank_then": k + 1, "then": r,
                        "rank_now": j, "now": s, "change": s["mean"] - r["mean"]})
    return out


def rank_correlation(rows: list[dict]) -> float:
    """Spearman's rho between the two rankings of the common sets."""
    a = np.array([r["rank_then"] for r in rows], float)
    b = np.array([r["rank_now"] for r in rows], float)
    if len(a) < 2:
        return math.nan
    a, b = np.argsort(np.argsort(a)), np.argsort(np.argsort(b))
    return float(np.corrcoef(a, b)[0, 1])


def _row_table(rows: list[dict]) -> list[str]:
    lines = ["| set | rank then | mean R then (J/kg) | rank now | mean R now (J/kg)"
             " | change (J/kg) |", "|---|---:|---|---:|---|---:|"]
    lines += [f"| {r['set']} | {r['rank_then']} | {interval_text(r['then'])} | "
              f"{r['rank_now']} | {interval_text(r['now'])} | {r['change']:+,.0f} |"
              for r in rows]
    return lines


def _settings_table(changed: list[dict]) -> list[str]:
    if not changed:
        return ["No study setting differs: the two runs differ in code only."]
    lines = ["| setting | then | now | what it sets |", "|---|---|---|---|"]
    lines += [f"| {c['field']} | {c['then']} | {c['now']} | {c['sets'] or '-'} |"
              for c in changed]
    return lines


def beside_lines(summary: dict, spec: dict, beside: dict) -> list[str]:
    """The markdown of the section: settings, the earlier best five, this run's
    best five, the largest moves and the rank correlation."""
    rows = set_by_set(beside["ranking"], summary["ranking"])
    by_now = sorted(rows, key=lambda r: r["rank_now"])
    moved = sorted(rows, key=lambda r: r["change"])
    old_best, new_best = beside["best_pair"], summary["best_pair"]
    return [
        f"The earlier B1 (`{beside['folder']}`, commit "
        f"{beside['git_revision'][:12]}), {sum(beside['n_agents'].values())} "
        f"agents, its best pair {old_best['pair']} ({interval_text(old_best)} J/kg, "
        f"P(best) {old_best['p_best']:.2f}); here {new_best['pair']} "
        f"({interval_text(new_best)} J/kg, P(best) {new_best['p_best']:.2f}).", "",
        "### What changed", "", *_settings_table(changed_settings(beside["spec"],
                                                                   spec)), "",
        f"### Its best {BESIDE_TOP} sets, then and now", "",
        *_row_table(rows[:BESIDE_TOP]), "",
        f"### This run's best {BESIDE_TOP}, and their earlier ranks", "",
        *_row_table(by_now[:BESIDE_TOP]), "",
        f"### The largest changes of mean R ({MOVED_N} each way)", "",
        *_row_table(moved[::-1][:MOVED_N] + moved[:MOVED_N]), "",
        f"Over the {len(rows)} sets in both runs the mean R changed by "
        f"{np.mean([r['change'] for r in rows]):+,.0f} J/kg on average; the rank "
        f"correlation (Spearman) of the two orders is {rank_correlation(rows):.2f}."]
