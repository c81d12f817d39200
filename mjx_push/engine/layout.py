"""How many trials run side by side, and whether as fixed batches or a refilling pool, for a device.

On a CPU every slot-move costs the cores, so a pool always pays: a quarter as many slots as trials, at most
:data:`CPU_WIDTH` (each slot runs about four trials; the tail of the last ones stays short). On an accelerator
the cost of a move is flat up to thousands of trials side by side, so a pool pays only where the trials exceed
one batch; its width is :data:`ACCELERATOR_WIDTH`, or less where the CNN's activations would not fit in
:data:`MEMORY_FRACTION` of the device's memory. With several local devices fixed batches are sharded over all
of them (:mod:`mjx_push.engine.sharding`); a pool runs on one.
"""

from __future__ import annotations

import dataclasses
import math
import os

import jax

from mjx_push.engine.options import RunOptions

#: Trials side by side on a CPU, at most.
CPU_WIDTH = 32
#: Trials side by side on an accelerator, at most: past this a move's cost grows with the batch.
ACCELERATOR_WIDTH = 4096
#: The share of the device's memory the CNN's activations may take; the rest holds the physics state,
#: the records and XLA's temporaries.
MEMORY_FRACTION = 0.25
#: The CNN's widest layer's input and output are live together: two activations a trial.
LIVE_ACTIVATIONS = 2
FLOAT_BYTES = 4


@dataclasses.dataclass(frozen=True)
class Layout:
    """``kind`` (``batch`` or ``pool``) and ``width``: the batch chunk, or the pool's slots."""

    kind: str
    width: int

    @property
    def pooled(self) -> bool:
        return self.kind == "pool"


def device_memory_bytes(device=None) -> int:
    """The memory the device can hold: its allocator limit on an accelerator, the host's RAM on a CPU."""
    device = device or jax.devices()[0]
    try:
        stats = device.memory_stats() or {}
    except Exception:  # noqa: BLE001 - some backends have no memory stats
        stats = {}
    if stats.get("bytes_limit"):
        return int(stats["bytes_limit"])
    return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))


def cnn_trial_bytes(cnn_config: dict) -> int:
    """Activation bytes one trial's CNN call holds at its widest layer (full-resolution convolutions)."""
    side, filters = int(cnn_config["input_size"]), int(cnn_config["filters"])
    return LIVE_ACTIVATIONS * side * side * filters * FLOAT_BYTES


def max_width(backend: str, perception: str, cnn_config: dict | None = None, memory_bytes: int | None = None) -> int:
    """The most trials side by side on ``backend`` with ``perception`` (the CNN bounded by the device's memory)."""
    cap = CPU_WIDTH if backend == "cpu" else ACCELERATOR_WIDTH
    if perception == "cnn" and cnn_config is not None:
        mem = device_memory_bytes() if memory_bytes is None else memory_bytes
        cap = min(cap, max(1, int(MEMORY_FRACTION * mem // cnn_trial_bytes(cnn_config))))
    return cap


def balanced(n: int, cap: int) -> int:
    """The chunk that splits ``n`` trials into the fewest calls of at most ``cap``, as evenly as possible."""
    return math.ceil(n / math.ceil(n / cap))


def choose(n: int, options: RunOptions, backend: str, cap: int, devices: int = 1) -> Layout:
    """The layout for ``n`` trials: what ``options`` ask for, else the device's default (module docstring)."""
    if n < 1:
        raise ValueError("trials: need at least one trial to run")
    if options.chunk is not None:
        return Layout("batch", min(options.chunk, n))
    if options.slots is not None:
        return Layout("pool", min(options.slots, n))
    if options.layout == "batch":
        return Layout("batch", balanced(n, cap))
    if options.layout == "pool":
        return Layout("pool", min(n, cap if backend != "cpu" else max(1, min(cap, math.ceil(n / 4)))))
    if devices > 1:
        return Layout("batch", balanced(n, cap))
    if backend == "cpu":
        return Layout("pool", max(1, min(cap, math.ceil(n / 4))))
    return Layout("pool", cap) if n > cap else Layout("batch", balanced(n, cap))
