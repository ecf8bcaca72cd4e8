"""Spread a batch of gliders over the local devices (one mesh axis, "batch").

XLA runs one computation's elementwise loops on one core, so a batch of gliders on
a single CPU device uses one core however many there are. Splitting the host into
one XLA device per core and sharding the batch axis over them runs the shards in
parallel. On a CPU host::

    import os
    os.environ["XLA_FLAGS"] = "--xla_force_host_platform_device_count=2"
    # ... only then import jax (or at least before its first computation)

    from glider_jax.sharding import batch_mesh, shard_batch
    mesh = batch_mesh()                      # all local devices, axis "batch"
    obs, state = jax.vmap(env.reset, in_axes=(0, None))(keys, params)
    obs, state = shard_batch((obs, state), mesh)
    # jit(vmap(env.step)) on sharded inputs runs each shard on its own device;
    # the gliders are independent, so XLA inserts no communication.

``force_host_device_count`` sets the flag for you when JAX's backends are not yet
up. On a GPU or TPU host ``batch_mesh()`` simply spans the accelerators.
"""

from __future__ import annotations

import os
import re

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

#: Name of the mesh axis the batch is split along.
BATCH_AXIS = "batch"

_COUNT_FLAG = "--xla_force_host_platform_device_count"


def force_host_device_count(count: int | None = None) -> int:
    """Ask XLA for ``count`` CPU devices (default: one per available core).

    Edits ``XLA_FLAGS``, so it works only before JAX creates its backends (before
    the first ``jax.devices()`` or computation); raises RuntimeError after that
    unless the CPU already has ``count`` devices. Returns ``count``.
    """
    if count is None:
        count = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") \
            else (os.cpu_count() or 1)
    count = int(count)
    if count < 1:
        raise ValueError(f"count = {count}: the allowed values are whole numbers >= 1")
    from jax._src import xla_bridge

    if xla_bridge.backends_are_initialized():
        have = len(jax.devices("cpu"))
        if have == count:
            return count
        raise RuntimeError(
            f"JAX's backends are already initialised with {have} CPU device(s); set "
            f"XLA_FLAGS={_COUNT_FLAG}={count} before the first JAX computation"
        )
    flags = re.sub(rf"{_COUNT_FLAG}=\S+", "", os.environ.get("XLA_FLAGS", ""))
    os.environ["XLA_FLAGS"] = f"{flags} {_COUNT_FLAG}={count}".strip()
    return count


def batch_mesh(devices=None, axis_name: str = BATCH_AXIS) -> Mesh:
    """A 1-D mesh over ``devices`` (default: the default backend's local devices)."""
    devices = jax.local_devices() if devices is None else list(devices)
    if not devices:
        raise ValueError("batch_mesh needs at least one device")
    return Mesh(np.asarray(devices), (axis_name,))


def _interleave_processes(devices: list) -> list:
    """Devices ordered first device of each process, then second, ...: a prefix
    then spreads over the processes (the order is unchanged within one)."""
    seen: dict[int, int] = {}
    rank = []
    for d in devices:
        p = getattr(d, "process_index", 0)
        rank.append((seen.get(p, 0), p))
        seen[p] = seen.get(p, 0) + 1
    return [d for _, d in sorted(zip(rank, devices, strict=True),
                                 key=lambda rd: rd[0])]


def dividing_mesh(n: int, axis_name: str = BATCH_AXIS, devices=None) -> Mesh:
    """A 1-D mesh over the most of ``devices`` (default: every global device, all
    hosts included) whose count divides a batch of ``n``, so no padding is needed.
    Over several processes the devices are taken in turn from each, so that a mesh
    of fewer than all of them still spans every process it can."""
    devices = jax.devices() if devices is None else list(devices)
    count = max(d for d in range(1, len(devices) + 1) if n % d == 0)
    return batch_mesh(_interleave_processes(devices)[:count], axis_name)


def batch_sharding(mesh: Mesh, axis_name: str = BATCH_AXIS) -> NamedSharding:
    """Leading axis split over ``axis_name``, the other axes whole."""
    return NamedSharding(mesh, PartitionSpec(axis_name))


def replicated(mesh: Mesh) -> NamedSharding:
    """Every device holds the whole array (for parameters shared by the batch)."""
    return NamedSharding(mesh, PartitionSpec())


def _place(host: np.ndarray, sharding: NamedSharding) -> jax.Array:
    """A global array from a host array that every process holds whole: each
    process fills its own devices' shards (so it works across hosts too)."""
    return jax.make_array_from_callback(host.shape, sharding, lambda idx: host[idx])


def shard_batch(tree, mesh: Mesh, axis_name: str = BATCH_AXIS):
    """Place every array leaf of ``tree`` with its leading (batch) axis split over
    the mesh; 0-d leaves are replicated. Every process must hold the whole tree
    (as when each builds it from the same spec); the mesh may span several hosts.

    Raises ValueError naming the leaf when a leading axis does not divide evenly
    (pad the batch to a multiple of ``mesh.shape[axis_name]``).
    """
    n = mesh.shape[axis_name]
    split, whole = batch_sharding(mesh, axis_name), replicated(mesh)

    def place(path, leaf):
        host = np.asarray(leaf)
        if host.ndim == 0:
            return _place(host, whole)
        if host.shape[0] % n:
            raise ValueError(
                f"leaf {jax.tree_util.keystr(path) or '<root>'} has leading axis "
                f"{host.shape[0]}, which does not split over {n} devices: the "
                f"allowed sizes are multiples of {n}"
            )
        return _place(host, split)

    return jax.tree_util.tree_map_with_path(place, tree)


def replicate(tree, mesh: Mesh):
    """Place every array leaf of ``tree`` whole on every device of the mesh."""
    whole = replicated(mesh)
    return jax.tree.map(lambda leaf: _place(np.asarray(leaf), whole), tree)


def stack_trees(trees):
    """Stack a list of equal pytrees (e.g. EnvParams) along a new leading axis."""
    return jax.tree.map(lambda *xs: jnp.stack([jnp.asarray(x) for x in xs]), *trees)
