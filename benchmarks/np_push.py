"""The push trial as a user without MJX would write it: C MuJoCo physics and a NumPy controller.

The trial and its NumPy ports now live in the engine, as its ``mujoco`` backend
(:mod:`mjx_push.engine.cmujoco`, :mod:`mjx_push.engine.np_ports`); this module keeps the names the benchmark
scripts use, and the worker plumbing of ``benchmarks/c_mujoco_baseline.py`` (one ``CTrial`` a process, the CNN
optional). It imports no JAX, so that those worker processes stay light.
"""

from __future__ import annotations

import time

import np_cnn
import numpy as np

from mjx_push.engine.cmujoco import (  # noqa: F401 - re-exported for the benchmark scripts
    DIVERGED,
    LEFT_SURFACE,
    LOST_CONTACT,
    MAX_MOVES,
    REACHED,
    RUNNING,
    STATUS_NAMES,
    CTrial,
)
from mjx_push.engine.np_ports import (  # noqa: F401 - re-exported for the benchmark scripts
    GAIN_FIELDS,
    contact_pose,
    control_step,
    gains_from,
    init_state,
    matrix_to_pose,
    oracle,
    pose_to_matrix,
    prism_arrays,
    target_offset,
)

# --- worker-process plumbing (multiprocessing, spawn) ----------------------------------------------

_WORKER: CTrial | None = None
_BARRIER = None
_CNN = None  # (prisms, checkpoint) of a CNN worker, built by its warm-up


def worker_init(mj_model, static, cfg, T_BW, prisms, cnn: bool = False, cnn_checkpoint=None, barrier=None):
    """Build this process's trial; with ``cnn``, :func:`worker_warm` adds the tactile CNN on this process's core.

    ``barrier`` (``multiprocessing.Barrier`` of the pool's size): :func:`worker_warm` waits on it, so
    that a pool's ``map`` of one warm-up job a worker reaches every worker. Nothing here can fail
    slowly: a pool restarts a worker whose initializer raises, forever.
    """
    global _WORKER, _BARRIER, _CNN
    _BARRIER = barrier
    _CNN = (prisms, cnn_checkpoint) if cnn else None
    _WORKER = CTrial(mj_model, static, cfg, T_BW, prisms)


def worker_warm(job) -> float:
    """Warm this worker up (the oracle: play ``job``; the CNN: build it and jit it with one call), then wait
    for the rest; returns the seconds the warm-up took. A failure breaks the barrier, so every worker's
    warm-up raises instead of waiting for it.
    """
    t = time.perf_counter()
    try:
        if _CNN is None:
            _WORKER.run(*job)
        else:
            if _WORKER.perceive is None:
                np_cnn.configure_cpu()
                _WORKER.perceive = np_cnn.CNNPerceiver(*_CNN)
            _WORKER.perceive(np.eye(4), np.eye(4), job[0]["key"], 0)
    except BaseException:
        if _BARRIER is not None:
            _BARRIER.abort()
        raise
    s = time.perf_counter() - t
    if _BARRIER is not None:
        _BARRIER.wait(timeout=900)
    return s


def worker_run(job):
    p, noise = job
    return _WORKER.run(p, noise)
