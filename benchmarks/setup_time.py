"""Time the set-up of `mjx-push reproduce`: drawing (placing and randomising) trials on the CPU.

Shard mode (default) draws the shards of one experiment one after the other in this process: the first shard
includes the set-up's JAX compiles (start matrices, trial keys); later ones are the steady per-trial cost.
``--plan`` times the whole ``reproduce.plan.set_up`` of the 710 trials of Experiments 1-3 (or ``--experiments``)
with each ``--workers`` count, and the bare start of a pool of that many worker processes that import the set-up
modules (what each worker pays before its first shard); ``--save`` keeps the drawn trials (NPZ), ``--compare``
reports each array's largest difference from such a file; ``--beside-scenes`` times instead the set-up (the first
``--workers``) in a thread while the main thread builds the one-program scene, as ``reproduce.simulate`` runs them.
``import_s`` is a fresh process's import of JAX and the set-up modules (``python -c``, interpreter start included).

    python benchmarks/setup_time.py [--experiment exp1] [--object blue_square] [--shards 2] [--out FILE.json]
    python benchmarks/setup_time.py --plan [--workers 1 2] [--beside-scenes] [--save FILE.npz] [--compare FILE.npz]
        [--out FILE.json]
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import importlib
import json
import multiprocessing as mp
import os
import subprocess
import sys
import time
from pathlib import Path

import jax
import numpy as np

from mjx_push.reproduce import config as rconfig
from mjx_push.reproduce import plan as rplan
from mjx_push.reproduce import simulate as rsim

#: What a set-up worker imports before its first shard.
SETUP_MODULES = ("mjx_push.reproduce.plan", "mjx_push.randomize")


def _import_setup(_):
    """What a set-up worker imports before its first shard (run in the pool)."""
    return [importlib.import_module(m).__name__ for m in SETUP_MODULES]


def time_spawn(workers: int) -> float:
    """Seconds to start ``workers`` spawned processes that have each imported the set-up modules."""
    t = time.perf_counter()
    with rplan.spawning_on_cpu(), mp.get_context("spawn").Pool(workers, initializer=rplan.worker_init) as pool:
        pool.map(_import_setup, range(workers), chunksize=1)
    return time.perf_counter() - t


def time_import() -> float:
    """Seconds a fresh CPU process takes to import JAX and the set-up modules (interpreter start included)."""
    code = "import jax; " + "; ".join(f"import {m}" for m in SETUP_MODULES)
    t = time.perf_counter()
    subprocess.run(
        [sys.executable, "-c", code], check=True, env={**os.environ, "JAX_PLATFORMS": "cpu"}, capture_output=True
    )
    return time.perf_counter() - t


def flat_params(params_of: dict, plans: list) -> dict:
    """``{experiment/object/field: array}`` of set-up's drawn trials (the plans in order)."""
    out = {}
    for p in plans:
        leaves = jax.tree_util.tree_leaves_with_path(params_of[id(p)])
        for path, x in leaves:
            out[f"{p.experiment}/{p.object}/{jax.tree_util.keystr(path)}"] = np.asarray(x)
    return out


def compare(a: dict, b: dict) -> dict:
    """Largest absolute difference of each field (over every unit) between two :func:`flat_params`."""
    if a.keys() != b.keys():
        raise SystemExit(f"--compare: the arrays differ: {sorted(a.keys() ^ b.keys())[:5]}")
    diff: dict = {}
    for k in a:
        field = k.split("/", 2)[2]
        x, y = np.asarray(a[k]), np.asarray(b[k])
        if x.shape != y.shape or x.dtype != y.dtype:
            raise SystemExit(f"--compare: {k}: {x.shape} {x.dtype} vs {y.shape} {y.dtype}")
        d = float(np.max(np.abs(x.astype(np.float64) - y.astype(np.float64)), initial=0.0))
        diff[field] = max(diff.get(field, 0.0), d)
    return diff


def beside_scenes(cfg, plans):
    """As ``reproduce.simulate`` runs them in a fresh process: the set-up in a thread while this one builds the
    one-program scene (no compile). ``(params_of, timings)``."""
    cfg = cfg.model_copy(update={"one_program": True, "pool_slots": sum(len(p) for p in plans)})
    t = time.perf_counter()
    with cf.ThreadPoolExecutor(1) as ex:
        drawn = ex.submit(lambda: (rplan.set_up(cfg, plans, False)[0], time.perf_counter() - t))
        rsim.plan_groups(cfg, plans)
        t_scenes = time.perf_counter() - t
        params_of, t_setup = drawn.result()
    print(
        f"beside the scenes ({cfg.workers} process(es)): set-up done at {t_setup:.2f} s, scenes at {t_scenes:.2f} s",
        flush=True,
    )
    return params_of, {
        "beside_scenes": True,
        "workers": cfg.workers,
        "set_up_done_s": round(t_setup, 2),
        "scenes_done_s": round(t_scenes, 2),
    }


