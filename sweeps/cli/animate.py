"""glider-sweep animate: a 3-D animation of one saved agent's flights."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import jax

from sweeps.errors import UsageError
from sweeps.recipe import flight_env
from sweeps.spec import EVAL_STARTS, cue_label
from sweeps.storage.rundir import read_json
from sweeps.storage.schema import RESULTS_JSON, agents_folder


def parse_start(text: str) -> tuple[int, ...]:
    """'K' or 'K,K,...' -> evaluation start indices (0-7, paper Fig. 6)."""
    allowed = (f"allowed: 0 to {len(EVAL_STARTS) - 1} (the evaluation starts of "
               "paper Fig. 6; docs/study.md, Starts), or several joined by ','")
    try:
        starts = tuple(int(k) for k in text.split(","))
    except ValueError:
        raise UsageError(f"--start {text!r} is not understood; {allowed}") from None
    bad = [k for k in starts if not 0 <= k < len(EVAL_STARTS)]
    if bad:
        raise UsageError(f"--start {bad[0]} is out of range; {allowed}")
    if len(set(starts)) != len(starts):
        raise UsageError(f"--start {text!r} repeats a start; {allowed}")
    return starts


def check_out(out: Path) -> None:
    """A new .gif (or .mp4, where matplotlib finds ffmpeg) in an existing folder."""
    from matplotlib import animation

    from sweeps.analysis.animation import WRITERS

    if out.suffix not in WRITERS:
        raise UsageError(f"--out {out}: suffix {out.suffix or '(none)'!r} is not "
                         f"supported; allowed: {', '.join(WRITERS)}")
    if not animation.writers.is_available(WRITERS[out.suffix]):
        raise UsageError(f"--out {out}: writing {out.suffix} needs matplotlib's "
                         f"{WRITERS[out.suffix]} writer, which is not available here"
                         " (install ffmpeg); allowed here: .gif")
    if out.exists():
        raise UsageError(f"output {out} already exists; choose a new --out")
    if not out.parent.is_dir():
        raise UsageError(f"--out {out}: folder {out.parent} does not exist; "
                         "allowed: a new file in an existing folder")


def default_agent(run: Path) -> int:
    """The all-cue agent (S0's kept seed): results.json's best_s0_agent."""
    results = run / RESULTS_JSON
    if not results.is_file():
        raise UsageError(f"{run} has no results.json to name the all-cue agent; "
                         "allowed: a finished run folder, or give --agent N")
    agent = read_json(results, "the results.json a run wrote").get("best_s0_agent")
    if not isinstance(agent, int):
        raise UsageError(f"{results}: field 'best_s0_agent' = {agent!r}; allowed: an"
                         " agent index, or give --agent N")
    return agent


def check_agent(folder: Path, agent: int) -> None:
    """``agent`` indexes the run's agent table (read without loading policies)."""
    from sweeps.storage.policies import META, read_agents

    table = read_agents(folder)
    if not 0 <= agent < len(table):
        raise UsageError(f"--agent {agent} is out of range; allowed: 0 to "
                         f"{len(table) - 1} (the 'agent' column of results.csv; "
                         f"{folder / META} lists {len(table)})")


def cmd_animate(args: argparse.Namespace) -> None:
    """Fly the agent from the starts; write the animation to --out."""
    starts = parse_start(args.start)
    check_out(args.out)
    if not args.run.is_dir():
        raise UsageError(f"run folder {args.run} does not exist; allowed: a folder "
                         "made by glider-sweep paper")
    folder = agents_folder(args.run)
    agent = default_agent(args.run) if args.agent is None else args.agent
    check_agent(folder, agent)
    from sweeps.analysis.animation import fly_agent, render
    from sweeps.recipe import learner_config
    from sweeps.storage.policies import load_policies

    policy, table, spec = load_policies(folder, learner_config)
    flights, updraft = fly_agent(policy, table, agent, starts,
                                 jax.random.PRNGKey(spec.seed),
                                 env=flight_env(spec))
    a = table[agent]
    title = (f"agent {agent} ({a.group}, cues {cue_label(a.cues)}, seed {a.seed}, "
             f"trained from {a.train_start}) in the paper's updraft")
    frames = render(flights, updraft, args.out, title, stride=args.stride,
                    dpi=args.dpi)
    print(json.dumps({"out": str(args.out), "frames": frames,
                      "bytes": args.out.stat().st_size}))
