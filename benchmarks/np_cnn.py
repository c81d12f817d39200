"""The tactile CNN in the C MuJoCo baseline's loop: the shipped pipeline on one CPU core a worker process.

A user without MJX who wants the paper's CNN in a simulated loop renders the
tactile image and runs the network on the CPU beside C MuJoCo, one image a
move. :class:`CNNPerceiver` does that with our own pipeline
(``tactile.pipeline.make_estimator``: renderer, preprocessing, Table 2
network; the shipped checkpoint), jitted for one image on the JAX CPU backend,
so both sides of the comparison perceive with the same network, the same
rendering and the same per-move keys (``fold_in(trial key, move)``, as
``trial.run_trial``). Only the physics and the controller differ in where they
run.

:func:`configure_cpu` must run before jax is imported in the worker: it pins
the process to the CPU backend (a worker must not take the host's GPU) and to
one XLA thread, so ``--workers`` processes use that many cores.
"""

from __future__ import annotations

import os

from mjx_push.engine.cmujoco import WORKER_ENV

#: XLA flags for one compute thread a process.
ONE_THREAD_FLAGS = WORKER_ENV["XLA_FLAGS"]


def configure_cpu() -> None:
    """Environment for a CNN worker process: the CPU backend, one thread. Call before importing jax."""
    os.environ["JAX_PLATFORMS"] = "cpu"
    flags = os.environ.get("XLA_FLAGS", "")
    if "intra_op_parallelism_threads" not in flags:
        os.environ["XLA_FLAGS"] = (flags + " " + ONE_THREAD_FLAGS).strip()


def CNNPerceiver(prisms: dict, checkpoint: str | None = None):
    """The engine's CPU perceiver (:class:`mjx_push.engine.cpu_cnn.CNNPerceiver`), built after
    :func:`configure_cpu` has set the worker's environment."""
    # JAX loads here, not at the top: a worker process calls configure_cpu() before it builds a perceiver.
    from mjx_push.engine import cpu_cnn  # noqa: PLC0415 - see the comment above

    return cpu_cnn.CNNPerceiver(prisms, checkpoint)
