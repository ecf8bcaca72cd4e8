"""Each finished stage records the peak memory of the process that ran it,
checked against the kernel's own account of this process (/proc)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from sweeps.analysis.report import _stage_times
from sweeps.storage.rundir import RunDir, peak_memory_mib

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


def test_the_report_table_gives_gib_or_says_not_recorded():
    lines = _stage_times({"train": 10.0, "evaluate": 2.0}, {"train": 3072.0})
    assert "| train | " in lines[2] and lines[2].endswith("| 3.0 GiB |")
    assert lines[3].endswith("| - |")
    assert all(line.endswith("| not recorded |")
               for line in _stage_times({"train": 10.0})[2:])
