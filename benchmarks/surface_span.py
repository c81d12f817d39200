"""How the curved-surface result depends on the bent sheet's length: Experiment 2 over several ``half_span_mm``.

The paper gives the curved surfaces' 45 mm rise but not the length of the foam sheet bent over the former;
``scenes.surfaces.DEFAULT_HALF_SPAN_MM`` (300 mm: a 600 mm arc centred on the work area) is an assumption.
A longer sheet has a larger radius, so the slope at the target (z = 400 mm, 200 mm from the centre) is
smaller. This script runs Experiment 2's trials (corner placement, the three starts, ``Gains.paper()``,
oracle, the default randomisation) on each ``--spans`` value, one batch per object, and prints the mean
y_targ per span (pooled over the objects, and by start). The trials differ only in the surface.

    python benchmarks/surface_span.py --surfaces convex concave --spans 300 450 600 --trials 2 --out DIR
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import _common as C
import numpy as np

from mjx_push import experiments, randomize, trial
from mjx_push.placement import Placement
from mjx_push.scenes import catalog, surfaces


def _mean(values):
    return float(np.mean(values)) if values else None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--objects", nargs="+", default=list(catalog.PRISM_OBJECTS), choices=catalog.PRISM_OBJECTS)
    ap.add_argument("--surfaces", nargs="+", default=["convex", "concave"], choices=["convex", "concave"])
    ap.add_argument(
        "--spans",
        nargs="+",
        type=float,
        default=[300.0, 450.0, 600.0],
        help="half_span_mm values (must exceed the 45 mm rise)",
    )
    ap.add_argument("--trials", type=int, default=2, help="trials per object, surface, span and start")
    ap.add_argument("--max-moves", type=int, default=300)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    if args.trials < 1:
        ap.error(f"--trials: must be >= 1, got {args.trials}")
    try:
        specs_of = {(k, L): surfaces.SurfaceSpec(kind=k, half_span_mm=L) for k in args.surfaces for L in args.spans}
    except ValueError as e:
        ap.error(f"--spans: {e}")
    info = C.device_info()
    C.print_device(info)
    cfg = trial.TrialConfig(max_moves=args.max_moves)
    rows = []
    for name in args.objects:
        specs, labels = [], []
        for (kind, L), surf in specs_of.items():
            for start in experiments.STARTS_W:
                for _ in range(args.trials):
                    specs.append(
                        randomize.TrialSpec(
                            surf, experiments.STARTS_W[start], experiments.TARGET_W, Placement("corner")
                        )
                    )
                    labels.append((kind, L, start))
        res, _, timing = C.run_timed(
            catalog.get_object(name), specs, experiments.gains_for("exp2"), cfg, seed=args.seed
        )
        print(
            f"{name}: {len(specs)} trials, compile {C.fmt_s(timing['compile_s'])}, run {timing['run_s']} s", flush=True
        )
        for i, (kind, L, start) in enumerate(labels):
            rows.append(
                {
                    "object": name,
                    "surface": kind,
                    "half_span_mm": L,
                    "start": start,
                    "status": trial.STATUS_NAMES[int(res["status"][i])],
                    "y_targ_mm": float(res["y_targ_mm"][i]),
                    "moves": int(res["moves"][i]),
                }
            )

    summary = []
    for (kind, L), surf in specs_of.items():
        sel = [r for r in rows if r["surface"] == kind and r["half_span_mm"] == L]
        ok = [r["y_targ_mm"] for r in sel if r["status"] == "reached"]
        by_start = {
            s: _mean([r["y_targ_mm"] for r in sel if r["start"] == s and r["status"] == "reached"])
            for s in experiments.STARTS_W
        }
        row = {
            "surface": kind,
            "half_span_mm": L,
            "radius_mm": surf.radius_mm,
            "slope_at_target_deg": experiments.slope_at_target_deg(surf),
            "reached": len(ok),
            "trials": len(sel),
            "y_targ_mean_mm": _mean(ok),
            "y_targ_sd_mm": float(np.std(ok, ddof=1)) if len(ok) > 1 else None,
            "by_start": by_start,
        }
        summary.append(row)
        mean = "n/a" if row["y_targ_mean_mm"] is None else f"{row['y_targ_mean_mm']:.2f}"
        starts = ", ".join(f"{s} {'n/a' if v is None else f'{v:.2f}'}" for s, v in by_start.items())
        print(
            f"{kind:8s} half span {L:5.0f} mm (radius {surf.radius_mm:5.0f} mm, slope at the target "
            f"{row['slope_at_target_deg']:4.1f} deg): reached {len(ok)}/{len(sel)}, y_targ {mean} mm ({starts})"
        )
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    C.write_json(
        out / "surface_span.json",
        {**info, "argv": sys.argv[1:] if argv is None else list(argv), "summary": summary, "trials": rows},
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
