"""Time the set-up of `mjx-push reproduce`: drawing (placing and randomising) the trials of one experiment, shard by
shard, in this process on the CPU. The first shard includes the placement's JIT compiles; later ones are the
steady per-trial cost that the set-up's worker processes pay.

    python benchmarks/setup_time.py [--experiment exp1] [--object blue_square] [--shards 2] [--out FILE.json]
"""

from __future__ import annotations

import argparse
import json
import sys
import time


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--experiment", default="exp1", choices=["exp1", "exp2", "exp3"])
    ap.add_argument("--object", default=None, help="the experiment's object (default: its first)")
    ap.add_argument("--shards", type=int, default=2, help="shards of 64 trials to time (default 2)")
    ap.add_argument("--out", default=None, help="also write the timings here (JSON)")
    a = ap.parse_args(argv)
    if a.shards < 1:
        ap.error(f"--shards: must be >= 1, got {a.shards}")
    t0 = time.perf_counter()
    import jax

    jax.config.update("jax_platforms", "cpu")
    from mjx_push import reproduce

    t_import = time.perf_counter() - t0
    cfg = reproduce.ReproduceConfig(out="/tmp/setup_time_unused", experiments=(a.experiment,))
    plans = [p for p in reproduce.plan_units(cfg) if a.object in (None, p.object)]
    if not plans:
        ap.error(f"--object: {a.object!r} is not in {a.experiment}")
    tasks = reproduce.setup_tasks(plans[0], cfg.seed, cfg)[: a.shards]
    rows = []
    for k, task in enumerate(tasks):
        t = time.perf_counter()
        reproduce.draw_task(task)
        dt = time.perf_counter() - t
        rows.append({"shard": k, "trials": len(task[1]), "seconds": round(dt, 3),
                     "ms_per_trial": round(1000 * dt / len(task[1]), 1)})
        print(f"shard {k}: {len(task[1])} trials in {dt:.2f} s ({rows[-1]['ms_per_trial']} ms a trial)", flush=True)
    doc = {"experiment": a.experiment, "object": plans[0].object, "import_s": round(t_import, 2), "shards": rows,
           "cpu": jax.devices("cpu")[0].device_kind}
    if a.out:
        with open(a.out, "w") as f:
            json.dump(doc, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
