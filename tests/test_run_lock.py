"""One command at a time in a run folder (sweeps.storage.lock).

Fast: a folder held by another process is refused with one line naming the folder
and the holder's pid, without touching the lock file; it is free again once the
holder has died, by SIGKILL or by an exception; the holding process may ask
again. Slow: a second ``glider-sweep train --resume`` on a folder whose first run
is still training is refused (exit 2, one line, no traceback) and the first ends
with the numbers of the same run alone.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from sweeps.errors import UsageError
from sweeps.storage import lock

HOLDER = """
import sys, time
from pathlib import Path
from sweeps.storage import lock
lock.hold(Path(sys.argv[1]))
print("held", flush=True)
if sys.argv[2] == "raise":
    raise RuntimeError("the holder fails while it holds the lock")
time.sleep(600)
"""


def _holder(folder: Path, then: str = "sleep") -> subprocess.Popen:
    """A process that holds ``folder``'s lock (then sleeps, or raises)."""
    proc = subprocess.Popen([sys.executable, "-c", HOLDER, str(folder), then],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    assert proc.stdout.readline().strip() == "held", proc.stderr.read()
    return proc


def _state(file: Path) -> tuple[int, bytes]:
    return file.stat().st_mtime_ns, file.read_bytes()


@pytest.fixture
def folder(tmp_path):
    path = tmp_path / "run"
    path.mkdir()
    yield path
    lock.release(path)


def test_held_folder_is_refused_until_its_holder_is_killed(folder):
    proc = _holder(folder)
    try:
        before = _state(folder / lock.LOCK)
        assert json.loads(before[1])["pid"] == proc.pid
        with pytest.raises(UsageError) as refused:
            lock.hold(folder)
        message = str(refused.value)
        assert len(message.splitlines()) == 1
        assert str(folder) in message and f"pid {proc.pid} " in message
        assert _state(folder / lock.LOCK) == before  # the refusal wrote nothing
    finally:
        proc.send_signal(signal.SIGKILL)  # no clean-up: the OS drops the lock
        proc.wait()
    lock.hold(folder)
    assert json.loads((folder / lock.LOCK).read_text())["pid"] == os.getpid()


def test_lock_is_free_after_its_holder_fails(folder):
    proc = _holder(folder, then="raise")
    assert proc.wait(timeout=60) == 1
    assert "the holder fails" in proc.stderr.read()
    lock.hold(folder)


def test_holding_process_may_ask_again(folder, tmp_path):
    lock.hold(folder)
    before = _state(folder / lock.LOCK)
    link = tmp_path / "link"
    link.symlink_to(folder, target_is_directory=True)
    lock.hold(folder)
    lock.hold(link)  # the same file by another name
    assert _state(folder / lock.LOCK) == before
    # Control: while this process holds it, another one is refused.
    probe = subprocess.run([sys.executable, "-c", HOLDER, str(folder), "sleep"],
                           capture_output=True, text=True, timeout=120)
    assert probe.returncode == 1 and "is in use by pid" in probe.stderr
    lock.release(folder)
    proc = _holder(folder)  # released: another process takes it
    proc.kill()
    proc.wait()


TRAIN = [sys.executable, "-m", "sweeps", "train", "--cues", "tau", "--seeds", "2",
         "--steps", "1000"]


def _numbers(run: Path) -> dict[str, np.ndarray]:
    """What a train run computed: the kept snapshots' validation R, every
    snapshot's arrays and the training metrics."""
    meta = json.loads((run / "agents" / "agents.json").read_text())
    out = {f"selection.{k}": np.asarray(v) for k, v in meta["selection"].items()}
    for sub in ("selection", "train_metrics"):
        for file in sorted((run / sub).glob("*.npz")):
            with np.load(file) as data:
                out.update({f"{sub}/{file.name}:{k}": data[k] for k in data.files})
    return out


@pytest.mark.slow  # two 1000-step train runs: about 2.5 min on 2 busy cores
def test_second_command_on_a_busy_folder_is_refused(tmp_path):
    busy, alone = tmp_path / "busy", tmp_path / "alone"
    first = subprocess.Popen([*TRAIN, "--out", str(busy)], stdout=subprocess.DEVNULL,
                             stderr=subprocess.PIPE, text=True)
    try:
        t0 = time.monotonic()
        while True:  # until the first holds the lock (and names itself)
            assert first.poll() is None, first.stderr.read()
            assert time.monotonic() - t0 < 300, "the first run took no lock"
            try:
                if json.loads((busy / lock.LOCK).read_text())["pid"] == first.pid:
                    break
            except (OSError, ValueError):
                pass
            time.sleep(0.1)
        second = subprocess.run([*TRAIN[:4], "--resume", str(busy)],
                                capture_output=True, text=True, timeout=300)
        assert first.poll() is None, "the first ended before the second asked"
        lines = second.stderr.strip().splitlines()
        assert second.returncode == 2, second.stderr
        assert len(lines) == 1 and "Traceback" not in second.stderr, second.stderr
        assert str(busy) in lines[0] and f"pid {first.pid} " in lines[0]
        assert first.wait(timeout=1800) == 0, first.stderr.read()[-3000:]
    finally:
        if first.poll() is None:
            first.kill()
            first.wait()
    subprocess.run([*TRAIN, "--out", str(alone)], check=True, capture_output=True,
                   timeout=1800)
    got, want = _numbers(busy), _numbers(alone)
    assert got.keys() == want.keys() and len(got) > 3
    for key in want:
        np.testing.assert_array_equal(got[key], want[key], err_msg=key)
