"""The constants of ``auto``'s cost model (``mjx_push.engine.backend.Costs``), measured on this machine.

    python benchmarks/backend_cost.py --out cost_cpu.json                        # CPU: both engines
    python benchmarks/backend_cost.py --n 4096 --mjx-only --out cost_gpu.json    # accelerator: MJX's side
    python benchmarks/backend_cost.py --perception cnn --n 16 --out cost_cnn.json

Runs Experiment 1 trials through the engine once with ``backend="mujoco"`` (on every core) and once with
``backend="mjx"`` (the device's default layout, compiled ahead and timed apart), and prints the fields of
``Costs`` they give: a move's core seconds in C MuJoCo, the workers' start, the MJX program's start (compile or
store load) and its cost a trial-move (CPU, per core) or a pool iteration (accelerator). With ``--perception
cnn`` the CNN's share is the difference to an oracle run of the same trials. Nothing here changes the model:
copy the printed values into ``COSTS`` and the table in ``benchmarks/RESULTS.md``.
"""

from __future__ import annotations

import argparse
import sys
import time

import _common as C
import numpy as np

from mjx_push import engine, trial
from mjx_push.engine import backend, cbackend
from mjx_push.engine.options import RunOptions


def c_side(scene, params, cfg, perception: str) -> dict:
    """C MuJoCo on every core: CPU seconds a move (the workers' own, robust on a shared machine), the workers'
    start (the wall time not spent in trials)."""
    out = engine.run_trials(scene, params, cfg, RunOptions(backend="mujoco", perception=perception, progress=False))
    st = out.stats
    w = max(1, st["workers"])
    return {
        "wall_s": st["run_s"],
        "workers": st["workers"],
        "core_s": st["core_s"],
        "moves": st["moves"],
        "cpu_s": st["cpu_s"],
        "move_core_s": st["cpu_s"] / st["moves"],
        "start_s": max(0.0, st["run_s"] - st["core_s"] / w),
        "summary": out.summary(),
    }


def mjx_side(scene, params, cfg, perception: str) -> dict:
    """MJX in the device's layout: the program's start, then a trial-move's CPU seconds (the cost on a CPU,
    robust on a shared machine) or a pool iteration's wall seconds (an accelerator)."""
    options = RunOptions(backend="mjx", perception=perception, progress=False, keep_records=False)
    t, c = time.perf_counter(), time.process_time()
    program = engine.prepare(scene, cfg, params, options, ahead=True)
    start_s, start_cpu_s = time.perf_counter() - t, time.process_time() - c
    t, c = time.perf_counter(), time.process_time()
    out = program.run(params)
    run_s, run_cpu_s = time.perf_counter() - t, time.process_time() - c
    pool = out.stats["pool"] or {}
    moves = int(np.sum(out.results["moves"]))
    batches = int(np.ceil(len(out.results["moves"]) / program.layout.width))
    iterations = pool.get("iterations") or cfg.max_moves * batches
    return {
        "start_s": start_s,
        "start_cpu_s": start_cpu_s,
        "program": program.source,
        "run_s": run_s,
        "run_cpu_s": run_cpu_s,
        "layout": program.layout.kind,
        "width": program.layout.width,
        "iterations": iterations,
        "trial_moves": moves,
        "move_core_s": run_cpu_s / moves,
        "iteration_s": run_s / iterations,
        "summary": out.summary(),
    }


def main(argv=None) -> int:
    ap = C.base_args(argparse.ArgumentParser(description=__doc__.split("\n\n")[0]))
    ap.add_argument("--n", type=int, default=None, help="trials (default: 8 a core)")
    ap.add_argument("--max-moves", type=int, default=300)
    ap.add_argument("--perception", choices=("oracle", "cnn"), default="oracle")
    ap.add_argument("--mjx-only", action="store_true", help="skip C MuJoCo (an accelerator's host: measure it apart)")
    a = ap.parse_args(argv)
    cores = cbackend.host_cores()
    n = a.n or 8 * cores
    if n < 1 or a.max_moves < 1:
        ap.error("--n and --max-moves: must be >= 1")
    info = C.device_info()
    C.print_device(info)
    scene = C.blue_scene()
    params = C.draw(scene, n, a.seed, distinct=256)
    cfg = trial.TrialConfig(max_moves=a.max_moves)
    doc = {
        "benchmark": "backend_cost",
        "info": info,
        "n": n,
        "max_moves": a.max_moves,
        "perception": a.perception,
        "host_cores": cores,
        "steps_per_move": backend.steps_per_move(cfg),
    }
    perceptions = ["oracle"] + (["cnn"] if a.perception == "cnn" else [])
    for p in perceptions:
        if not a.mjx_only:
            doc[f"mujoco_{p}"] = c_side(scene, params, cfg, p)
            print(f"C MuJoCo {p}: {doc[f'mujoco_{p}']}", flush=True)
        doc[f"mjx_{p}"] = mjx_side(scene, params, cfg, p)
        print(f"MJX {p}: {doc[f'mjx_{p}']}", flush=True)
        C.write_json(a.out, doc)
    doc["costs"] = suggested(doc, info["backend"])
    print(f"Costs fields for {info['device']} ({info['backend']}): {doc['costs']}", flush=True)
    C.write_json(a.out, doc)
    return 0


def suggested(doc: dict, device: str) -> dict:
    """The ``Costs`` fields these runs measure (the others are absent)."""
    s = {}
    if "mujoco_oracle" in doc:
        s.update(c_move_core_s=doc["mujoco_oracle"]["move_core_s"], c_start_s=doc["mujoco_oracle"]["start_s"])
    if "mujoco_cnn" in doc:
        s["c_cnn_frame_core_s"] = doc["mujoco_cnn"]["move_core_s"] - doc["mujoco_oracle"]["move_core_s"]
    m = doc["mjx_oracle"]
    if device == "cpu":
        s.update(mjx_cpu_start_s=m["start_cpu_s"], mjx_cpu_move_core_s=m["move_core_s"])
        if "mjx_cnn" in doc:
            s["mjx_cpu_cnn_frame_core_s"] = doc["mjx_cnn"]["move_core_s"] - m["move_core_s"]
    else:
        s.update(mjx_acc_start_s=m["start_s"], mjx_acc_iteration_s=m["iteration_s"])
        if "mjx_cnn" in doc:
            c = doc["mjx_cnn"]
            s["mjx_acc_cnn_iteration_s"] = (c["iteration_s"] - m["iteration_s"]) * 512 / max(1, c["width"])
    return {k: round(v, 6) for k, v in s.items()}


if __name__ == "__main__":
    sys.exit(main())
