"""Scale-out: the agents' batch axis sharded over every local (or global) device.

On a CPU, ``use_all_cpu_cores()`` must run before JAX is imported: XLA runs one
compiled loop on one core, so one host device per core lets the two halves of a
batch run in parallel. ``initialize_multihost()`` wraps jax.distributed for runs
over several hosts (each host then shards its part of the global batch).
"""

from __future__ import annotations

import os
import sys

FLAG = "--xla_force_host_platform_device_count"


def use_all_cpu_cores(count: int | None = None) -> None:
    """Ask XLA for one CPU device per core (no-op once JAX is imported or set)."""
    if "jax" in sys.modules or FLAG in os.environ.get("XLA_FLAGS", ""):
        return
    n = count or len(os.sched_getaffinity(0))
    os.environ["XLA_FLAGS"] = f"{os.environ.get('XLA_FLAGS', '')} {FLAG}={n}".strip()


def initialize_multihost() -> None:
    """jax.distributed.initialize() from the environment (coordinator address,
    process count and id: JAX_COORDINATOR_ADDRESS etc., or a cluster manager)."""
    import jax

    jax.distributed.initialize()


def agent_mesh(n_agents: int):
    """A 1-D mesh named 'agents' over the most devices that divide ``n_agents``."""
    import jax
    import numpy as np

    devices = jax.devices()
    n = max(d for d in range(1, len(devices) + 1) if n_agents % d == 0)
    return jax.sharding.Mesh(np.asarray(devices[:n]), ("agents",))


def agent_sharding(mesh):
    """Shard the leading (agent) axis of every leaf over the mesh."""
    import jax

    return jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("agents"))


def shard_agents(tree, sharding):
    """Place a pytree whose leaves lead with the agent axis onto the sharding."""
    import jax

    return jax.device_put(tree, sharding)
