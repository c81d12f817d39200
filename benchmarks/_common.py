"""Shared pieces of the benchmark scripts: device facts, time budgets, timing, trial sets and JSON output.

The scripts run from the repository root (``python benchmarks/X.py``), which
puts this folder on ``sys.path``; importing this module enables the persistent
compilation cache (``mjx_push.engine.cache``) before anything compiles. Every
trial a benchmark runs goes through the engine (``engine.prepare`` /
``engine.run_trials``); :func:`run_timed` times its compile and run apart.
"""

from __future__ import annotations

import datetime
import json
import os
import platform
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from mjx_push import control, engine, experiments, randomize, trial
from mjx_push.engine import cache as compile_cache
from mjx_push.engine import cbackend, sharding
from mjx_push.engine.options import RunOptions
from mjx_push.physics import Physics
from mjx_push.placement import Placement
from mjx_push.scenario import Randomization
from mjx_push.scenes import catalog

CACHE_DIR = compile_cache.enable()


def device_info() -> dict:
    devs = jax.devices()
    return {
        "device": str(devs[0].device_kind),
        "backend": jax.default_backend(),
        "device_count": len(devs),
        "local_device_count": jax.local_device_count(),
        "process_count": jax.process_count(),
        "jax": jax.__version__,
        "mujoco": mujoco.__version__,
        "cpu_count": os.cpu_count(),
        "host": platform.node(),
        "python": platform.python_version(),
        "xla_flags": os.environ.get("XLA_FLAGS", ""),
        "compile_cache": str(CACHE_DIR) if CACHE_DIR else None,
        "date": datetime.datetime.now().astimezone().isoformat(timespec="seconds"),
        "argv": sys.argv,
    }


def print_device(info: dict) -> None:
    print(
        f"device: {info['device']} ({info['backend']}) x{info['device_count']}, jax {info['jax']}, "
        f"mujoco {info['mujoco']}, {info['cpu_count']} CPU cores, compile cache {info['compile_cache']}",
        flush=True,
    )


class Budget:
    """Wall-clock budget of a script: later items are skipped (and listed) once it runs out."""

    def __init__(self, seconds: float | None):
        self.t0 = time.perf_counter()
        self.seconds = seconds

    def elapsed(self) -> float:
        return time.perf_counter() - self.t0

    def left(self) -> float:
        return float("inf") if self.seconds is None else self.seconds - self.elapsed()

    def allows(self, estimate_s: float) -> bool:
        return estimate_s <= self.left()


def block(x):
    return jax.block_until_ready(x)


def timed(fn, *args, reps: int = 1):
    """``(first_s, best_s, out)``: the first call's time, the best of ``reps`` further calls (or the first if 0)."""
    t = time.perf_counter()
    out = block(fn(*args))
    first = time.perf_counter() - t
    best = first
    times = []
    for _ in range(reps):
        t = time.perf_counter()
        out = block(fn(*args))
        times.append(time.perf_counter() - t)
    if times:
        best = min(times)
    return first, best, out


def compile_timed(jitted, *args):
    """``(compiled, lower_s, compile_s)`` of a jitted function for these arguments."""
    t = time.perf_counter()
    lowered = jitted.lower(*args)
    t1 = time.perf_counter()
    compiled = lowered.compile()
    return compiled, t1 - t, time.perf_counter() - t1


def is_oom(e: BaseException) -> bool:
    s = f"{type(e).__name__} {e}"
    return "RESOURCE_EXHAUSTED" in s or "Out of memory" in s or "out of memory" in s or "OOM" in s


# --- trial sets ------------------------------------------------------------------------------------


def exp1_specs(n: int):
    """``n`` Experiment 1 trials (blue square, planar, start 1): the 21 offset x angle cells in turn."""
    cells = [(o, a) for o in experiments.EXP1_OFFSETS_MM for a in experiments.EXP1_ANGLES_DEG]
    return [
        randomize.TrialSpec(
            "planar", experiments.STARTS_W["start1"], experiments.TARGET_W, Placement("face", *cells[i % len(cells)])
        )
        for i in range(n)
    ]


def blue_scene(physics: Physics | None = None) -> engine.Scene:
    return engine.build_scene(catalog.BUILTIN_OBJECTS["blue_square"], physics or Physics())


def draw(scene, n: int, seed: int = 0, distinct: int | None = None):
    """TrialParams for ``n`` Experiment 1 trials; with ``distinct``, only that many are drawn and tiled to ``n``.

    Object placement runs on the host (~0.1-0.2 s a trial), so large batches
    repeat a few drawn trials (their randomised physics and noise keys too).
    """
    k = n if distinct is None else max(1, min(n, distinct))
    params = randomize.draw_params(scene, exp1_specs(k), control.Gains.paper(), Randomization(), seed)
    return params if k == n else sharding.tile(params, n)


