"""What a run folder records of its stages: the peak memory of the process
that ran each (checked against the kernel's own account, /proc), and a chunked
stage's time summed over the processes that ran its chunks (a killed run keeps
its finished chunks' time)."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import pytest

from sweeps.analysis.report import _stage_times, timed_steps, untimed_chunks_note
from sweeps.storage.rundir import RunDir, peak_memory_mib
from sweeps.storage.schema import Manifest
from sweeps.study import run_stage

linux_only = pytest.mark.skipif(not sys.platform.startswith("linux"),
                                reason="reads /proc/self/status")


def _proc_mib(field: str) -> float:
    """A memory line of /proc/self/status (kB there), in MiB."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1]) / 1024
    raise AssertionError(f"/proc/self/status has no {field}")


@linux_only
def test_peak_memory_is_the_kernels_high_water_mark():
    block = np.ones(64 * 2**20 // 8)  # 64 MiB resident now
    now, peak = _proc_mib("VmRSS"), peak_memory_mib()
    assert peak >= now - 1.0  # the peak is at least what is resident now
    assert abs(peak - _proc_mib("VmHWM")) < 64.0  # the same high-water mark
    del block


def test_finish_records_the_peak_and_keeps_the_larger(tmp_path):
    run = RunDir.create(tmp_path / "run", "paper", {"preset": "tiny"})
    run.finish("train", 1.0)
    first = run.manifest.stage_peak_memory_mib["train"]
    assert first >= 1.0  # a Python process holding numpy is past 1 MiB
    run.manifest.stage_peak_memory_mib["train"] = 1e9  # an earlier, larger run
    run.finish("train", 1.0)
    assert run.manifest.stage_peak_memory_mib["train"] == 1e9
    assert RunDir.read_manifest(run.path).stage_peak_memory_mib["train"] == 1e9


def test_the_report_table_gives_gib_where_recorded():
    lines = _stage_times({"train": 10.0, "evaluate": 2.0}, {"train": 3072.0})
    assert "| train | " in lines[2] and lines[2].endswith("| 3.0 GiB |")
    assert lines[3].endswith("| - |")
    # a run that recorded none keeps its two-column table (its report redraws)
    assert _stage_times({"train": 10.0}) == ["| stage | wall time |", "|---|---:|",
                                             "| train | 10 s |"]


CHUNK_S = 0.05


def _timed(stage) -> float:
    """Wall seconds of ``stage()``, run to its end or to its KeyboardInterrupt."""
    t0 = time.perf_counter()
    try:
        stage()
    except KeyboardInterrupt:
        pass
    return time.perf_counter() - t0


def test_a_resumed_stage_keeps_the_killed_processes_chunk_times(tmp_path):
    run = RunDir.create(tmp_path / "run", "paper", {"preset": "tiny"})

    def killed():
        for _ in range(2):
            time.sleep(CHUNK_S)
            run.add_chunk_time("train")
        time.sleep(CHUNK_S)  # a chunk it never finished
        raise KeyboardInterrupt

    first = _timed(lambda: run_stage(run, "train", killed))
    saved = RunDir.read_manifest(run.path)
    assert "train" not in saved.stages_done and saved.timed_chunks["train"] == 2
    assert 2 * CHUNK_S <= saved.stage_seconds["train"] <= first - CHUNK_S
    again = RunDir(run.path, saved)  # the resumed process

    def resumed():
        time.sleep(CHUNK_S)
        again.add_chunk_time("train")

    second = _timed(lambda: run_stage(again, "train", resumed))
    m = RunDir.read_manifest(run.path)
    assert m.timed_chunks["train"] == 3 and "train" in m.stages_done
    assert 3 * CHUNK_S <= m.stage_seconds["train"] <= first - CHUNK_S + second


def test_untimed_chunks_are_said_and_leave_the_rate_alone():
    spec = {"total_steps": 30_000, "chunk_steps": 5_000}
    old = Manifest(command="full", spec=spec)
    assert timed_steps(old, spec) == (30_000, 6, 6)  # before chunk timing: all
    part = Manifest(command="full", spec=spec, timed_chunks={"train": 2})
    assert timed_steps(part, spec) == (10_000, 2, 6)
    assert "Only 2 of the 6" in " ".join(untimed_chunks_note(2, 6))
    assert untimed_chunks_note(6, 6) == []
