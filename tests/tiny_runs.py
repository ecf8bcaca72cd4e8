"""The tiny presets run end to end in a subprocess held to two cores.

conftest.py makes each once per session (``paper_tiny_process``,
``full_tiny_process``) for the slow tests that compare another run with it: a
killed-and-resumed run (test_sweeps_resume), a run over two processes
(test_multihost), and B1's outputs (test_full_study). Held to two cores, the
command makes two CPU devices (one per core) on any machine, so the runs
compared with these are held the same way (``two_cores``).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

#: The command line of the study's command: ``[*SWEEP, "paper", ...]``.
SWEEP = [sys.executable, "-m", "sweeps"]
#: Seconds a whole tiny run may take (about 7 minutes on a busy 2-core machine).
RUN_TIMEOUT = 1800


def two_cores() -> None:
    """In a child process (preexec_fn): hold it to the first two cores it has."""
    os.sched_setaffinity(0, sorted(os.sched_getaffinity(0))[:2])


def sweep_on_two_cores(args: list[str]) -> None:
    """Run ``glider-sweep ARGS`` held to two cores; fail with its stderr's tail."""
    done = subprocess.run([*SWEEP, *args], capture_output=True, text=True,
                          timeout=RUN_TIMEOUT, preexec_fn=two_cores)
    assert done.returncode == 0, done.stderr[-3000:]


def tiny_run_folder(command: str, parent: Path) -> Path:
    """``glider-sweep COMMAND --preset tiny`` into PARENT/run, on two cores."""
    out = parent / "run"
    sweep_on_two_cores([command, "--preset", "tiny", "--out", str(out)])
    return out
