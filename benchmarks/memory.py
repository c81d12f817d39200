"""Memory per closed-loop trial and the largest batch that fits on the card.

    python benchmarks/memory.py --sizes 4096 16384 --analysis-moves 5 --max-moves 300 --bisect --out memory.json
    python benchmarks/memory.py --quick --out /tmp/memory.json                 # CPU smoke run (no bisection)

1. *Compiled memory analysis* of the engine's batch program
   (``engine.prepare``, oracle perception, one batch) at each ``--sizes`` batch for
   ``--analysis-moves`` moves (the same programs ``closed_loop.py`` compiles,
   so with the persistent cache they are not compiled again): argument,
   output and temporary bytes; a straight-line fit over the sizes gives bytes
   per trial and fixed bytes. The per-move records (``trial.MoveRecord``, an
   output) are the only part that grows with the number of moves, so bytes
   per trial for a ``--max-moves`` trial add ``(max_moves - analysis_moves)``
   records; with the device's ``bytes_limit`` this predicts the largest batch
   for both lengths.
2. *Bisection on the card* (``--bisect``, not on CPU): real runs through the
   engine of a probe program (the same trial with 1 physics step per phase and
   ``--probe-moves`` moves, so a probe of millions of trials runs in seconds;
   its memory is the trial's, less the records of the moves it leaves out)
   find the largest batch that runs, starting from 0.9 x the prediction (after an out-of-memory with nothing run
   yet it steps down 4x a probe, then bisects), within
   ``--max-probes`` probes and the budget; each probe reports the device's
   peak bytes in use. The memory model is checked by how close the measured
   limit comes to its prediction for the probe program.
"""

from __future__ import annotations

import argparse
import gc
import math
import sys
import time

import _common as C
import jax
import jax.numpy as jnp

from mjx_push import engine, trial
from mjx_push.engine import sharding


def analysis(compiled) -> dict:
    try:
        m = compiled.memory_analysis()
    except Exception:  # noqa: BLE001
        m = None
    if m is None:
        return {}
    keys = ("argument_size_in_bytes", "output_size_in_bytes", "temp_size_in_bytes", "alias_size_in_bytes")
    arg, out, tmp, alias = (int(getattr(m, k, 0) or 0) for k in keys)
    return {
        "argument_bytes": arg,
        "output_bytes": out,
        "temp_bytes": tmp,
        "alias_bytes": alias,
        "total_bytes": arg + out + tmp - alias,
    }


def mem_stats() -> dict:
    try:
        s = jax.local_devices()[0].memory_stats() or {}
    except Exception:  # noqa: BLE001
        s = {}
    keep = ("bytes_in_use", "peak_bytes_in_use", "bytes_limit", "largest_free_block_bytes")
    return {k: int(v) for k, v in s.items() if k in keep}


def record_bytes_per_move(dtype=jnp.float32) -> int:
    """Bytes of one trial's ``MoveRecord`` for one move."""
    rec = jax.eval_shape(lambda: trial.MoveRecord.zeros((1,), dtype))
    return int(sum(math.prod(x.shape) * x.dtype.itemsize for x in jax.tree.leaves(rec)))


def prepared(scene, cfg, base, B: int) -> engine.Program:
    """The engine's program of one batch of ``B`` trials (``base`` tiled), compiled now."""
    return engine.prepare(scene, cfg, sharding.tile(base, B), C.batch_options(B), ahead=True)


def fit(rows):
    """``(bytes per trial, fixed bytes)`` through the analysed sizes."""
    pts = sorted((r["batch"], r["total_bytes"]) for r in rows if r.get("total_bytes"))
    if not pts:
        return None, None
    if len(pts) == 1:
        return pts[0][1] / pts[0][0], 0.0
    (b0, t0), (b1, t1) = pts[0], pts[-1]
    per = (t1 - t0) / (b1 - b0)
    return per, t0 - per * b0


