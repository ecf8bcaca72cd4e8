"""Scale-out: the agents' batch axis sharded over every device of the run.

Built on glider_jax.sharding (one XLA CPU device per core, a 1-D mesh,
NamedSharding, multi-host-safe placement). ``use_all_cpu_cores()`` must run before
JAX's first computation. ``initialize_multihost()`` wraps jax.distributed for runs
over several hosts.
"""

from __future__ import annotations

import jax

from glider_jax.sharding import dividing_mesh, force_host_device_count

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
    return dividing_mesh(n_agents, AGENT_AXIS)
