"""Split batches of trials over every local device (``jax.sharding.Mesh`` + ``NamedSharding``).

Trials are independent, so a batch is cut along its leading (trial) axis into
one equal slice per device; the model, the prisms and any ``extra`` pytree (the
CNN weights) are replicated. The batch function runs under ``jax.shard_map``:
each device runs the ordinary vmapped trial on its own slice, so nothing
crosses devices during a trial (MJX's solver ``while_loop`` stops on each
device's own trials, not on a global any-converged reduction), and only the
results come back. A batch whose size is not a multiple of the device count is
padded with repeats of its last trial and the padding is cut off the results.

Typical use (``runner.run_params`` does this by default when more than one
device is visible)::

    fn = sharding.sharded_batch_fn(trial.make_batch_fn(scene.static, cfg))
    results, records = fn(scene.mjx_model, scene.prisms, params, extra)

Several hosts: see ``docs/scaling.md`` (``jax.distributed.initialize`` and
:func:`process_slice`).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding
from jax.sharding import PartitionSpec as P

#: Name of the mesh axis the trials are split along.
AXIS = "trials"


def local_mesh(devices: Sequence[jax.Device] | None = None, axis: str = AXIS) -> Mesh:
    """A 1-D mesh over ``devices`` (default: every device of this process, ``jax.local_devices()``)."""
    devs = list(jax.local_devices() if devices is None else devices)
    if not devs:
        raise ValueError("local_mesh: no devices given")
    return Mesh(np.asarray(devs, dtype=object), (axis,))


def batch_size(tree) -> int:
    """Length of the leading axis shared by every leaf of ``tree``."""
    sizes = {int(np.shape(x)[0]) for x in jax.tree.leaves(tree)}
    if len(sizes) != 1:
        raise ValueError(f"batch_size: leaves disagree on the leading (trial) axis: {sorted(sizes)}")
    return sizes.pop()


def padded_size(n: int, multiple: int) -> int:
    """``n`` rounded up to a multiple of ``multiple`` (at least one multiple)."""
    return max(1, math.ceil(n / multiple)) * multiple


def pad(tree, multiple: int):
    """Pad every leaf's leading axis to a multiple of ``multiple`` with repeats of the last row.

    Returns ``(tree, n)``, ``n`` the size before padding."""
    n = batch_size(tree)
    m = padded_size(n, multiple)
    if m == n:
        return tree, n
    idx = np.minimum(np.arange(m), n - 1)
    return jax.tree.map(lambda x: x[idx], tree), n


def unpad(tree, n: int):
    """The first ``n`` rows of every leaf (undoes :func:`pad`)."""
    return jax.tree.map(lambda x: x[:n], tree)


def batch_sharding(mesh: Mesh, axis: str = AXIS) -> NamedSharding:
    """Leading axis split over the mesh axis, the rest whole."""
    return NamedSharding(mesh, P(axis))


def replicated(mesh: Mesh) -> NamedSharding:
    return NamedSharding(mesh, P())


def shard(tree, mesh: Mesh, axis: str = AXIS):
    """Pad ``tree`` to a multiple of the mesh size and place it split over the devices; returns ``(tree, n)``."""
    tree, n = pad(tree, mesh.devices.size)
    return jax.device_put(tree, batch_sharding(mesh, axis)), n


def replicate(tree, mesh: Mesh):
    """Place a copy of ``tree`` on every device of the mesh."""
    return jax.device_put(tree, replicated(mesh))


def sharded_batch_fn(batch_fn: Callable, mesh: Mesh | None = None, axis: str = AXIS) -> Callable:
    """Wrap a ``(model, prisms, params, extra) -> (results, records)`` batch function to run split over ``mesh``.

    ``batch_fn`` is what ``trial.make_batch_fn`` returns (a jitted, vmapped
    function; it must be traceable, so not an already compiled executable).
    The wrapper pads ``params`` to a multiple of the device count, places it
    split over the devices, runs one ``jax.shard_map`` call and returns
    outputs with the padding cut off (still ``jax.Array``s, split over the
    devices). ``wrapper.lower(...)`` / ``wrapper.jitted`` give the jitted
    inner function for timing compile and run separately.
    """
    if isinstance(batch_fn, jax.stages.Compiled):
        raise TypeError("sharded_batch_fn: needs a traceable batch function, not a compiled executable")
    mesh = local_mesh() if mesh is None else mesh
    inner = jax.jit(
        jax.shard_map(batch_fn, mesh=mesh, in_specs=(P(), P(), P(axis), P()), out_specs=P(axis), check_vma=False)
    )

    def run(model, prisms, params, extra=None):
        params, n = shard(params, mesh, axis)
        # mjx.put_model commits the model to one device: copy it (and the rest) to every device (no-op if there).
        model, prisms, extra = replicate((model, prisms, extra), mesh)
        out = inner(model, prisms, params, extra)
        return unpad(out, n)

    def lower(model, prisms, params, extra=None):
        params, _ = shard(params, mesh, axis)
        model, prisms, extra = replicate((model, prisms, extra), mesh)
        return inner.lower(model, prisms, params, extra)

    run.lower = lower
    run.jitted = inner
    run.mesh = mesh
    return run


@functools.lru_cache(maxsize=32)
def _cached(batch_fn, devices: tuple, axis: str):
    return sharded_batch_fn(batch_fn, local_mesh(devices, axis), axis)


def cached_sharded_batch_fn(batch_fn: Callable, devices: Sequence[jax.Device] | None = None, axis: str = AXIS):
    """:func:`sharded_batch_fn` memoised on ``(batch_fn, devices)``, so repeated runs reuse one compiled program."""
    devs = tuple(jax.local_devices() if devices is None else devices)
    return _cached(batch_fn, devs, axis)


def process_slice(n: int, index: int | None = None, count: int | None = None) -> slice:
    """The trials ``[start, stop)`` of ``n`` that process ``index`` of ``count`` runs.

    Multi-host: contiguous, balanced slices.

    Defaults: ``jax.process_index()`` and ``jax.process_count()`` (1 process
    unless ``jax.distributed.initialize`` was called).
    """
    index = jax.process_index() if index is None else int(index)
    count = jax.process_count() if count is None else int(count)
    if not 0 <= index < count:
        raise ValueError(f"process_slice: index {index} outside 0..{count - 1}")
    per, extra = divmod(n, count)
    start = index * per + min(index, extra)
    return slice(start, start + per + (1 if index < extra else 0))


def to_numpy(tree):
    """Gather (possibly split) arrays to host NumPy."""
    return jax.tree.map(lambda x: np.asarray(jax.device_get(x)), tree)


def tile(tree, n: int):
    """Repeat a small batch cyclically to ``n`` trials (benchmarks: many trials from a few drawn ones)."""
    k = batch_size(tree)
    idx = jnp.asarray(np.arange(n) % k)
    return jax.tree.map(lambda x: x[idx], tree)
