"""The ``mujoco`` backend: the engine's trials in C MuJoCo (float64), one trial at a time a worker process.

:class:`CProgram` is this backend's :class:`mjx_push.engine.run.Program`: :meth:`CProgram.run` plays each
trial with :class:`mjx_push.engine.cmujoco.CTrial` on ``spawn``-ed worker processes, one a core (JAX on the
CPU there, so no worker takes the accelerator), and returns the results and records the MJX engine returns,
with the same noise draws (``fold_in(key, move)``, in the MJX model's dtype). A trial stops when it ends, so
trials cost the moves they take. A union scene's trials run in their own object's scene (the same body, parts
and mass properties, without the parked slots).
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import dataclasses
import functools
import multiprocessing as mp
import os
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np
from tqdm.auto import tqdm

from mjx_push import contact, frames, trial
from mjx_push.engine import cmujoco, np_ports
from mjx_push.engine import scene as scene_mod
from mjx_push.engine.layout import Layout
from mjx_push.engine.options import RunOptions
from mjx_push.engine.results import Results
from mjx_push.scenes import builder as scene_builder

#: Fewer trials than this run in this process: starting workers would cost more than it saves.
INLINE_TRIALS = 2


def host_cores() -> int:
    """The cores this process may run on (its affinity, not the machine's count)."""
    return len(os.sched_getaffinity(0))


def workers_for(n: int, cores: int | None = None) -> int:
    """Worker processes for ``n`` trials: one a core, no more than trials; 0 runs them in this process."""
    w = min(n, cores or host_cores())
    return 0 if n < INLINE_TRIALS or w < 2 else w


def c_scene(scene) -> tuple:
    """``(mj_model, static dict, prisms dict)`` of a one-object scene, as a worker builds its trial from."""
    return scene.mj_model, dataclasses.asdict(scene.static), np_ports.prism_arrays(scene.prisms)


def object_scene(spec, physics) -> tuple:
    """:func:`c_scene` of ``spec``'s own planar scene (no MJX model: only the C one is needed)."""
    m, index = scene_builder.build_model(spec, "planar", physics)
    st = scene_mod.scene_static(index, physics)
    return m, dataclasses.asdict(st), np_ports.prism_arrays(contact.prism_set(spec.parts))


def c_scenes(scene, params) -> tuple[list, np.ndarray]:
    """The C scenes a set of trials needs and each trial's index into them (a union scene: one per object)."""
    n = int(np.shape(params.T_start)[0])
    if not isinstance(scene, scene_mod.UnionScene) or params.variant is None:
        return [c_scene(scene)], np.zeros(n, np.int64)
    names = list(scene.variants)
    keys = np.stack([np.asarray(scene.variants[k].geom_pos, np.float64).ravel() for k in names])
    got = np.asarray(params.variant.geom_pos, np.float64).reshape(n, -1)
    which = np.argmin(np.abs(got[:, None, :] - keys[None]).max(-1), axis=1)
    used = sorted(set(which.tolist()))
    scenes = [
        object_scene(
            scene.object if names[u] == scene.object.name else scene_builder.resolve_object(names[u]), scene.physics
        )
        for u in used
    ]
    return scenes, np.searchsorted(np.asarray(used), which)


@functools.partial(jax.jit, static_argnames=("max_moves", "dtype"))
def _draws(keys, sd, max_moves: int, dtype):
    def one(key, sd):
        ks = jax.vmap(lambda k: jax.random.fold_in(key, k))(jnp.arange(max_moves))
        return jax.vmap(lambda k: jax.random.normal(k, (3,), dtype))(ks) * sd.astype(dtype)

    return jax.vmap(one)(keys, sd)


def noise_draws(params, max_moves: int, dtype) -> np.ndarray:
    """``(n, max_moves, 3)`` float64: the MJX oracle's draws (``perception.oracle`` with ``fold_in(key, k)``),
    drawn in ``dtype`` (the MJX model's) as the MJX trial draws them."""
    keys, sd = jnp.asarray(params.key), jnp.asarray(params.noise.sd)
    return np.asarray(_draws(keys, sd, max_moves, jnp.dtype(dtype)), np.float64)


def trial_job(params, i: int) -> dict:
    """Trial ``i`` of a batch of TrialParams as the plain dict the C MuJoCo trial's ``run`` takes."""
    p = jax.tree.map(lambda x: x[i], params)
    return {
        "key": np.asarray(p.key, np.uint32),
        "gains": np_ports.gains_from(p.gains),
        "T_start": p.T_start,
        "T_target": p.T_target,
        "object_qpos": p.object_qpos,
        "tip_friction": float(p.tip_friction),
        "surface_friction": float(p.surface_friction),
        "mass_scale": float(p.mass_scale),
        "com_offset_mm": p.com_offset_mm,
        "hfield_data": p.hfield_data,
    }


def trial_jobs(params, idx: np.ndarray, noise: np.ndarray, record: bool) -> list:
    """One ``cmujoco.worker_run`` job a trial of NumPy ``params``."""
    jobs = []
    for i in range(len(idx)):
        jobs.append((int(idx[i]), trial_job(params, i), noise[i], record))
    return jobs


@contextlib.contextmanager
def spawning():
    """Worker processes start with :data:`cmujoco.WORKER_ENV` in ``os.environ``, and without importing the
    caller's main script (every worker function lives in :mod:`.cmujoco`; a script that runs trials at its top
    level, with no ``__main__`` guard, would otherwise run again in each worker). Both are restored after."""
    old = {k: os.environ.get(k) for k in cmujoco.WORKER_ENV}
    main = sys.modules["__main__"]
    hidden = {k: main.__dict__.pop(k) for k in ("__file__",) if k in main.__dict__}
    spec = getattr(main, "__spec__", None)
    main.__spec__ = None
    os.environ.update(cmujoco.WORKER_ENV)
    try:
        yield
    finally:
        main.__spec__ = spec
        main.__dict__.update(hidden)
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def play(scenes, cfg: dict, jobs: list, workers: int, cnn: bool, progress: bool, desc: str) -> tuple[list, float]:
    """Every job's result, in order, on ``workers`` processes (0: here); and the seconds until the first result
    (the workers' start and their first trials). A worker that dies raises ``BrokenProcessPool``, never hangs."""
    bar = tqdm(total=len(jobs), desc=desc, unit="trial", disable=not progress, leave=False)
    T_BW = np.asarray(frames.work_frame_np(), np.float64)
    t = time.perf_counter()
    out, first_s = [], 0.0
    if workers == 0:
        cmujoco.worker_init(scenes, cfg, T_BW, cnn)
        for j in jobs:
            out.append(cmujoco.worker_run(j))
            bar.update(1)
        bar.close()
        return out, 0.0
    ctx = mp.get_context("spawn")
    with cf.ProcessPoolExecutor(workers, ctx, cmujoco.worker_init, (scenes, cfg, T_BW, cnn)) as ex:
        with spawning():  # the executor starts its processes as the jobs are submitted
            results = ex.map(cmujoco.worker_run, jobs)
        for r in results:
            out.append(r)
            first_s = first_s or time.perf_counter() - t
            bar.update(1)
    bar.close()
    return out, first_s


def assemble(out: list, n: int, max_moves: int, keep_records: bool) -> tuple[dict, dict]:
    """The workers' trials as the MJX engine's ``(results, records)`` dicts (records zero after a trial ended)."""
    res = {
        "status": np.array([r["status"] for r in out], np.int32),
        "moves": np.array([r["moves"] for r in out], np.int32),
    }
    for k in ("y_targ_mm", "distance_mm", "T_sensor_w", "T_object_w"):
        res[k] = np.array([r[k] for r in out], np.float64)
    if not keep_records:
        return res, {}
    rec = {
        k: np.zeros((n, max_moves) + s, bool if k == "active" else np.float64) for k, s in cmujoco.RECORD_SHAPES.items()
    }
    for i, r in enumerate(out):
        m = int(r["moves"])
        for k in rec:
            rec[k][i, :m] = r["records"][k]
    return res, rec


@dataclasses.dataclass
class CProgram:
    """The ``mujoco`` backend's program for ``n`` trials of a scene: nothing to compile; :meth:`run` plays them."""

    scene: object
    cfg: trial.TrialConfig
    options: RunOptions
    n: int
    reason: str = ""
    entries: tuple = ()
    compile_s: float | None = None
    source: str = "none"

    @property
    def layout(self) -> Layout:
        return Layout("processes", workers_for(self.n))

    def run(self, params: trial.TrialParams, desc: str | None = None) -> Results:
        """Play ``params`` (``n`` trials). ``stats`` has the MJX program's keys and ``workers``, ``core_s`` and
        ``cpu_s`` (the trials' wall and CPU seconds, summed) and ``parent_cpu_s`` (this process's CPU seconds,
        the trials' included when they ran here)."""
        n = int(np.shape(params.T_start)[0])
        if n != self.n:
            raise ValueError(f"params: {n} trials, but the program was prepared for {self.n}")
        t0, c0 = time.perf_counter(), time.process_time()
        o, max_moves = self.options, self.cfg.max_moves
        scenes, idx = c_scenes(self.scene, params)
        dtype = self.scene.mjx_model.opt.timestep.dtype
        params = jax.tree.map(np.asarray, params)
        noise = noise_draws(params, max_moves, dtype) if o.perception == "oracle" else np.zeros((n, max_moves, 3))
        jobs = trial_jobs(params, idx, noise, o.keep_records)
        workers = workers_for(n)
        out, start_s = play(
            scenes, dataclasses.asdict(self.cfg), jobs, workers, o.perception == "cnn", o.progress, desc or o.desc
        )
        res, rec = assemble(out, n, max_moves, o.keep_records)
        stats = {
            "backend": "mujoco",
            "backend_reason": self.reason,
            "layout": "processes",
            "width": workers,
            "program": "none",
            "compile_s": None,
            "run_s": round(time.perf_counter() - t0, 3),
            "rerun_stale_program": False,
            "pool": None,
            "check_s": None,
            "workers": workers,
            "first_result_s": round(start_s, 3),
            "core_s": round(sum(r["seconds"] for r in out), 3),
            "cpu_s": round(sum(r["cpu_s"] for r in out), 3),
            "parent_cpu_s": round(time.process_time() - c0, 3),
            "physics_steps": int(sum(r["physics_steps"] for r in out)),
            "moves": int(res["moves"].sum()),
        }
        return Results(res, rec, stats)
