"""Real push trials per second: the engine's fixed batch (every trial plays max_moves) against its refilling pool.

    python benchmarks/pool_throughput.py --n 64 --width 16 --max-moves 300 --out pool.json
    python benchmarks/pool_throughput.py --quick --out /tmp/pool.json        # CPU smoke run

The same Experiment 1 trials (blue square, planar foam, start 1, randomised,
``--seed``) run twice through the engine at the same parallel width W
(``--width``): in its ``batch`` layout (chunks of W trials, each chunk
playing all ``max_moves`` moves) and in its ``pool`` layout
(``mjx_push.engine.pool``: W slots, the next trial started in a slot as soon
as its trial ends). Compile and run times are
reported apart, with trials/s of real trials, the slot utilisation (moves that
advanced a running trial / slot-moves played) and both sides' y_targ and
status counts (the same trials; contact physics is chaotic in the last float
bits, so single trials can differ, the statistics should not).

``--batch-moves K`` times the fixed batch on K moves only and scales its run
time to ``max_moves`` by physics steps (exact for the batch, whose every trial
plays every move; its accuracy is then not reported): a GPU run can then spend
its time on the pool side. ``--distinct D`` draws D trials and tiles them to
``--n`` (placing objects runs on the host, ~0.1-0.2 s a trial: 16384 distinct
trials would take longer than a device call); the statistics are then of D
trials, each played n / D times.
"""

from __future__ import annotations

import argparse
import sys
import time

import _common as C
import numpy as np

from mjx_push import engine, results
from mjx_push.engine.options import RunOptions


def run_batch(scene, params, cfg, width, moves):
    """The fixed batch (the engine's ``batch`` layout, chunks of ``width``) on ``moves`` moves; ``run_s`` scaled to
    ``cfg.max_moves`` by physics steps."""
    short = C.trial_cfg(moves)
    program = engine.prepare(scene, short, params, C.batch_options(width, keep_records=False), ahead=True)
    out = program.run(params)
    measured = out.stats["run_s"]
    scale = C.steps_per_trial(cfg) / C.steps_per_trial(short)
    return out.results, {
        "program": program.source,
        "compile_s": program.compile_s,
        "run_s": measured * scale,
        "measured_run_s": measured,
        "measured_moves": moves,
        "scaled_by": scale,
    }


def run_pool(scene, params, cfg, width, chunk_moves):
    """The refilling pool of ``width`` slots (the engine's ``pool`` layout)."""
    options = RunOptions(layout="pool", slots=width, chunk_moves=chunk_moves, keep_records=False, progress=False)
    program = engine.prepare(scene, cfg, params, options, ahead=True)
    out = program.run(params)
    return out.results, {
        "program": program.source,
        "compile_s": program.compile_s,
        "run_s": out.stats["run_s"],
        **out.stats["pool"],
    }


def side(res, timing, n, steps_per_move, full=True):
    if not full:
        return {**timing, "trials_per_s": n / timing["run_s"], "summary": None}
    trial_moves = int(np.asarray(res["moves"]).sum())
    return {
        **timing,
        "trials_per_s": n / timing["run_s"],
        "trial_moves": trial_moves,
        "trial_steps_per_s": trial_moves * steps_per_move / timing["run_s"],
        "summary": results.summarize(res),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    C.base_args(ap)
    ap.add_argument("--n", type=int, default=64, help="trials (default 64)")
    ap.add_argument("--width", type=int, default=16, help="trials side by side: batch chunk = pool slots (default 16)")
    ap.add_argument(
        "--distinct",
        type=int,
        default=256,
        help="trials drawn and tiled to --n (placement runs on the host at ~0.1-0.2 s a trial; default 256)",
    )
    ap.add_argument("--max-moves", type=int, default=300)
    ap.add_argument("--chunk-moves", type=int, default=25, help="pool iterations per jitted call (default 25)")
    ap.add_argument(
        "--batch-moves",
        type=int,
        default=None,
        help="time the fixed batch on this many moves and scale to --max-moves (default: run it in full)",
    )
    a = ap.parse_args(argv)
    budget = C.Budget(a.budget_s)
    if a.quick:
        a.n, a.width, a.max_moves = 4, 2, 12
    a.batch_moves = a.max_moves if a.batch_moves is None else min(a.batch_moves, a.max_moves)
    for name in ("n", "width", "distinct", "max_moves", "chunk_moves", "batch_moves"):
        if getattr(a, name) < 1:
            ap.error(f"--{name.replace('_', '-')}: must be >= 1, got {getattr(a, name)}")
    info = C.device_info()
    C.print_device(info)
    scene = C.blue_scene()
    t0 = time.perf_counter()
    params = C.draw(scene, a.n, a.seed, distinct=a.distinct)
    print(
        f"set-up: {min(a.n, a.distinct)} distinct trials tiled to {a.n} in {time.perf_counter() - t0:.1f} s", flush=True
    )
    cfg = C.trial_cfg(a.max_moves)
    spm = C.steps_per_move(cfg)
    out = {
        "benchmark": "pool_throughput",
        "info": info,
        "scene": C.scene_info(scene),
        "n": a.n,
        "width": a.width,
        "distinct": min(a.n, a.distinct),
        "max_moves": a.max_moves,
        "chunk_moves": a.chunk_moves,
        "seed": a.seed,
    }
    full = a.batch_moves == a.max_moves
    res_b, t_b = run_batch(scene, params, cfg, a.width, a.batch_moves)
    out["batch"] = side(res_b, t_b, a.n, spm, full)
    scaled = "" if full else f" (scaled from {t_b['measured_run_s']:.2f} s for {a.batch_moves} moves)"
    print(
        f"batch: compile {C.fmt_s(t_b['compile_s'])}, run {t_b['run_s']:.1f} s{scaled}, "
        f"{out['batch']['trials_per_s']:.3f} trials/s",
        flush=True,
    )
    C.write_json(a.out, out)
    # the pool should take at most ~0.6 of the batch's run (Experiment 1 trials end near move 125 of 300)
    if not budget.allows(1.5 * (t_b["compile_s"] or 0.0) + 0.6 * t_b["run_s"]):
        print(f"budget: {budget.left():.0f} s left, too little for the pool side; skipped", flush=True)
        out["skipped"] = ["pool"]
        C.write_json(a.out, out)
        return 0
    res_p, t_p = run_pool(scene, params, cfg, a.width, a.chunk_moves)
    out["pool"] = side(res_p, t_p, a.n, spm)
    out["speedup"] = out["pool"]["trials_per_s"] / out["batch"]["trials_per_s"]
    print(
        f"pool: compile {C.fmt_s(t_p['compile_s'])}, run {t_p['run_s']:.1f} s, "
        f"{out['pool']['trials_per_s']:.3f} trials/s, utilisation {t_p['utilisation']:.2f} "
        f"({t_p['iterations']} iterations x {a.width} slots)",
        flush=True,
    )
    for k in ("batch", "pool") if full else ("pool",):
        s = out[k]["summary"]
        ym = "n/a" if s["y_targ_mean_mm"] is None else f"{s['y_targ_mean_mm']:.2f} mm"
        print(f"  {k}: {s['reached']}/{s['trials']} reached, y_targ {ym}, {s['status_counts']}")
    print(f"pool / batch trials/s: {out['speedup']:.2f}x")
    C.write_json(a.out, out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
