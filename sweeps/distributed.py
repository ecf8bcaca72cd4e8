"""Scale-out: the agents' batch axis sharded over every device of the run.

Built on glider_jax.sharding (one XLA CPU device per core, a 1-D mesh,
NamedSharding, multi-host-safe placement). ``use_all_cpu_cores()`` must run before
JAX's first computation.

Several processes (hosts): every process runs the same command; ``start(args)``
(the CLI's ``--distributed`` with ``--coordinator``, ``--num-processes`` and
``--process-id``, or a cluster manager that jax.distributed detects) joins them
into one run whose mesh spans every process's devices. Then every process computes
(each on its own shards), every host-side read of a global array goes through
``to_host`` (a gather), checkpoints are written by all processes together (orbax),
and everything else on disk is written by process 0 alone (``is_main``) while the
others wait at ``sync`` barriers. The run folder must be on a filesystem that every
process sees at the same path. With one process each helper is a no-op (``sync``)
or the plain one-process operation (``to_host`` = np.asarray), so one-process runs
are unchanged.
"""

from __future__ import annotations

import argparse
import os
import re

import jax
import numpy as np

from glider_jax.sharding import dividing_mesh, force_host_device_count
from sweeps.errors import UsageError

AGENT_AXIS = "agents"


def use_all_cpu_cores() -> None:
    """Ask XLA for one CPU device per core; a no-op once JAX's backends are up."""
    try:
        force_host_device_count()
    except RuntimeError:
        pass


def _usage(message: str) -> Exception:
    """The CLI's UsageError (one line, exit status 2)."""
    return UsageError(message)


def _detected_cluster() -> str | None:
    """The name of the cluster manager jax.distributed would take the missing
    settings from (SLURM, Open MPI, ...), or None. Reads the environment only."""
    try:
        from jax._src.clusters import ClusterEnv
    except ImportError:  # jax moved it: let jax.distributed decide
        return "unknown"
    for env in ClusterEnv._cluster_types:
        if not getattr(env, "opt_in_only_method", False) and env.is_env_present():
            return env.__name__
    return None


def _check(args: argparse.Namespace) -> tuple[str | None, int | None, int | None]:
    """The coordinator, process count and id to hand jax.distributed (None: the
    cluster manager's); raises UsageError naming what is missing."""
    coordinator = args.coordinator or os.environ.get("JAX_COORDINATOR_ADDRESS")
    n, pid = args.num_processes, args.process_id
    if coordinator is not None and not re.fullmatch(r".+:\d+", coordinator):
        raise _usage(
            f"--coordinator {coordinator!r} is not HOST:PORT; allowed: e.g. "
            "10.0.0.1:43117 (process 0's host and a free port)")
    if n is not None and n < 1:
        raise _usage(f"--num-processes {n} is invalid; allowed: >= 1")
    if pid is not None and (pid < 0 or (n is not None and pid >= n)):
        raise _usage(
            f"--process-id {pid} is invalid; allowed: 0 to --num-processes - 1")
    missing = [name for name, value in (("--coordinator HOST:PORT", coordinator),
                                        ("--num-processes N", n),
                                        ("--process-id I", pid)) if value is None]
    if missing and _detected_cluster() is None:
        needed = " and ".join([", ".join(missing[:-1]), missing[-1]] if
                              len(missing) > 1 else missing)
        raise _usage(
            f"--distributed needs {needed} (no cluster manager such as "
            "SLURM or Open MPI was detected to give them); allowed: all three "
            "options, or a start under srun / mpirun")
    return coordinator, n, pid


def _use_cpu_cores_distributed() -> None:
    """As use_all_cpu_cores, but a device count set in XLA_FLAGS is kept (several
    processes of one host each take their share of its cores)."""
    if "--xla_force_host_platform_device_count=" not in os.environ.get("XLA_FLAGS",
                                                                      ""):
        use_all_cpu_cores()


def start(args: argparse.Namespace) -> None:
    """Set up JAX for the command: one CPU device per core and, with
    ``args.distributed``, jax.distributed over all processes. Call it before any
    JAX computation (every sub-command does, through sweeps.cli.main)."""
    if not getattr(args, "distributed", False):
        stray = [f"--{name.replace('_', '-')}" for name in
                 ("coordinator", "num_processes", "process_id")
                 if getattr(args, name, None) is not None]
        if stray:
            raise _usage(f"{' and '.join(stray)} only go with --distributed")
        use_all_cpu_cores()
        return
    coordinator, n, pid = _check(args)
    _use_cpu_cores_distributed()
    try:
        jax.distributed.initialize(coordinator, n, pid)
    except ValueError as err:  # settings the cluster manager left out or bad
        raise _usage(f"--distributed: {err}") from err


def is_multiprocess() -> bool:
    """Whether this run spans several processes (jax.distributed is up with >1)."""
    return jax.distributed.is_initialized() and jax.process_count() > 1


def is_main() -> bool:
    """Whether this process writes the run's files (process 0; always, alone)."""
    return not is_multiprocess() or jax.process_index() == 0


def sync(name: str) -> None:
    """A barrier of every process (``name`` must match across them); no-op alone."""
    if is_multiprocess():
        from jax.experimental import multihost_utils

        multihost_utils.sync_global_devices(name)


def _gather(x) -> np.ndarray:
    from jax.experimental import multihost_utils

    return multihost_utils.process_allgather(x, tiled=True)


def to_host(tree):
    """Every jax.Array leaf of ``tree`` whole on the host as numpy (other leaves
    as they are): np.asarray alone, a gather over the processes where a leaf
    spans other processes' devices. Collective when several processes run: all
    must call it, in the same order."""
    def one(x):
        if not isinstance(x, jax.Array):
            return x
        return np.asarray(x) if x.is_fully_addressable else _gather(x)

    return jax.tree.map(one, tree)


def addressable(tree):
    """``tree`` with every leaf that spans other processes' devices gathered to
    the host (numpy); the others as they are (so alone it is ``tree`` itself).
    Collective like to_host."""
    def one(x):
        if isinstance(x, jax.Array) and not x.is_fully_addressable:
            return _gather(x)
        return x

    return jax.tree.map(one, tree)


_SHARED_PID: int | None = None


def shared_pid() -> int:
    """Process 0's pid, the same on every process (for temporary names that all
    processes write into together); collective the first time."""
    global _SHARED_PID
    if _SHARED_PID is None:
        _SHARED_PID = os.getpid()
        if is_multiprocess():
            from jax.experimental import multihost_utils

            _SHARED_PID = int(multihost_utils.broadcast_one_to_all(
                np.int32(_SHARED_PID)))
    return _SHARED_PID


def agent_mesh(n_agents: int):
    """A 1-D mesh named 'agents' over the most devices that divide ``n_agents``
    (all global devices when the run spans several hosts). Over several
    processes every one must hold a device of it (a process outside a mesh
    cannot gather its arrays): UsageError otherwise."""
    mesh = dividing_mesh(n_agents, AGENT_AXIS)
    if is_multiprocess():
        held = {d.process_index for d in mesh.devices.flat}
        if len(held) < jax.process_count():
            raise _usage(
                f"{n_agents} agents split evenly over {mesh.size} of the run's "
                f"{jax.device_count()} devices, which leaves "
                f"{jax.process_count() - len(held)} of its {jax.process_count()} "
                "processes without one; allowed: 1, 2 or 4 processes, or more "
                "devices per process")
    return mesh
