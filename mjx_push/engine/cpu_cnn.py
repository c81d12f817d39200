"""The tactile CNN in a C MuJoCo trial's loop: the shipped pipeline, one image a move, on one CPU core.

:class:`CNNPerceiver` runs our own pipeline (``tactile.pipeline.make_estimator``: renderer, preprocessing, the
Table 2 network; the shipped checkpoint), jitted for one image on the JAX CPU backend, with the MJX trial's
per-move keys (``fold_in(trial key, move)``), so the ``mujoco`` backend perceives what the ``mjx`` backend does.
A worker process imports this module only after ``cmujoco.CNN_WORKER_ENV`` is set (JAX on the CPU, one thread).
"""

from __future__ import annotations

import time

import jax
import jax.numpy as jnp
import numpy as np

from mjx_push import contact, geometry
from mjx_push.tactile import pipeline
from mjx_push.tactile.train import load_checkpoint


class CNNPerceiver:
    """``perceive(T_BS_fwd (4, 4) mm, T_BO (4, 4) mm, key (2,) uint32, move) -> (6,)`` with the CNN's (z, alpha,
    beta). ``prisms``: the object's ``contact.PrismSet`` as NumPy arrays (``np_ports.prism_arrays``);
    ``checkpoint``: a checkpoint folder (default: the shipped one). Counts the frames and their seconds."""

    def __init__(self, prisms: dict, checkpoint: str | None = None):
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
        zab = np.asarray(
            self._f(
                self.state,
                np.asarray(T_BS, np.float32),
                np.asarray(T_BO, np.float32),
                np.asarray(key, np.uint32),
                np.int32(move),
            ),
            np.float64,
        )
        self.seconds += time.perf_counter() - t
        self.frames += 1
        out = np.zeros(6)
        out[2:5] = zab
        return out