def plan_mode(a) -> dict:
    cfg = rconfig.make_config(out=Path("/tmp/setup_time_unused"), perception="cnn", experiments=tuple(a.experiments))
    plans = rplan.plan_units(cfg)
    n = sum(len(p) for p in plans)
    rows = []
    for w in [] if a.beside_scenes else a.workers:
        spawn = time_spawn(w) if w > 1 else 0.0
        t = time.perf_counter()
        params_of, used = rplan.set_up(cfg.model_copy(update={"workers": w}), plans, progress=False)
        dt = time.perf_counter() - t
        rows.append({"workers": used, "trials": n, "set_up_s": round(dt, 2), "spawn_import_s": round(spawn, 2)})
        print(
            f"set-up of {n} trials, {used} process(es): {dt:.2f} s (a bare pool's spawn and imports {spawn:.2f} s)",
            flush=True,
        )
    if a.beside_scenes:
        params_of, row = beside_scenes(cfg.model_copy(update={"workers": a.workers[0]}), plans)
        rows.append(row)
    doc = {"experiments": list(a.experiments), "runs": rows}
    flat = flat_params(params_of, plans)
    if a.save:
        np.savez(a.save, **flat)
    if a.compare:
        with np.load(a.compare) as ref:
            doc["max_abs_diff"] = compare(flat, dict(ref))
        print("largest difference from", a.compare, json.dumps(doc["max_abs_diff"]), flush=True)
    return doc


def shard_mode(a, ap) -> dict:
    cfg = rconfig.make_config(out=Path("/tmp/setup_time_unused"), experiments=(a.experiment,))
    plans = [p for p in rplan.plan_units(cfg) if a.object in (None, p.object)]
    if not plans:
        ap.error(f"--object: {a.object!r} is not in {a.experiment}")
    tasks = rplan.setup_tasks(plans[0], cfg.seed, cfg)[: a.shards]
    rows = []
    for k, task in enumerate(tasks):
        t = time.perf_counter()
        rplan.draw_task(task)
        dt = time.perf_counter() - t
        rows.append(
            {
                "shard": k,
                "trials": len(task[1]),
                "seconds": round(dt, 3),
                "ms_per_trial": round(1000 * dt / len(task[1]), 1),
            }
        )
        print(f"shard {k}: {len(task[1])} trials in {dt:.2f} s ({rows[-1]['ms_per_trial']} ms a trial)", flush=True)
    return {"experiment": a.experiment, "object": plans[0].object, "shards": rows}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--experiment", default="exp1", choices=["exp1", "exp2", "exp3"])
    ap.add_argument("--object", default=None, help="the experiment's object (default: its first)")
    ap.add_argument("--shards", type=int, default=2, help="shards of 64 trials to time (default 2)")
    ap.add_argument("--plan", action="store_true", help="time the whole set-up of --experiments instead")
    ap.add_argument("--experiments", nargs="+", default=["exp1", "exp2", "exp3"], help="--plan's experiments")
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2], help="--plan's process counts (default 1 2)")
    ap.add_argument(
        "--beside-scenes",
        action="store_true",
        help="--plan: time the set-up (the first --workers) beside building the one-program scene instead",
    )
    ap.add_argument("--save", default=None, help="--plan: write the drawn trials here (NPZ)")
    ap.add_argument("--compare", default=None, help="--plan: the largest differences from this --save file")
    ap.add_argument("--out", default=None, help="also write the timings here (JSON)")
    a = ap.parse_args(argv)
    if a.shards < 1:
        ap.error(f"--shards: must be >= 1, got {a.shards}")
    if min(a.workers) < 1:
        ap.error(f"--workers: must be >= 1, got {min(a.workers)}")
    jax.config.update("jax_platforms", "cpu")
    t_import = time_import()
    doc = plan_mode(a) if a.plan else shard_mode(a, ap)
    doc = {**doc, "import_s": round(t_import, 2), "cpu": jax.devices("cpu")[0].device_kind}
    if a.out:
        with open(a.out, "w") as f:
            json.dump(doc, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
