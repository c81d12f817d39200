"""Closed-loop push trials/s vs batch size (oracle or CNN perception), and the fraction of the raw step ceiling.

    python benchmarks/closed_loop.py --sizes 1024 4096 16384 --max-moves 5 --perception oracle cnn \\
        --step-json step.json --out closed.json
    python benchmarks/closed_loop.py --quick --out /tmp/closed.json          # CPU smoke run

Runs the trials through the engine (``engine.prepare`` compiles a fixed batch of
``B`` trials, ``Program.run`` runs it; ``cnn``: renderer, preprocessing and the
shipped Table 2 CNN inside the batch, in chunks no wider than the engine's
memory cap for the device) on Experiment 1 trials (21 drawn, tiled
to the batch size), timing compile and run separately. An MJX trial always
plays all ``max_moves`` moves (ended trials are frozen, not skipped), so its
cost is linear in the number of physics steps; throughput is measured at a
short ``--max-moves`` and also given per full trial of ``--ref-moves`` moves
(``trials_per_s_ref``: steps/s divided by the steps of a ``ref-moves`` trial).
With ``--step-json`` (from ``step_throughput.py``) each row gets
``ceiling_fraction``: closed-loop physics steps/s over raw ``mjx.step``
steps/s at the same batch size. With several local devices the engine splits
each batch over all of them (``mjx_push.engine.sharding``; it compiles on the
first run then, so ``compile_s`` is None and ``first_run_s`` holds the
compile); choose the devices with ``CUDA_VISIBLE_DEVICES``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import _common as C
import jax
import numpy as np

from mjx_push import engine, trial
from mjx_push.engine import sharding


def memory_row(compiled) -> dict:
    try:
        m = compiled.memory_analysis()
    except Exception:  # noqa: BLE001 - not every backend reports it
        return {}
    if m is None:
        return {}
    keys = (
        "argument_size_in_bytes",
        "output_size_in_bytes",
        "temp_size_in_bytes",
        "alias_size_in_bytes",
        "generated_code_size_in_bytes",
    )
    return {k: int(getattr(m, k, 0) or 0) for k in keys}


def device_memory() -> dict:
    try:
        s = jax.local_devices()[0].memory_stats() or {}
    except Exception:  # noqa: BLE001
        s = {}
    return {k: int(s[k]) for k in ("bytes_in_use", "peak_bytes_in_use", "bytes_limit") if k in s}


def ceilings(path, moves: int) -> dict:
    """Raw steps/s by batch size from a step_throughput.py JSON whose rollouts had ``moves`` moves."""
    if not path:
        return {}
    try:
        d = json.loads(open(path).read())
    except (OSError, ValueError):
        return {}
    if d.get("moves") != moves:
        print(f"--step-json: its rollouts have {d.get('moves')} moves, not {moves}: no ceiling fraction", flush=True)
        return {}
    return {r["batch"]: r["steps_per_s"] for r in d.get("rows", []) if r.get("steps_per_s")}


def run_one(scene, cfg, perception, base, B, reps):
    """Compile and time one batch size through the engine; returns the row (raises on out-of-memory).

    The oracle runs the ``B`` trials as one batch; the CNN in chunks of at most the engine's memory cap."""
    p = sharding.tile(base, B)
    options = C.batch_options(B if perception == "oracle" else None, perception, keep_records=False)
    program = engine.prepare(scene, cfg, p, options, ahead=True)
    first_s, best_s, out = C.timed(program.run, p, reps=reps)
    status = np.asarray(out.results["status"])
    steps = C.steps_per_trial(cfg)
    return {
        "perception": perception,
        "batch": B,
        "chunk": program.layout.width,
        "devices": jax.local_device_count(),
        "max_moves": cfg.max_moves,
        "program": program.source,
        "compile_s": program.compile_s,
        "first_run_s": first_s,
        "run_s": best_s,
        "trials_per_s": B / best_s,
        "moves_per_s": B * cfg.max_moves / best_s,
        "steps_per_s": B * steps / best_s,
        "physics_steps_per_trial": steps,
        "status_counts": {n: int(np.sum(status == i)) for i, n in enumerate(trial.STATUS_NAMES)},
        "memory_analysis": memory_row(program.compiled),
        "device_memory": device_memory(),
    }


