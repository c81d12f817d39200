"""Run the paper's experiments through the engine (one program per object) and print per-cell tables.

    python benchmarks/paper_experiments.py --out DIR [--experiments exp1 exp2 exp3] [--trials 10] [--max-moves 300]

Writes DIR/<experiment>_<object>.npz and DIR/summary.json; prints the device,
each batch's set-up and compile+run time, and mean +- sd y_targ, success rate
and status counts per cell.
"""

from __future__ import annotations

import argparse
import collections
import sys
import time
from pathlib import Path

import _common as C
import jax
import numpy as np

from mjx_push import control, experiments, results
from mjx_push.physics import Physics
from mjx_push.scenario import Randomization
from mjx_push.scenes import catalog


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", required=True)
    ap.add_argument("--experiments", nargs="+", default=["exp1", "exp2", "exp3"])
    ap.add_argument("--trials", type=int, default=10)
    ap.add_argument("--max-moves", type=int, default=300)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--npz", nargs="*", default=["exp1"], help="experiments whose per-move records are saved")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    print(f"device: {jax.devices()[0].device_kind} ({jax.default_backend()}), jax {jax.__version__}", flush=True)
    batches = []
    for e in args.experiments:
        batches += getattr(experiments, e)(args.trials)
    cfg = C.trial_cfg(args.max_moves)
    summary = []
    t_all = time.perf_counter()
    for b in batches:
        res, rec, times = C.run_timed(
            catalog.BUILTIN_OBJECTS[b.object],
            b.specs,
            control.Gains.paper(),
            cfg,
            Physics(),
            Randomization(),
            args.seed,
        )
        if b.experiment in args.npz:
            results.write_npz(
                out / f"{b.experiment}_{b.object}.npz",
                **{f"result_{k}": v for k, v in res.items()},
                **{f"move_{k}": v for k, v in rec.items()},
            )
        groups = collections.defaultdict(list)
        for i, c in enumerate(b.cells):
            key = tuple(sorted((k, v) for k, v in c.items() if k != "yaw_deg"))
            groups[key].append(i)
        for key, idx in groups.items():
            sub = {k: np.asarray(v)[idx] for k, v in res.items()}
            s = results.summarize(sub)
            summary.append({"experiment": b.experiment, "object": b.object, **dict(key), **s})
            m, sd = s["y_targ_mean_mm"], s["y_targ_sd_mm"]
            acc = f"{m:6.2f} +- {sd:5.2f}" if m is not None else "   n/a        "
            bad = {k: v for k, v in s["status_counts"].items() if v and k != "reached"}
            print(
                f"{b.experiment} {b.object:16s} {str(dict(key)):48s} y_targ {acc} mm  "
                f"success {s['success_rate'] * 100:5.1f}%  {bad}",
                flush=True,
            )
        print(
            f"  batch {b.experiment}/{b.object}: {len(b.specs)} trials, setup {times['setup_s']} s, "
            f"compile {C.fmt_s(times['compile_s'])}, run {times['run_s']} s",
            flush=True,
        )
        results.write_json(
            out / "summary.json",
            {
                "device": jax.devices()[0].device_kind,
                "max_moves": args.max_moves,
                "cells": summary,
                "wall_s": round(time.perf_counter() - t_all, 1),
            },
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
