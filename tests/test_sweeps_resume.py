"""Slow end-to-end checks in subprocesses: a killed run resumes to the same
results, and the agent-sharded run equals the unsharded one."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from tiny_runs import SWEEP, sweep_on_two_cores, two_cores

from sweeps.spec import preset
from sweeps.storage.results import read_csv

pytestmark = pytest.mark.slow

def _wait_for(path: Path, proc: subprocess.Popen, timeout: float = 900) -> None:
    t0 = time.monotonic()
    while not path.exists():
        assert proc.poll() is None, "the run ended before its first checkpoint"
        assert time.monotonic() - t0 < timeout, f"no {path} after {timeout} s"
        time.sleep(0.2)


def _killed_then_resumed(command: str, killed: Path) -> list[dict]:
    """``glider-sweep COMMAND --preset tiny`` on two cores, killed after the first
    checkpoint (no clean-up: a real kill between chunks), resumed; its rows."""
    proc = subprocess.Popen([*SWEEP, command, "--preset", "tiny", "--out",
                             str(killed)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, preexec_fn=two_cores)
    _wait_for(killed / "checkpoints" / "chunk_0000", proc)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert not (killed / "results.csv").exists()
    sweep_on_two_cores([command, "--resume", str(killed)])
    return read_csv(killed / "results.csv")


def _same_agents_and_returns(got: list[dict], whole: Path) -> None:
    want = read_csv(whole / "results.csv")
    assert [r["R"] for r in got] == [r["R"] for r in want]
    assert [r["cues_live"] for r in got] == [r["cues_live"] for r in want]


def test_killed_paper_run_resumes_to_the_same_results(tmp_path,
                                                      paper_tiny_process):
    """The paper's study, killed after the first checkpoint and resumed, ends
    with the results of the same run uninterrupted (conftest's, on two cores)."""
    got = _killed_then_resumed("paper", tmp_path / "killed")
    _same_agents_and_returns(got, paper_tiny_process)


def test_killed_full_run_resumes_to_the_same_results(tmp_path, full_tiny_process):
    """B1 (glider-sweep full) alike."""
    got = _killed_then_resumed("full", tmp_path / "killed")
    _same_agents_and_returns(got, full_tiny_process)


TRAIN_SCRIPT = """
import sys, jax, numpy as np
from sweeps.spec import preset
from sweeps.stages.train import BatchTrainer
trainer = BatchTrainer(preset("tiny"))
state, _ = trainer.chunk(trainer.init())  # warm-up and the first 50 updates
print(len(trainer.mesh.devices.flat))
leaves = trainer.real(jax.tree.leaves((state.actor, state.critic)))
np.savez(sys.argv[1], *leaves)
"""


def _train(devices: int, out: Path) -> int:
    env = dict(os.environ,
               XLA_FLAGS=f"--xla_force_host_platform_device_count={devices}")
    done = subprocess.run([sys.executable, "-c", TRAIN_SCRIPT, str(out)], env=env,
                          check=True, capture_output=True, text=True)
    return int(done.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def single(tmp_path_factory):
    """The tiny preset's first chunk on one device: the reference of both
    sharded runs below (which share a worker, so it is made once)."""
    out = tmp_path_factory.mktemp("single") / "single.npz"
    assert _train(1, out) == 1
    return np.load(out)


@pytest.mark.xdist_group("sharded_training")
def test_sharded_training_equals_unsharded(tmp_path, single):
    """Same agents on 3 devices (2 per shard of the tiny preset's 6) and on 1,
    through the first chunk. Not bitwise: XLA vectorises a 2-agent shard and a
    6-agent batch differently, and float32 rounding differences then grow
    through training, so the check is the first chunk's 50 updates at a
    float32-level tolerance."""
    assert len(preset("tiny").agents()) == 6
    assert _train(3, tmp_path / "sharded.npz") == 3
    sharded = np.load(tmp_path / "sharded.npz")
    assert sharded.files == single.files
    for name in sharded.files:
        np.testing.assert_allclose(sharded[name], single[name], rtol=1e-4,
                                   atol=1e-5)


@pytest.mark.xdist_group("sharded_training")
def test_padded_batch_trains_the_real_agents_as_unpadded(tmp_path, single):
    """The tiny preset's 6 agents on 4 devices: padded to 8 (stages.train.
    padded_size), 2 per device; its 6 real agents match the 1-device run's as
    the 3-device run does."""
    assert _train(4, tmp_path / "padded.npz") == 4
    padded = np.load(tmp_path / "padded.npz")
    for name in single.files:
        assert padded[name].shape == single[name].shape
        assert padded[name].shape[0] == 6
        np.testing.assert_allclose(padded[name], single[name], rtol=1e-4,
                                   atol=1e-5)
