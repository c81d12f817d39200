"""The paper's experiments under several gain variants: how the controller's gains move the result.

    python benchmarks/gain_sweep.py --out DIR --variant paper: --variant alpha_half:kp.3=0.45,ki.3=0.05 \
        [--experiment exp2] [--objects circle hexagon] [--surfaces planar] [--trials 2] [--max-moves 300]

Each ``--variant NAME:field=value,...`` overrides fields of ``Gains.paper()`` (``field.i`` sets element
``i`` of a 6-vector, e.g. ``kp.3`` is the alpha servo's proportional gain; empty after the colon: the
paper's gains). A variant with ``near.field=value`` or ``blend_radius`` / ``blend_width`` (mm) keys is a
gain schedule (``mjx_push.tuning.schedule.ScheduledGains``): the plain keys set the ``far`` gains (and
``near`` too), the ``near.`` keys only ``near``, blended by a sigmoid in the distance to the target, e.g.
``nozone:approach_radius=0,near.align_kp=0.05,blend_radius=40,blend_width=10`` replaces the approach
zone with an alignment that fades near the target (default blend 60 mm, width 10 mm).
Gains are inputs of the compiled trial, so every variant reuses one program per object (two with schedules).
All variants run the same trials with the same seed and randomisation. Prints, per variant, object and
surface, the reached count, mean +- sd y_targ over reached trials, status counts and the fraction of moves
where the contact angle alpha changed sign (the report's zig-zag) and the wall time (an object's first
variant includes its compile); writes DIR/gain_sweep.json.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import _common
import numpy as np

from mjx_push import control, experiments, report, results, runner
from mjx_push.scenario import Physics, Randomization
from mjx_push.scenes import objects as scene_objects


def _set(d: dict, name: str, key: str, value: str) -> None:
    """``d[field]`` (or element ``i`` of a 6-vector for ``field.i``) = float(value), with errors naming the key."""
    field, _, index = key.partition(".")
    if field not in d:
        raise SystemExit(f"--variant {name}: unknown gain field {field!r}; allowed: {sorted(d)} "
                         "(and near.<field>, blend_radius, blend_width)")
    try:
        v = float(value)
    except ValueError:
        raise SystemExit(f"--variant {name}: {key}={value!r} is not a number") from None
    if isinstance(d[field], list):
        if not index.isdigit() or not 0 <= int(index) < len(d[field]):
            raise SystemExit(f"--variant {name}: {field} is a {len(d[field])}-vector: write {field}.i=value, "
                             f"i in 0..{len(d[field]) - 1}")
        d[field][int(index)] = v
    elif index:
        raise SystemExit(f"--variant {name}: {field} is a scalar, got an index in {key!r}")
    else:
        d[field] = v


def parse_variant(text: str):
    """``name:field=value,field.i=value,...`` -> (name, ``Gains.paper()`` with those values replaced).

    With ``near.`` or ``blend_`` keys the second item is a ``ScheduledGains`` instead (module docstring).
    """
    name, _, body = text.partition(":")
    if not name:
        raise SystemExit(f"--variant {text!r}: expected NAME:field=value,...")
    far = control.Gains.paper().to_dict()
    near_items, blend, scheduled = [], {"blend_radius": 60.0, "blend_width": 10.0}, False
    for item in filter(None, body.split(",")):
        key, _, value = item.partition("=")
        if key.startswith("near."):
            near_items.append((key[len("near."):], value))
            scheduled = True
        elif key in blend:
            try:
                blend[key] = float(value)
            except ValueError:
                raise SystemExit(f"--variant {name}: {key}={value!r} is not a number") from None
            scheduled = True
        else:
            _set(far, name, key, value)
    if not scheduled:
        return name, control.Gains.from_dict(far)
    from mjx_push.tuning import schedule

    near = {k: (list(v) if isinstance(v, list) else v) for k, v in far.items()}
    for key, value in near_items:
        _set(near, name, key, value)
    try:
        return name, schedule.ScheduledGains.from_dict({"near": near, "far": far, "blend_radius_mm": blend["blend_radius"],
                                                        "blend_width_mm": blend["blend_width"]})
    except ValueError as e:
        raise SystemExit(f"--variant {name}: {e}") from None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--variant", action="append", required=True, help="NAME:field=value,... (Gains fields)")
    ap.add_argument("--experiment", default="exp2", choices=["exp1", "exp2", "exp3"])
    ap.add_argument("--objects", nargs="+", default=None, help="restrict to these objects")
    ap.add_argument("--surfaces", nargs="+", default=None, choices=experiments.SURFACES,
                    help="Experiment 2's surfaces (default all)")
    ap.add_argument("--trials", type=int, default=2, help="trials per cell")
    ap.add_argument("--max-moves", type=int, default=300)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    variants = [parse_variant(v) for v in args.variant]
    if args.surfaces is not None and args.experiment != "exp2":
        raise SystemExit("--surfaces: only Experiment 2 has several surfaces")
    batches = (experiments.exp2(args.trials, surfaces=tuple(args.surfaces)) if args.surfaces
               else getattr(experiments, args.experiment)(args.trials))
    if args.objects is not None:
        unknown = sorted(set(args.objects) - {b.object for b in batches})
        if unknown:
            raise SystemExit(f"--objects: {unknown} not in {args.experiment}; its objects: "
                             f"{sorted({b.object for b in batches})}")
        batches = [b for b in batches if b.object in args.objects]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    info = _common.device_info()
    _common.print_device(info)
    cfg = _common.trial_cfg(args.max_moves)
    rows = []
    for b in batches:
        scene = runner.build_scene(scene_objects.BUILTIN_OBJECTS[b.object], Physics())
        surfaces = np.array([c.get("surface", "planar") for c in b.cells])
        # placements and physics draws do not depend on the gains: drawn once, shared by every variant
        base = runner.draw_params(scene, b.specs, control.Gains.paper(), Randomization(), args.seed)
        scheduled_fn = None
        for name, gains in variants:
            t0 = time.perf_counter()
            params = base.replace(gains=runner.batch_gains(gains, len(b.specs)))
            fn = None
            if not isinstance(gains, control.Gains):  # a schedule: the controller hook, compiled once per object
                from mjx_push import trial
                from mjx_push.tuning import schedule

                scheduled_fn = scheduled_fn or trial.make_batch_fn(scene.static, cfg, step_fn=schedule.scheduled_step)
                fn = scheduled_fn
            res, rec = runner.run_params(scene, params, cfg, progress=False, batch_fn=fn)
            wall = time.perf_counter() - t0
            for surface in dict.fromkeys(surfaces):
                m = surfaces == surface
                part = {k: np.asarray(v)[m] for k, v in res.items()}
                s = runner.summarize(part)
                diag = report.trial_diagnostics(part, {k: np.asarray(v)[m] for k, v in rec.items()})
                zz = float(np.nanmean(diag["alpha_flip_frac"]))
                rows.append({"variant": name, "gains": gains.to_dict(), "object": b.object, "surface": str(surface),
                             **s, "zigzag_frac": zz, "wall_s": round(wall, 1)})
                mean, sd = s["y_targ_mean_mm"], s["y_targ_sd_mm"]
                acc = f"{mean:6.2f} +- {sd:5.2f}" if mean is not None else "   n/a        "
                bad = {k: v for k, v in s["status_counts"].items() if v and k != "reached"}
                print(f"{name:12s} {b.object:15s} {surface:8s} reached {s['reached']:3d}/{s['trials']:<3d} "
                      f"y_targ {acc} mm  zig-zag {zz * 100:4.1f} %  {bad}  ({wall:.0f} s)", flush=True)
            results.write_json(out / "gain_sweep.json", {**info, "experiment": args.experiment,
                                                         "trials_per_cell": args.trials, "max_moves": args.max_moves,
                                                         "seed": args.seed, "rows": rows})
    return 0


if __name__ == "__main__":
    sys.exit(main())
