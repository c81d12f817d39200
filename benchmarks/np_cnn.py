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
import time

import numpy as np

#: XLA flags for one compute thread a process.
ONE_THREAD_FLAGS = "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"


def configure_cpu() -> None:
    """Environment for a CNN worker process: the CPU backend, one thread. Call before importing jax."""
    os.environ["JAX_PLATFORMS"] = "cpu"
    flags = os.environ.get("XLA_FLAGS", "")
    if "intra_op_parallelism_threads" not in flags:
        os.environ["XLA_FLAGS"] = (flags + " " + ONE_THREAD_FLAGS).strip()


class CNNPerceiver:
    """``perceive(T_BS_fwd (4, 4) mm, T_BO (4, 4) mm, key (2,) uint32, move) -> (6,)`` with the CNN's (z, alpha, beta).

    ``prisms``: the object's ``contact.PrismSet`` as NumPy arrays (``np_push.prism_arrays``);
    ``checkpoint``: a checkpoint folder (default: the shipped one). Counts the frames and the
    seconds spent in them (``frames``, ``seconds``).
    """

    def __init__(self, prisms: dict, checkpoint: str | None = None):
        # JAX loads here, not at the top: a worker process calls configure_cpu() before it builds a perceiver.
        import jax  # noqa: PLC0415 - see the comment above
        import jax.numpy as jnp  # noqa: PLC0415

        from mjx_push import contact, geometry  # noqa: PLC0415
        from mjx_push.tactile import pipeline  # noqa: PLC0415
        from mjx_push.tactile.train import load_checkpoint  # noqa: PLC0415

        graphdef, self.state, meta = pipeline.load_default() if checkpoint is None else load_checkpoint(checkpoint)
        estimate = pipeline.make_estimator(graphdef, meta)
        ps = contact.PrismSet(**{k: jnp.asarray(v) for k, v in prisms.items()})

        def f(state, T_BS, T_BO, key, k):
            T_OS = geometry.compose(geometry.inverse(T_BO), T_BS)
            return estimate(state, T_OS, ps, jnp.zeros(2, T_BS.dtype), jax.random.fold_in(key, k))

        self._f = jax.jit(f)
        self.frames = 0
        self.seconds = 0.0

    def __call__(self, T_BS, T_BO, key, move: int) -> np.ndarray:
        t = time.perf_counter()
        zab = np.asarray(self._f(self.state, np.asarray(T_BS, np.float32), np.asarray(T_BO, np.float32),
                                 np.asarray(key, np.uint32), np.int32(move)), np.float64)
        self.seconds += time.perf_counter() - t
        self.frames += 1
        out = np.zeros(6)
        out[2:5] = zab
        return out
