"""Every bad input to glider-sweep: one line on stderr naming the field, its value
and what is allowed, exit status 2, and nothing written (the folder listing of
the inputs before == after). No training: the run folders here are hand-made."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from matplotlib import animation

from sweeps.cli import main
from sweeps.recipe import td3_config
from sweeps.spec import PRESETS, preset
from sweeps.storage.rundir import MANIFEST

ROOT = Path(__file__).resolve().parents[1]


def _listing(path: Path):
    return sorted((str(p.relative_to(path)), p.stat().st_mtime_ns, p.stat().st_size)
                  for p in path.rglob("*"))


def _manifest(spec: dict | None = None, **fields) -> dict:
    """A manifest as RunDir.create writes it (of the tiny preset)."""
    out = {"command": "paper", "spec": spec or preset("tiny").to_dict(),
           "versions": {}, "git_revision": "x", "created": 0.0, "stages_done": [],
           "stage_seconds": {}, "devices": None}
    out.update(fields)
    return out


def _agents_folder(path: Path, **changes) -> Path:
    """A run folder with agents/agents.json as save_policies writes it (and an
    empty policy/): enough for every check made before the policies load."""
    spec = preset("tiny")
    meta = {"spec": spec.to_dict(), "config": td3_config(spec).to_dict(),
            "agents": [a.__dict__ for a in spec.agents()], "selection": None}
    meta.update(changes)
    (path / "agents" / "policy").mkdir(parents=True)
    (path / "agents" / "agents.json").write_text(json.dumps(meta))
    (path / "results.json").write_text(json.dumps({"best_s0_agent": 0}))
    return path


@pytest.fixture
def tree(tmp_path):
    """Inputs for every case, all under one folder whose listing is compared."""
    good = tmp_path / "run"
    good.mkdir()
    (good / MANIFEST).write_text(json.dumps(_manifest()))
    corrupt = tmp_path / "corrupt"
    corrupt.mkdir()
    (corrupt / MANIFEST).write_text('{"command": "paper", "spec": {')
    listed = tmp_path / "listed"
    listed.mkdir()
    (listed / MANIFEST).write_text("[1, 2]")
    no_hidden = tmp_path / "no_hidden"
    no_hidden.mkdir()
    spec = preset("tiny").to_dict()
    del spec["hidden"]
    (no_hidden / MANIFEST).write_text(json.dumps(_manifest(spec)))
    bad_steps = tmp_path / "bad_steps"
    bad_steps.mkdir()
    spec = {**preset("tiny").to_dict(), "total_steps": "many"}
    (bad_steps / MANIFEST).write_text(json.dumps(_manifest(spec)))
    no_stages = tmp_path / "no_stages"
    no_stages.mkdir()
    manifest = _manifest()
    del manifest["stages_done"]
    (no_stages / MANIFEST).write_text(json.dumps(manifest))
    (tmp_path / "empty").mkdir()
    _agents_folder(tmp_path / "saved")
    bad_meta = tmp_path / "bad_meta" / "agents"
    (bad_meta / "policy").mkdir(parents=True)
    (bad_meta / "agents.json").write_text("{not json")
    _agents_folder(tmp_path / "no_spec")
    meta = json.loads((tmp_path / "no_spec/agents/agents.json").read_text())
    del meta["spec"]
    (tmp_path / "no_spec/agents/agents.json").write_text(json.dumps(meta))
    (tmp_path / "taken.csv").write_text("x\n")
    (tmp_path / "taken.gif").write_text("x\n")
    return tmp_path


#: argv (T/ stands for the tree), then the strings the one line must hold.
CASES = {
    "train-unknown-cue": (["train", "--cues", "tau,wind", "--out", "T/new"],
                          ["--cues 'tau,wind'", "'wind'", "V_w"]),
    "train-cue-twice": (["train", "--cues", "tau,tau", "--out", "T/new"],
                        ["--cues 'tau,tau'", "each cue once"]),
    "train-no-cues": (["train", "--out", "T/new"], ["--cues", "required"]),
    "train-seeds-0": (["train", "--cues", "tau", "--seeds", "0", "--out", "T/new"],
                      ["--seeds", "'0'", "integer >= 1"]),
    "train-steps-7000": (["train", "--cues", "tau", "--steps", "7000", "--out",
                          "T/new"], ["--steps 7000", "multiple of 5000"]),
    "train-steps-1500": (["train", "--cues", "tau", "--steps", "1500", "--out",
                          "T/new"], ["--steps 1500", "multiple of 1000"]),
    "train-start-abc": (["train", "--cues", "tau", "--train-start", "abc", "--out",
                         "T/new"], ["--train-start 'abc'", "'x,y'"]),
    "train-start-far": (["train", "--cues", "tau", "--train-start=5000,0", "--out",
                         "T/new"], ["--train-start '5000,0'", "-1000 to 1000"]),
    "train-critic": (["train", "--cues", "tau", "--critic", "both", "--out",
                      "T/new"], ["--critic", "'both'", "'privileged'"]),
    "train-spread-200": (["train", "--cues", "tau", "--train-heading-spread-deg",
                          "200", "--out", "T/new"],
                         ["train_heading_spread_deg = 200", "0 to 180"]),
    "train-resume-with-cues": (["train", "--resume", "T/run", "--cues", "tau"],
                               ["--cues with --resume", "--resume RUN_DIR alone"]),
    "train-resume-a-paper-run": (["train", "--resume", "T/run"],
                                 ["made by 'paper'", "same command"]),
    "train-out-exists": (["train", "--cues", "tau", "--out", "T/run"],
                         ["T/run", "already exists"]),
    "full-preset": (["full", "--preset", "huge", "--out", "T/new"],
                    ["--preset", "'huge'", "full, quick, tiny"]),
    "full-out-exists": (["full", "--preset", "tiny", "--out", "T/run"],
                        ["T/run", "already exists"]),
    "full-resume-a-paper-run": (["full", "--resume", "T/run"],
                                ["made by 'paper'", "same command"]),
    "full-resume-missing": (["full", "--resume", "T/nowhere"],
                            ["T/nowhere", "does not exist"]),
    "train-update-every-7": (["train", "--cues", "tau", "--update-every", "7",
                              "--out", "T/new"],
                             ["log_interval", "multiple of policy_delay x "
                              "update_every = 14"]),
    "train-memory-frames-99": (["train", "--cues", "tau", "--memory-frames", "99",
                                "--out", "T/new"],
                               ["--memory-frames", "'99'", "integer 0 to 16"]),
    "paper-memory-frames-minus": (["paper", "--memory-frames", "-1", "--out",
                                   "T/new"],
                                  ["--memory-frames", "'-1'", "integer 0 to 16"]),
    "paper-critic": (["paper", "--critic", "half", "--out", "T/new"],
                     ["--critic", "'half'", "'symmetric'"]),
    "out-and-resume": (["paper", "--out", "T/new", "--resume", "T/run"],
                       ["--resume", "not allowed with argument --out"]),
    "evaluate-without-out": (["evaluate", "T/saved"], ["--out", "required"]),
    "restarts-abc": (["optimum", "--out", "T/new", "--restarts", "abc"],
                     ["--restarts", "'abc'", "integer >= 1"]),
    "restarts-0": (["optimum", "--out", "T/new", "--restarts", "0"],
                   ["--restarts", "'0'", "integer >= 1"]),
    "unknown-command": (["fly", "--out", "T/new"],
                        ["invalid choice: 'fly'", "'paper'", "'animate'"]),
    "unknown-option": (["paper", "--presets", "tiny"],
                       ["unrecognized arguments: --presets"]),
    "spread-abc": (["paper", "--train-heading-spread-deg", "abc", "--out", "T/new"],
                   ["--train-heading-spread-deg", "'abc'", "a number"]),
    "unknown-preset": (["paper", "--preset", "huge", "--out", "T/new"],
                       ["--preset", "'huge'", ", ".join(PRESETS)]),
    "spread-200": (["paper", "--preset", "tiny", "--train-heading-spread-deg",
                    "200", "--out", "T/new"],
                   ["train_heading_spread_deg = 200", "0 to 180"]),
    "out-exists": (["paper", "--preset", "tiny", "--out", "T/run"],
                   ["T/run", "already exists", "--resume"]),
    "resume-missing": (["paper", "--resume", "T/nowhere"],
                       ["T/nowhere", "does not exist"]),
    "resume-no-manifest": (["paper", "--resume", "T/empty"],
                           ["T/empty", "no manifest.json"]),
    "resume-corrupt": (["paper", "--resume", "T/corrupt"],
                       ["T/corrupt/manifest.json", "not valid JSON", "line 1"]),
    "resume-list": (["paper", "--resume", "T/listed"],
                    ["T/listed/manifest.json", "JSON list, not an object"]),
    "resume-no-hidden": (["paper", "--resume", "T/no_hidden"],
                         ["T/no_hidden/manifest.json", "'hidden'", "missing"]),
    "resume-bad-steps": (["paper", "--resume", "T/bad_steps"],
                         ["'total_steps' = 'many'", "an integer"]),
    "resume-no-stages": (["paper", "--resume", "T/no_stages"],
                         ["T/no_stages/manifest.json", "'stages_done'", "missing"]),
    "resume-other-preset": (["paper", "--resume", "T/run", "--preset", "quick"],
                            ["'paper'", "'tiny'", "same command and preset"]),
    "evaluate-missing": (["evaluate", "T/nowhere", "--out", "T/o.csv"],
                         ["T/nowhere", "does not exist"]),
    "evaluate-empty": (["evaluate", "T/empty", "--out", "T/o.csv"],
                       ["T/empty", "no complete saved agents"]),
    "evaluate-corrupt": (["evaluate", "T/bad_meta", "--out", "T/o.csv"],
                         ["T/bad_meta/agents/agents.json", "not valid JSON"]),
    "evaluate-no-spec": (["evaluate", "T/no_spec", "--out", "T/o.csv"],
                         ["agents.json", "'spec'", "missing"]),
    "evaluate-out-exists": (["evaluate", "T/saved", "--out", "T/taken.csv"],
                            ["T/taken.csv", "already exists"]),
    "evaluate-out-folder": (["evaluate", "T/saved", "--out", "T/nowhere/o.csv"],
                            ["T/nowhere", "does not exist"]),
    "evaluate-starts": (["evaluate", "T/saved", "--starts", "1,2,3", "--out",
                         "T/o.csv"], ["--starts", "'1,2,3'", "x,y;x,y"]),
    "evaluate-updraft": (["evaluate", "T/saved", "--updraft", "w1=3", "--out",
                          "T/o.csv"], ["--updraft", "'w1'", "w0, x_c, y_c, spread"]),
    "evaluate-cues": (["evaluate", "T/saved", "--cues", "tau+lift", "--out",
                       "T/o.csv"], ["--cues", "'lift'", "V_w"]),
    "evaluate-air": (["evaluate", "T/saved", "--air", "storm", "--out", "T/o.csv"],
                     ["--air", "'storm'", "turbulence-light"]),
    "evaluate-air-and-updraft": (["evaluate", "T/saved", "--air", "gedeon",
                                  "--updraft", "w0=6", "--out", "T/o.csv"],
                                 ["--air gedeon", "--updraft", "one of them"]),
    "robust-own-optimum": (["robust", "T/saved", "--own-optimum", "storm",
                            "--out", "T/new"], ["'storm'", "turbulence-light"]),
    "robust-refine-windows": (["robust", "T/saved", "--refine-windows", "101",
                               "--out", "T/new"],
                              ["--refine-windows", "'101'", "integer 0 to 100"]),
    "robust-beside-not-robust": (["robust", "T/saved", "--beside", "T/run", "--out",
                                  "T/new"],
                                 ["--beside T/run", "not a robust folder"]),
    "train-air-unknown": (["train", "--cues", "tau", "--air", "reel", "--out",
                           "T/new"], ["--air", "'reel'", "'real'"]),
    "train-air-real-steps": (["train", "--cues", "tau", "--air", "real", "--steps",
                              "7000", "--out", "T/new"],
                             ["--steps 7000", "multiple of 5000"]),
    "train-air-real-memory": (["train", "--cues", "all", "--air", "real",
                               "--memory-frames", "17", "--out", "T/new"],
                              ["--memory-frames", "'17'", "integer 0 to 16"]),
    "train-air-real-snapshot": (["train", "--cues", "tau", "--air", "real",
                                 "--snapshot", "first", "--out", "T/new"],
                                ["--snapshot", "'first'", "'last'"]),
    "paper-snapshot": (["paper", "--preset", "real-air", "--snapshot", "worst",
                        "--out", "T/new"], ["--snapshot", "'worst'", "'best'"]),
    "paper-preset-unknown": (["paper", "--preset", "real", "--out", "T/new"],
                             ["--preset", "'real'", "real-air"]),
    "optimum-out-file": (["optimum", "--out", "T/taken.csv"],
                         ["T/taken.csv", "not a folder"]),
    "animate-start-9": (["animate", "T/saved", "--start", "9", "--out", "T/a.gif"],
                        ["--start 9", "0 to 7"]),
    "animate-start-abc": (["animate", "T/saved", "--start", "a", "--out",
                           "T/a.gif"], ["--start 'a'", "0 to 7"]),
    "animate-agent-99": (["animate", "T/saved", "--agent", "99", "--out",
                          "T/a.gif"], ["--agent 99", "0 to 5"]),
    "animate-agent-neg": (["animate", "T/saved", "--agent", "-1", "--out",
                           "T/a.gif"], ["--agent -1", "0 to 5"]),
    "animate-suffix": (["animate", "T/saved", "--out", "T/a.png"],
                       ["'.png'", ".gif, .mp4"]),
    "animate-out-exists": (["animate", "T/saved", "--out", "T/taken.gif"],
                           ["T/taken.gif", "already exists"]),
    "animate-missing": (["animate", "T/nowhere", "--out", "T/a.gif"],
                        ["T/nowhere", "does not exist"]),
    "animate-no-results": (["animate", "T/empty", "--out", "T/a.gif"],
                           ["results.json", "--agent N"]),
    "animate-stride-0": (["animate", "T/saved", "--stride", "0", "--out",
                          "T/a.gif"], ["--stride", "'0'", "integer >= 1"]),
}
if not animation.writers.is_available("ffmpeg"):
    CASES["animate-mp4-without-ffmpeg"] = (
        ["animate", "T/saved", "--out", "T/a.mp4"], [".mp4", "ffmpeg", ".gif"])


@pytest.mark.parametrize("name", list(CASES))
def test_bad_input_is_one_line_exit_2_and_writes_nothing(tree, capsys, name):
    argv, needles = CASES[name]
    before = _listing(tree)
    argv = [a.replace("T/", f"{tree}/") for a in argv]
    assert main(argv) == 2
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert len(err.splitlines()) == 1, err
    assert err.startswith("glider-sweep: error: ")
    for needle in needles:
        assert needle.replace("T/", f"{tree}/") in err, (needle, err)
    assert _listing(tree) == before


@pytest.mark.parametrize("argv", [
    ["paper", "--out", "T/new", "--resume", "T/run"],  # an argparse error
    ["paper", "--resume", "T/corrupt"],  # a bad manifest
])
def test_the_command_exits_2_with_one_line(tree, argv):
    """As a newcomer meets it: python -m sweeps (what glider-sweep runs)."""
    argv = [a.replace("T/", f"{tree}/") for a in argv]
    done = subprocess.run([sys.executable, "-m", "sweeps", *argv], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert "Traceback" not in done.stderr
