"""Runs over two processes (glider-sweep --distributed) on this machine, with a
coordinator on 127.0.0.1 (slow): a run one of whose processes is killed after its
first chunk (a host lost), resumed on both, finishes with the results of a
one-process run, and `evaluate` under srun's environment variables (the SLURM
detection of jax.distributed) writes what a one-process evaluate writes. Each
process has one CPU device, so together they form the 2-device mesh of the
one-process run (conftest's ``paper_tiny_process``, held to two cores, hence two
devices). And (fast) --distributed without its settings stops at once.
"""

from __future__ import annotations

import math
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import pytest
from tiny_runs import RUN_TIMEOUT, two_cores

from glider_jax.sharding import _interleave_processes
from sweeps.storage.results import read_csv

PAPER = ["paper", "--preset", "tiny"]


#: Variables by which jax.distributed would detect a cluster manager.
CLUSTER_VARS = ("SLURM_", "OMPI_", "PMI_", "KUBERNETES_", "JAX_COORDINATOR")


def _no_cluster_env() -> dict[str, str]:
    return {k: v for k, v in os.environ.items() if not k.startswith(CLUSTER_VARS)}


def test_distributed_without_settings_stops_at_once(tmp_path):
    out = tmp_path / "run"
    done = subprocess.run([sys.executable, "-m", "sweeps", "--distributed",
                           "--coordinator", "127.0.0.1:1", *PAPER, "--out",
                           str(out)], env=_no_cluster_env(), capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "--num-processes N and --process-id I" in lines[0]
    assert not out.exists()


def test_meshes_take_devices_in_turn_from_each_process():
    """A mesh over fewer than all devices still spans every process it can (a
    process outside a mesh cannot gather its arrays); one process: unchanged."""
    two_hosts = [SimpleNamespace(id=i, process_index=i // 3) for i in range(6)]
    assert [d.id for d in _interleave_processes(two_hosts)] == [0, 3, 1, 4, 2, 5]
    one_host = [SimpleNamespace(id=i, process_index=0) for i in range(4)]
    assert _interleave_processes(one_host) == one_host


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


ONE_DEVICE = {"XLA_FLAGS": "--xla_force_host_platform_device_count=1"}


class Processes:
    """The processes of one distributed run, their logs, and their clean-up.

    ``where``: the paper command's --out/--resume; or ``argv`` and ``env``,
    functions of the process id giving its whole command line and environment.
    """

    def __init__(self, where: list[str], logs: Path, n: int = 2, argv=None,
                 env=None):
        port = _free_port()
        argv = argv or (lambda i: [
            "--distributed", "--coordinator", f"127.0.0.1:{port}",
            "--num-processes", str(n), "--process-id", str(i), *PAPER, *where])
        env = env or (lambda i: dict(os.environ, **ONE_DEVICE))
        self.logs = [logs.with_name(f"{logs.name}.p{i}.log") for i in range(n)]
        self.procs = []
        for i, log in enumerate(self.logs):
            with log.open("w") as out:
                self.procs.append(subprocess.Popen(
                    [sys.executable, "-m", "sweeps", *argv(i)], env=env(i),
                    stdout=out, stderr=subprocess.STDOUT))

    def wait(self, timeout: float = RUN_TIMEOUT) -> list[int]:
        deadline = time.monotonic() + timeout
        return [p.wait(timeout=max(1.0, deadline - time.monotonic()))
                for p in self.procs]

    def tail(self) -> str:
        return "\n".join(f"--- {log.name}\n{log.read_text()[-3000:]}"
                         for log in self.logs)

    def kill(self) -> None:
        for p in self.procs:
            if p.poll() is None:
                p.kill()
                p.wait()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.kill()


def _run_two(where: list[str], logs: Path) -> None:
    with Processes(where, logs) as run:
        codes = run.wait()
        assert codes == [0, 0], run.tail()


def _same_results(got_path: Path, want_path: Path) -> None:
    """Rows equal: numbers within float32 tolerance, everything else identical."""
    got, want = read_csv(got_path), read_csv(want_path)
    assert len(got) == len(want)
    for g, w in zip(got, want, strict=True):
        assert g.keys() == w.keys()
        for key in g:
            if isinstance(w[key], float):
                assert math.isclose(g[key], w[key], rel_tol=1e-5, abs_tol=1e-6), \
                    (key, g, w)
            else:
                assert g[key] == w[key], (key, g, w)


@pytest.fixture(scope="module")
def one_process(paper_tiny_process) -> Path:
    """results.csv of the plain one-process tiny run on two CPU devices."""
    if len(os.sched_getaffinity(0)) < 2:
        pytest.skip("the one-process reference run needs two cores")
    return paper_tiny_process / "results.csv"


@pytest.fixture(scope="module")
def two_processes(tmp_path_factory) -> Path:
    """The same run over two processes of one device each, process 1 killed once
    the first chunk's checkpoint is written, then resumed on both; its folder
    (logs beside it: run.p0.log ... of the first attempt, resume.p0.log ...)."""
    out = tmp_path_factory.mktemp("two") / "run"
    first = out / "checkpoints" / "chunk_0000"
    with Processes(["--out", str(out)], out) as run:
        t0 = time.monotonic()
        while not first.exists():
            assert all(p.poll() is None for p in run.procs), run.tail()
            assert time.monotonic() - t0 < RUN_TIMEOUT, f"no {first}"
            time.sleep(0.2)
        run.procs[1].send_signal(signal.SIGKILL)  # a host lost between chunks
        run.procs[1].wait()
        # Process 0 stops at the next collective; a launcher (srun) would end it.
        run.kill()
    assert not (out / "results.csv").exists()
    _run_two(["--resume", str(out)], out.with_name("resume"))
    return out


@pytest.mark.slow
def test_killed_process_resumes_on_both_to_the_one_process_results(
        two_processes, one_process):
    _same_results(two_processes / "results.csv", one_process)
    for name in ("report.md", "agents/agents.json", "trajectories.npz",
                 "optimum/optimum.csv"):
        assert (two_processes / name).is_file(), name
    assert not list(two_processes.glob("**/.*.tmp-*")), "temporary files left"
    (log0, log1) = (two_processes.with_name(f"resume.p{i}.log").read_text()
                    for i in range(2))
    assert "done:" in log0 and "elapsed" in log0  # process 0 reports and draws
    assert "done:" not in log1 and "elapsed" not in log1  # the others keep quiet


@pytest.mark.slow
def test_evaluate_under_srun_variables(two_processes, tmp_path):
    """Two processes that know their settings only from SLURM's variables."""
    one = tmp_path / "one.csv"
    subprocess.run([sys.executable, "-m", "sweeps", "evaluate", str(two_processes),
                    "--out", str(one)], check=True, capture_output=True,
                   timeout=RUN_TIMEOUT, preexec_fn=two_cores)
    two, port = tmp_path / "two.csv", _free_port()

    def srun_env(i: int) -> dict[str, str]:
        return dict(_no_cluster_env(), SLURM_JOB_ID="14",
                    SLURM_STEP_NODELIST="127.0.0.1", SLURM_NTASKS="2",
                    SLURM_PROCID=str(i), SLURM_LOCALID=str(i),
                    JAX_COORDINATOR_PORT=str(port), **ONE_DEVICE)

    argv = ["--distributed", "evaluate", str(two_processes), "--out", str(two)]
    with Processes([], tmp_path / "srun", argv=lambda i: argv, env=srun_env) as run:
        assert run.wait() == [0, 0], run.tail()
        log0, log1 = (log.read_text() for log in run.logs)
    assert "wrote" in log0 and "wrote" not in log1
    _same_results(two, one)
