"""The baseline a user would pick: the same push trials in C MuJoCo with a NumPy controller, on every CPU core.

    python benchmarks/c_mujoco_baseline.py --n 128 --max-moves 300 --out cbase.json
    python benchmarks/c_mujoco_baseline.py --quick --out /tmp/cbase.json      # CPU smoke run
    python benchmarks/c_mujoco_baseline.py --perception cnn --n 32 --out cbase_cnn.json

Experiment 1 trials (blue square, planar foam, start 1; the 21 offset x angle
cells in turn, randomised as ``Randomization()`` with ``--seed``) run in a
process pool (one ``mujoco.MjData`` per process, ``--workers`` processes,
default all cores), each trial played by ``np_push.CTrial``: the MJX trial's
move (same substeps per move, profiles, observation point and termination
tests), the oracle's perception noise drawn from the same JAX keys as the MJX
trial, and a float64 NumPy port of ``control.step``. C trials stop when they
end (reached, lost contact, ...) while an MJX trial always plays
``max_moves`` moves, so C trials/s here is per real trial.

With MJX on (default) the same trial parameters run as one MJX batch on the
default device (compile and run timed apart), and both sides' y_targ,
success rate and status counts are reported next to each other. Its trials/s
is at this (small) batch; the throughput at large batches is
``closed_loop.py``'s job.

``--perception cnn`` puts the tactile CNN in both loops: each C worker renders
the tactile image and runs the shipped Table 2 network on its one CPU core
(``np_cnn.CNNPerceiver``: our pipeline on the JAX CPU backend, the MJX trial's
per-move keys), and the MJX side runs the engine with ``perception="cnn"``. This is the
baseline for the CNN-in-the-loop speed-up: what a user would run to get
the CNN's closed loop without MJX.
"""

from __future__ import annotations

import argparse
import dataclasses
import multiprocessing as mp
import os
import sys
import time

import np_push
import numpy as np

# Nothing heavy at the top (JAX, the engine): the spawned worker processes re-import this file.