def scene_info(scene) -> dict:
    """The scene's physics config and model sizes, for the record."""
    m = scene.mj_model
    return {
        "physics": scene.physics.to_dict(),
        "timestep_s": float(m.opt.timestep),
        "nv": int(m.nv),
        "npair": int(m.npair),
        "ngeom": int(m.ngeom),
        "cone": ("pyramidal", "elliptic")[int(m.opt.cone)],
        "solver": int(m.opt.solver),
        "iterations": int(m.opt.iterations),
        "ls_iterations": int(m.opt.ls_iterations),
    }


def trial_cfg(max_moves: int, **kw) -> trial.TrialConfig:
    return trial.TrialConfig(max_moves=max_moves, **kw)


def steps_per_trial(cfg) -> int:
    """Physics steps one MJX trial always runs (it plays every move, frozen once ended)."""
    return cfg.initial_settle_substeps + cfg.max_moves * steps_per_move(cfg)


def steps_per_move(cfg) -> int:
    return cfg.move_substeps + cfg.tap_substeps + cfg.settle_substeps + cfg.back_substeps


def trial_job(params_np, i: int) -> dict:
    """Trial ``i`` of host (NumPy) TrialParams as the plain dict ``np_push.CTrial.run`` takes."""
    return cbackend.trial_job(params_np, i)


def oracle_noise(params, max_moves: int) -> np.ndarray:
    """(n, max_moves, 3) float64: exactly the MJX oracle's draws (``perception.oracle`` with ``fold_in(key, k)``)."""

    def one(key, sd):
        ks = jax.vmap(lambda k: jax.random.fold_in(key, k))(jnp.arange(max_moves))
        return jax.vmap(lambda k: jax.random.normal(k, (3,), jnp.float32))(ks) * sd

    return np.asarray(jax.jit(jax.vmap(one))(params.key, params.noise.sd), np.float64)


# --- running through the engine --------------------------------------------------------------------


def batch_options(chunk: int | None = None, perception: str = "oracle", keep_records: bool = True) -> RunOptions:
    """Fixed batches of ``chunk`` trials (None: the engine's width for the device), no progress bar."""
    return RunOptions(perception=perception, layout="batch", chunk=chunk, keep_records=keep_records, progress=False)


def fmt_s(seconds: float | None) -> str:
    """A compile time for a log line (None: the program compiles on its first run, in the run's time)."""
    return "on first run" if seconds is None else f"{seconds:.1f} s"


def run_timed(
    obj,
    specs,
    gains,
    cfg: trial.TrialConfig,
    physics: Physics = Physics(),
    randomization: Randomization = Randomization(),
    seed: int = 0,
    options: RunOptions | None = None,
):
    """Build the scene, draw ``specs``, compile and run them through the engine, timing each phase apart:
    ``(results, records, {setup_s, compile_s, run_s, layout, width, program})``."""
    options = RunOptions(progress=False) if options is None else options
    t0 = time.perf_counter()
    scene = engine.build_scene(obj, physics)
    params = randomize.draw_params(scene, specs, gains, randomization, seed)
    setup_s = time.perf_counter() - t0
    program = engine.prepare(scene, cfg, params, options, ahead=True)
    out = program.run(params)
    compile_s = out.stats["compile_s"]
    times = {
        "setup_s": round(setup_s, 1),
        "compile_s": None if compile_s is None else round(compile_s, 1),
        "run_s": round(out.stats["run_s"], 1),
        "layout": out.stats["layout"],
        "width": out.stats["width"],
        "program": out.stats["program"],
    }
    return out.results, out.records, times


# --- output ----------------------------------------------------------------------------------------


def _clean(x):
    if isinstance(x, dict):
        return {str(k): _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, (np.floating, float)):
        x = float(x)
        return x if np.isfinite(x) else None
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, np.ndarray):
        return _clean(x.tolist())
    return x


def write_json(path, obj) -> None:
    """Write atomically (scripts rewrite their JSON after every item, so a killed run keeps what it measured)."""
    if path is None:
        return
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(_clean(obj), indent=1) + "\n")
    tmp.replace(path)


def base_args(ap, default_budget=None):
    ap.add_argument("--out", default=None, help="JSON file to write")
    ap.add_argument("--quick", action="store_true", help="tiny sizes (CPU smoke run, ~1-2 min)")
    ap.add_argument(
        "--budget-s",
        type=float,
        default=default_budget,
        help="wall-clock budget: items that would not fit are skipped and listed",
    )
    ap.add_argument("--seed", type=int, default=0)
    return ap
