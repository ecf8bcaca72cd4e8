"""Scale-out: the agents' batch axis sharded over every device of the run.

Built on glider_jax.sharding (one XLA CPU device per core, a 1-D mesh,
NamedSharding). ``use_all_cpu_cores()`` must run before JAX's first computation.
``initialize_multihost()`` wraps jax.distributed for runs over several hosts.
"""

from __future__ import annotations

import jax
import numpy as np

from glider_jax.sharding import batch_mesh, batch_sharding, force_host_device_count

AGENT_AXIS = "agents"


def use_all_cpu_cores() -> None:
    """Ask XLA for one CPU device per core; a no-op once JAX's backends are up."""
    try:
        force_host_device_count()
    except RuntimeError:
        pass


def initialize_multihost() -> None:
    """jax.distributed.initialize() from the environment (coordinator address,
    process count and id: JAX_COORDINATOR_ADDRESS etc., or a cluster manager)."""
    jax.distributed.initialize()


def agent_mesh(n_agents: int):
    """A 1-D mesh named 'agents' over the most devices that divide ``n_agents``
    (all global devices when the run spans several hosts)."""
    devices = jax.devices()
    n = max(d for d in range(1, len(devices) + 1) if n_agents % d == 0)
    return batch_mesh(devices[:n], AGENT_AXIS)


def agent_sharding(mesh):
    """Shard the leading (agent) axis of every leaf over the mesh."""
    return batch_sharding(mesh, AGENT_AXIS)


def shard_agents(tree, sharding):
    """Place a pytree whose leaves lead with the agent axis onto the sharding.

    Every process holds the whole (small) tree, as the study builds it from the
    same spec everywhere, so each fills its own shards: this also works when the
    mesh spans several hosts.
    """

    def place(x):
        host = np.asarray(x)
        return jax.make_array_from_callback(host.shape, sharding,
                                            lambda index: host[index])

    return jax.tree.map(place, tree)