def summarize(status, y_targ, moves) -> dict:
    from mjx_push import results  # noqa: PLC0415 - imports JAX: kept out of the spawned workers (module comment)

    return results.summarize(
        {"status": np.asarray(status), "y_targ_mm": np.asarray(y_targ), "moves": np.asarray(moves)}
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default=None)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--budget-s", type=float, default=None, help="skips the MJX side if too little is left")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--n", type=int, default=None, help="trials (default: 8 per worker)")
    ap.add_argument("--max-moves", type=int, default=300)
    ap.add_argument("--workers", type=int, default=os.cpu_count())
    ap.add_argument("--no-mjx", action="store_true", help="C MuJoCo only")
    ap.add_argument(
        "--perception",
        choices=("oracle", "cnn"),
        default="oracle",
        help="cnn: the shipped tactile CNN in both loops (C side: one CPU core a worker)",
    )
    ap.add_argument("--cnn-checkpoint", default=None, help="checkpoint folder for --perception cnn (default: shipped)")
    ap.add_argument(
        "--cone",
        choices=("pyramidal", "elliptic"),
        default=None,
        help="friction cone of the scene, both sides (default: Physics()'s; see tip_creep.py)",
    )
    a = ap.parse_args(argv)
    if a.cnn_checkpoint is not None and not os.path.isfile(os.path.join(a.cnn_checkpoint, "config.json")):
        ap.error(f"--cnn-checkpoint {a.cnn_checkpoint}: not a checkpoint folder (no config.json in it)")
    if a.cnn_checkpoint is not None and a.perception != "cnn":
        ap.error("--cnn-checkpoint needs --perception cnn")
    if a.quick:
        a.n, a.max_moves, a.workers = 2, 3, min(2, a.workers)
    n = a.n or 8 * a.workers

    # JAX and the engine load here, not at the top: the spawned workers re-import this file (module comment).
    import _common as C  # noqa: PLC0415 - see the comment above
    import jax  # noqa: PLC0415 - see the comment above

    from mjx_push import engine, frames, trial  # noqa: PLC0415 - see the comment above
    from mjx_push.physics import Physics  # noqa: PLC0415 - see the comment above

    budget = C.Budget(a.budget_s)
    info = C.device_info()
    C.print_device(info)
    cfg = C.trial_cfg(a.max_moves)
    t = time.perf_counter()
    scene = C.blue_scene(Physics(cone=a.cone) if a.cone else None)
    params = C.draw(scene, n, a.seed)
    noise = C.oracle_noise(params, a.max_moves)
    params_np = jax.tree.map(np.asarray, params)
    jobs = [(C.trial_job(params_np, i), noise[i]) for i in range(n)]
    setup_s = time.perf_counter() - t
    print(
        f"setup {setup_s:.1f} s: {n} Experiment 1 trials, max {a.max_moves} moves, "
        f"{C.steps_per_move(cfg)} physics steps a move",
        flush=True,
    )
    out = {
        "benchmark": "c_mujoco_baseline",
        "perception": a.perception,
        "info": info,
        "n": n,
        "max_moves": a.max_moves,
        "steps_per_move": C.steps_per_move(cfg),
        "setup_s": setup_s,
        "scene": C.scene_info(scene),
    }

    # --- C MuJoCo + NumPy on every core ---
    static = dataclasses.asdict(scene.static)
    cfg_d = dataclasses.asdict(cfg)
    prisms = np_push.prism_arrays(scene.prisms)
    T_BW = np.asarray(frames.work_frame_matrix(), np.float64)
    for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[k] = "1"  # one core a worker process
    ctx = mp.get_context("spawn")
    cnn = a.perception == "cnn"
    t = time.perf_counter()
    initargs = (scene.mj_model, static, cfg_d, T_BW, prisms, cnn, a.cnn_checkpoint, ctx.Barrier(a.workers))
    with ctx.Pool(a.workers, initializer=np_push.worker_init, initargs=initargs) as pool:
        # one warm-up a worker (the barrier makes it reach every worker): the CNN's jit happens here, untimed
        # (a timeout, not a hang, if a worker dies: a pool waits forever for a dead worker's task)
        warm_s = pool.map_async(np_push.worker_warm, [jobs[0]] * a.workers, chunksize=1).get(timeout=600)
        start_s = time.perf_counter() - t
        t = time.perf_counter()
        c_res = []
        for r in pool.imap(_timed_run, jobs, chunksize=1):
            c_res.append(r)
        c_wall = time.perf_counter() - t
    status = [r["status"] for r in c_res]
    moves = np.array([r["moves"] for r in c_res])
    steps = int(sum(r["physics_steps"] for r in c_res))
    core_s = float(sum(r["seconds"] for r in c_res))
    phys_s = float(sum(r["physics_s"] for r in c_res))
    out["c_mujoco"] = {
        "workers": a.workers,
        "pool_start_s": start_s,
        "wall_s": c_wall,
        "trials_per_s": n / c_wall,
        "moves_per_s": float(moves.sum()) / c_wall,
        "steps_per_s": steps / c_wall,
        "core_s_per_trial": core_s / n,
        "us_per_step_one_core": 1e6 * core_s / steps,
        "us_per_step_physics_only": 1e6 * phys_s / steps,
        "physics_fraction_of_core_time": phys_s / core_s,
        "warm_up_s_max": float(max(warm_s)),
        "summary": summarize(status, [r["y_targ_mm"] for r in c_res], moves),
    }
    cs = out["c_mujoco"]
    print(
        f"C MuJoCo, {a.workers} processes: {n} trials in {c_wall:.2f} s = {cs['trials_per_s']:.3g} trials/s, "
        f"{cs['steps_per_s']:.4g} steps/s ({cs['us_per_step_one_core']:.1f} us a step on one core, "
        f"{cs['us_per_step_physics_only']:.1f} us of it in mj_step and mocap updates); "
        f"pool start {start_s:.1f} s",
        flush=True,
    )
    print(f"  C MuJoCo: {_fmt(cs['summary'])}", flush=True)
    if cnn:
        perc_s = float(sum(r["perceive_s"] for r in c_res))
        cs["perceive_ms_per_frame"] = 1e3 * perc_s / float(moves.sum())
        cs["perceive_fraction_of_core_time"] = perc_s / core_s
        print(
            f"CNN on one core a worker: {cs['perceive_ms_per_frame']:.1f} ms a frame (render + preprocess + CNN), "
            f"{100 * cs['perceive_fraction_of_core_time']:.1f} % of the core time; jit {cs['warm_up_s_max']:.1f} s",
            flush=True,
        )
    C.write_json(a.out, out)

    # --- the same trials in MJX ---
    if not a.no_mjx:
        est = 60.0 if info["backend"] != "cpu" else 0.0
        if budget.allows(est):
            # one batch of the n trials (the CNN: chunks within the engine's memory cap for the device)
            options = C.batch_options(None if cnn else n, a.perception, keep_records=False)
            program = engine.prepare(scene, cfg, params, options, ahead=True)
            compile_s = program.compile_s
            t = time.perf_counter()
            res = program.run(params).results
            run_s = time.perf_counter() - t
            out["mjx"] = {
                "batch": n,
                "chunk": program.layout.width,
                "program": program.source,
                "compile_s": compile_s,
                "run_s": run_s,
                "trials_per_s": n / run_s,
                "steps_per_s": n * C.steps_per_trial(cfg) / run_s,
                "summary": summarize(res["status"], res["y_targ_mm"], res["moves"]),
            }
            same = np.asarray(res["status"]) == np.asarray(status)
            both = (np.asarray(res["status"]) == trial.REACHED) & (np.asarray(status) == trial.REACHED)
            c_obj = np.array([r["T_object_w"][:3, 3] for r in c_res])
            c_y = np.array([r["y_targ_mm"] for r in c_res])
            obj_diff = np.linalg.norm(np.asarray(res["T_object_w"])[:, :3, 3] - c_obj, axis=-1)
            out["agreement"] = {
                "same_status_fraction": float(same.mean()),
                "reached_both": int(both.sum()),
                "mean_abs_y_targ_diff_mm_reached_both": float(
                    np.mean(np.abs(np.asarray(res["y_targ_mm"])[both] - c_y[both]))
                )
                if both.any()
                else None,
                "mean_final_object_pos_diff_mm": float(np.mean(obj_diff)),
            }
            m = out["mjx"]
            print(
                f"MJX ({info['device']}), batch {n}: compile {C.fmt_s(compile_s)}, run {run_s:.2f} s "
                f"= {m['trials_per_s']:.3g} trials/s at this batch",
                flush=True,
            )
            print(f"  MJX:      {_fmt(m['summary'])}", flush=True)
            print(f"  agreement: {out['agreement']}", flush=True)
        else:
            out["mjx"] = {"skipped": f"budget ({budget.left():.0f} s left)"}
            print("MJX side skipped (budget)", flush=True)
    out["wall_s"] = budget.elapsed()
    C.write_json(a.out, out)
    return 0


def _timed_run(job):
    t = time.perf_counter()
    r = np_push.worker_run(job)
    r["seconds"] = time.perf_counter() - t
    return r


def _fmt(s) -> str:
    m, sd = s["y_targ_mean_mm"], s["y_targ_sd_mm"]
    acc = f"{m:.2f} +- {sd:.2f} mm" if m is not None else "n/a"
    bad = {k: v for k, v in s["status_counts"].items() if v and k != "reached"}
    return f"y_targ {acc} over {s['reached']}/{s['trials']} reached ({100 * s['success_rate']:.1f} %), {bad}"


if __name__ == "__main__":
    sys.exit(main())