def probe_cfg(moves: int) -> trial.TrialConfig:
    return trial.TrialConfig(
        max_moves=moves, move_substeps=1, tap_substeps=1, settle_substeps=1, back_substeps=1, initial_settle_substeps=1
    )


def main(argv=None) -> int:
    ap = C.base_args(argparse.ArgumentParser(description=__doc__.split("\n\n")[0]))
    ap.add_argument("--sizes", type=int, nargs="+", default=[4096, 16384])
    ap.add_argument(
        "--analysis-moves", type=int, default=5, help="moves of the analysed programs (closed_loop.py's --max-moves)"
    )
    ap.add_argument("--max-moves", type=int, default=300, help="trial length the per-trial bytes are given for")
    ap.add_argument("--bisect", action="store_true", help="find the largest batch by real runs on the device")
    ap.add_argument("--probe-moves", type=int, default=1)
    ap.add_argument("--max-probes", type=int, default=4)
    ap.add_argument(
        "--probe-sizes",
        type=int,
        nargs="+",
        default=None,
        metavar="B",
        help="batches to probe first, in order (default 0.9x and 1.1x the prediction), e.g. what an "
        "earlier run left between its largest run and smallest failure",
    )
    ap.add_argument(
        "--probe-fractions",
        type=float,
        nargs="+",
        default=None,
        metavar="F",
        help="the same as fractions of the predicted largest probe batch (after --probe-sizes)",
    )
    ap.add_argument("--distinct", type=int, default=21)
    a = ap.parse_args(argv)
    if a.quick:
        a.sizes, a.analysis_moves, a.bisect, a.distinct = [2], 2, False, 2
    budget = C.Budget(a.budget_s)
    info = C.device_info()
    C.print_device(info)
    if a.bisect and info["backend"] == "cpu":
        print("--bisect: not on the CPU (host memory is shared); skipped", flush=True)
        a.bisect = False
    scene = C.blue_scene()
    base = jax.device_put(C.draw(scene, min(a.distinct, max(a.sizes)), a.seed))
    cfg = C.trial_cfg(a.analysis_moves)
    rec_move = record_bytes_per_move()
    stats0 = mem_stats()
    out = {
        "benchmark": "memory",
        "info": info,
        "analysis_moves": a.analysis_moves,
        "max_moves": a.max_moves,
        "record_bytes_per_trial_move": rec_move,
        "scene": C.scene_info(scene),
        "bytes_limit": stats0.get("bytes_limit"),
        "bytes_in_use_at_start": stats0.get("bytes_in_use"),
        "analysis": [],
        "skipped": [],
    }
    print(f"records: {rec_move} bytes a trial a move; device limit {stats0.get('bytes_limit')} bytes", flush=True)
    for B in a.sizes:
        if not budget.allows(0 if not out["analysis"] else out["analysis"][-1]["compile_s"] * 1.2):
            out["skipped"].append({"batch": B, "reason": "budget"})
            continue
        program = prepared(scene, cfg, base, B)
        compile_s = program.compile_s or 0.0
        row = {
            "batch": B,
            "moves": a.analysis_moves,
            "program": program.source,
            "compile_s": compile_s,
            **analysis(program.compiled),
        }
        out["analysis"].append(row)
        if row.get("total_bytes"):
            print(
                f"batch {B:7d}: args {row['argument_bytes'] / B:8.0f}  out {row['output_bytes'] / B:8.0f}  "
                f"temp {row['temp_bytes'] / B:8.0f}  total {row['total_bytes'] / B:8.0f} bytes a trial "
                f"(compile {compile_s:.1f} s)",
                flush=True,
            )
        del program
        C.write_json(a.out, out)
    per, fixed = fit(out["analysis"])
    limit = stats0.get("bytes_limit")
    avail = (limit - stats0.get("bytes_in_use", 0)) if limit else None
    if per:
        full = per + (a.max_moves - a.analysis_moves) * rec_move
        model = {"bytes_per_trial": {a.analysis_moves: per, a.max_moves: full}, "fixed_bytes": fixed}
        if avail:
            model["predicted_max_batch"] = {
                m: int((avail - max(fixed, 0.0)) // b) for m, b in model["bytes_per_trial"].items()
            }
        out["model"] = model
        print(
            f"per trial: {per / 1024:.1f} KiB at {a.analysis_moves} moves, "
            f"{model['bytes_per_trial'][a.max_moves] / 1024:.1f} KiB at {a.max_moves} moves; "
            f"fixed {fixed / 2**20:.1f} MiB; "
            f"predicted largest batch {model.get('predicted_max_batch')}",
            flush=True,
        )
    C.write_json(a.out, out)

    if a.bisect and per and avail:
        pcfg = probe_cfg(a.probe_moves)
        per_probe = per - (a.analysis_moves - a.probe_moves) * rec_move
        pred = int((avail - max(fixed, 0.0)) // per_probe)
        bis = {"probe_moves": a.probe_moves, "predicted_max_batch": pred, "probes": []}
        out["bisection"] = bis
        lo, hi = 0, None
        cands = list(a.probe_sizes or []) + [int(pred * f) for f in a.probe_fractions or []]
        cands = cands or [int(pred * 0.9), int(pred * 1.1)]
        est = max((r["compile_s"] for r in out["analysis"]), default=0.0) * 1.2  # a probe compiles a trial
        while len(bis["probes"]) < a.max_probes:
            if cands:
                B = cands.pop(0)
                if hi is not None and B >= hi or B <= lo:
                    continue
            elif hi is None:
                B = lo * 2
            elif lo == 0:
                B = max(1, hi // 4)  # nothing has run yet: step down fast (a probe costs a compile), then bisect
            else:
                if hi - lo <= max(1, lo // 50):
                    break
                B = (lo + hi) // 2
            if not budget.allows(est):
                out["skipped"].append({"probe": B, "reason": f"budget ({budget.left():.0f} s left)"})
                break
            t = time.perf_counter()
            probe = {"batch": B}
            program = None
            try:
                p = sharding.tile(base, B)
                program = engine.prepare(scene, pcfg, p, C.batch_options(B, keep_records=False), ahead=True)
                probe["compile_s"] = program.compile_s
                probe.update({k: v for k, v in analysis(program.compiled).items() if k == "total_bytes"})
                t_run = time.perf_counter()
                program.run(p)
                probe["run_s"] = time.perf_counter() - t_run
                probe["fits"] = True
                lo = max(lo, B)
            except Exception as e:  # noqa: BLE001
                if not C.is_oom(e):
                    raise
                probe["fits"] = False
                probe["error"] = str(e)[:200]
                hi = B if hi is None else min(hi, B)
            finally:
                p = program = None
                gc.collect()
            probe["peak_bytes"] = mem_stats().get("peak_bytes_in_use")
            probe["wall_s"] = time.perf_counter() - t
            est = probe["wall_s"] * 1.5
            bis["probes"].append(probe)
            print(
                f"probe batch {B:9d}: {'ran' if probe['fits'] else 'OUT OF MEMORY'} "
                f"(compile {probe.get('compile_s') or 0:.1f} s, run {probe.get('run_s', 0):.2f} s, "
                f"peak {probe['peak_bytes']})",
                flush=True,
            )
            C.write_json(a.out, out)
        bis["largest_ran"] = lo or None
        bis["smallest_failed"] = hi
        if lo:
            bis["measured_over_predicted"] = lo / pred
            # The same model scaled by the measured limit, for the full-length trial.
            bis["implied_max_batch_full_trial"] = int(lo * per_probe / out["model"]["bytes_per_trial"][a.max_moves])
        print(f"largest batch that ran: {lo} (failed: {hi}); predicted {pred}", flush=True)
    out["wall_s"] = budget.elapsed()
    C.write_json(a.out, out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