def main(argv=None) -> int:
    ap = C.base_args(argparse.ArgumentParser(description=__doc__.split("\n\n")[0]))
    ap.add_argument(
        "--sizes",
        type=int,
        nargs="+",
        default=[256, 1024, 4096, 16384],
        help="batch sizes, run in this order (important ones first when on a budget)",
    )
    ap.add_argument("--perception", nargs="+", default=["oracle"], choices=["oracle", "cnn"])
    ap.add_argument("--cnn-sizes", type=int, nargs="+", default=None, help="batch sizes for cnn (default: --sizes)")
    ap.add_argument("--max-moves", type=int, default=5)
    ap.add_argument(
        "--ref-moves", type=int, default=300, help="trial length for trials_per_s_ref (paper_experiments: 300)"
    )
    ap.add_argument("--reps", type=int, default=1, help="timed runs after the first (best is reported)")
    ap.add_argument("--distinct", type=int, default=21)
    ap.add_argument(
        "--devices",
        type=int,
        default=None,
        help="check that this many local devices run (the engine splits every batch over all of them)",
    )
    ap.add_argument("--step-json", default=None, help="step_throughput.py output, for ceiling_fraction")
    a = ap.parse_args(argv)
    if a.quick:
        a.sizes, a.max_moves, a.reps, a.distinct = [2], 2, 1, 2
        a.cnn_sizes = [2]
    budget = C.Budget(a.budget_s)
    info = C.device_info()
    C.print_device(info)
    if a.devices is not None and a.devices != jax.local_device_count():
        ap.error(
            f"--devices {a.devices}: the engine uses every local device ({jax.local_device_count()} here); "
            "choose them with CUDA_VISIBLE_DEVICES"
        )
    cfg = C.trial_cfg(a.max_moves)
    ref_cfg = C.trial_cfg(a.ref_moves)
    t = time.perf_counter()
    scene = C.blue_scene()
    biggest = max(a.sizes + (a.cnn_sizes or []))
    base = C.draw(scene, min(a.distinct, biggest), a.seed)
    setup_s = time.perf_counter() - t
    ceil = ceilings(a.step_json, a.max_moves)
    out = {
        "benchmark": "closed_loop",
        "info": info,
        "max_moves": a.max_moves,
        "ref_moves": a.ref_moves,
        "steps_per_move": C.steps_per_move(cfg),
        "setup_s": setup_s,
        "scene": C.scene_info(scene),
        "rows": [],
        "skipped": [],
    }
    print(
        f"setup {setup_s:.1f} s; {C.steps_per_trial(cfg)} physics steps a trial ({a.max_moves} moves); "
        f"a {a.ref_moves}-move trial has {C.steps_per_trial(ref_cfg)}",
        flush=True,
    )
    # Items round-robin over the perceptions, each in its --sizes order (the important ones first on a budget).
    lists = [
        [(perc, B) for B in (a.cnn_sizes if (perc == "cnn" and a.cnn_sizes) else a.sizes)] for perc in a.perception
    ]
    items = [lst[i] for i in range(max(map(len, lists))) for lst in lists if i < len(lst)]
    est = {}
    failed = set()
    for perception, B in items:
        if perception in failed:
            continue
        e = est.get(perception, max(est.values(), default=0.0))  # a new perception: guess from the others
        if not budget.allows(e):
            out["skipped"].append(
                {"perception": perception, "batch": B, "reason": f"budget ({budget.left():.0f} s left)"}
            )
            print(
                f"{perception} batch {B}: skipped (budget: {budget.left():.0f} s left, ~{e:.0f} s needed)", flush=True
            )
            continue
        t_item = time.perf_counter()
        try:
            row = run_one(scene, cfg, perception, base, B, a.reps)
        except Exception as e:  # noqa: BLE001
            oom = C.is_oom(e)
            if not oom and perception == "oracle":
                raise
            # An OOM ends this perception's sizes; so does a CNN set-up failure (e.g. no checkpoint reader).
            why = f"{type(e).__name__}: {e}"
            out["rows"].append({"perception": perception, "batch": B, "oom": oom, "error": why[:500]})
            print(f"{perception} batch {B}: {'out of memory' if oom else f'failed: {why}'}", flush=True)
            C.write_json(a.out, out)
            failed.add(perception)
            continue
        row["trials_per_s_ref"] = row["steps_per_s"] / C.steps_per_trial(ref_cfg)
        if B in ceil and row["devices"] == 1:
            row["ceiling_steps_per_s"] = ceil[B]
            row["ceiling_fraction"] = row["steps_per_s"] / ceil[B]
        out["rows"].append(row)
        frac = f"  {100 * row['ceiling_fraction']:5.1f} % of raw step" if "ceiling_fraction" in row else ""
        compiled = "on first run" if row["compile_s"] is None else f"{row['compile_s']:6.1f} s ({row['program']})"
        print(
            f"{perception} batch {B:6d} (chunks of {row['chunk']}) x{row['devices']}: compile {compiled}  "
            f"first run {row['first_run_s']:7.3f} s  run {row['run_s']:7.3f} s  "
            f"{row['moves_per_s']:10.4g} trial-moves/s  {row['steps_per_s']:10.4g} steps/s  "
            f"{row['trials_per_s_ref']:8.4g} {a.ref_moves}-move trials/s{frac}",
            flush=True,
        )
        C.write_json(a.out, out)
        est[perception] = (time.perf_counter() - t_item) + row["run_s"] * (a.reps + 1) * 3
    out["wall_s"] = budget.elapsed()
    C.write_json(a.out, out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
