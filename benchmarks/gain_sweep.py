"""The paper's experiments under several gain variants: how the controller's gains move the result.

    python benchmarks/gain_sweep.py --out DIR --variant paper: --variant alpha_half:kp.3=0.45,ki.3=0.05 \
        [--experiment exp2] [--objects circle hexagon] [--surfaces planar] [--trials 2] [--max-moves 300]

Each ``--variant NAME:field=value,...`` overrides fields of ``Gains.paper()`` (``field.i`` sets element
``i`` of a 6-vector, e.g. ``kp.3`` is the alpha servo's proportional gain; empty after the colon: the
paper's gains). A variant with ``near.field=value`` or ``blend_radius`` / ``blend_width`` (mm) keys is a
gain schedule (``mjx_push.schedule.ScheduledGains``): the plain keys set the ``far`` gains (and
``near`` too), the ``near.`` keys only ``near``, blended by a sigmoid in the distance to the target, e.g.
``nozone:approach_radius=0,near.align_kp=0.05,blend_radius=40,blend_width=10`` replaces the approach
zone with an alignment that fades near the target (default blend 60 mm, width 10 mm).
A ``scale.<leaf>=factor`` key (``tip_friction``, ``surface_friction``, ``mass_scale``) multiplies that per-trial
physics input after the randomised draw, e.g. ``--grid scale.tip_friction=0.4,0.7,1`` for the skin's friction.
Gains and these inputs are inputs of the compiled trial, so every variant reuses one program per object (two
with schedules).
``--grid field=v1,v2,...`` (repeatable, same keys as ``--variant``) adds the cross product of its values as
variants (named ``field=v,...``); with two grid fields each surface gets a heat map, DIR/gain_grid_<surface>.png,
of the mean y_targ over all objects; with one, a plot of it against the value, a line an object,
DIR/gain_line_<surface>.png; named variants alone get a table pooled over objects and DIR/gain_variants.png,
mean +- sd a variant and surface. ``--together`` runs every variant of an object in one batch (a GPU runs
a batch of a few hundred trials in about the time of one: the loop is latency-bound); its variants must be
all plain or all schedules. ``--merge A/gain_sweep.json B/gain_sweep.json ...`` simulates nothing: it joins the
rows of runs of the same grid (e.g. one process an object) into DIR/gain_sweep.json and draws their heat maps;
with ``--best SURFACE`` it also writes DIR/best_<SURFACE>.json, the gains file of the variant with the lowest mean
y_targ on that surface among those that reached every trial (the start of a held-out check).
All variants run the same trials with the same seed and randomisation. Prints, per variant, object and
surface, the reached count, mean +- sd y_targ over reached trials, status counts and the fraction of moves
where the contact angle alpha changed sign (the report's zig-zag) and the wall time (an object's first
variant includes its compile); writes DIR/gain_sweep.json.
``--half-spans MM ...`` runs every variant on the curved surfaces bent from sheets of these half-lengths
(``scenes.surfaces.SurfaceSpec.half_span_mm``; the surface is a per-trial input too, so still one program an
object): with more than one value each variant is named ``NAME@MM``, and every row records its ``half_span_mm``.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import sys
import time
from pathlib import Path

import _common
import gain_report
import numpy as np

# the report's functions, re-exported: callers and tests reach the sweep's tables and plots through this module
from gain_report import (  # noqa: F401
    grid_table,
    grid_table_1d,
    plot_grid,
    plot_line,
    plot_variants,
    variant_table,
    write_best,
)

from mjx_push import control, engine, experiments, randomize, results, schedule
from mjx_push.engine import batch
from mjx_push.engine.options import RunOptions
from mjx_push.physics import Physics
from mjx_push.reproduce import stats
from mjx_push.scenario import Randomization
from mjx_push.scenes import catalog
from mjx_push.scenes import surfaces as scene_surfaces


def _set(d: dict, name: str, key: str, value: str) -> None:
    """``d[field]`` (or element ``i`` of a 6-vector for ``field.i``) = float(value), with errors naming the key."""
    field, _, index = key.partition(".")
    if field not in d:
        raise SystemExit(
            f"--variant {name}: unknown gain field {field!r}; allowed: {sorted(d)} "
            "(and near.<field>, blend_radius, blend_width)"
        )
    try:
        v = float(value)
    except ValueError:
        raise SystemExit(f"--variant {name}: {key}={value!r} is not a number") from None
    if isinstance(d[field], list):
        if not index.isdigit() or not 0 <= int(index) < len(d[field]):
            raise SystemExit(
                f"--variant {name}: {field} is a {len(d[field])}-vector: write {field}.i=value, "
                f"i in 0..{len(d[field]) - 1}"
            )
        d[field][int(index)] = v
    elif index:
        raise SystemExit(f"--variant {name}: {field} is a scalar, got an index in {key!r}")
    else:
        d[field] = v


#: Per-trial physics inputs a variant may scale (``scale.<leaf>=factor`` multiplies that ``TrialParams``
#: leaf after the randomised draw): inputs of the compiled trial like the gains, so no recompile.
SCALABLE = ("tip_friction", "surface_friction", "mass_scale")


def split_scales(text: str) -> tuple[str, dict[str, float]]:
    """``name:scale.tip_friction=0.5,align_kp=0.1`` -> (``name:align_kp=0.1``, ``{"tip_friction": 0.5}``)."""
    name, _, body = text.partition(":")
    keep, scales = [], {}
    for item in filter(None, body.split(",")):
        key, _, value = item.partition("=")
        if not key.startswith("scale."):
            keep.append(item)
            continue
        leaf = key[len("scale.") :]
        if leaf not in SCALABLE:
            raise SystemExit(
                f"--variant {name}: scale.{leaf}: not a scalable trial input; allowed: "
                f"{', '.join('scale.' + k for k in SCALABLE)}"
            )
        try:
            f = float(value)
        except ValueError:
            raise SystemExit(f"--variant {name}: {key}={value!r} is not a number") from None
        if not f > 0:
            raise SystemExit(f"--variant {name}: {key} must be > 0, got {value}")
        scales[leaf] = f
    return f"{name}:{','.join(keep)}", scales


def parse_full(text: str):
    """``parse_variant`` plus the ``scale.`` keys: (name, gains or schedule, ``{leaf: factor}``)."""
    rest, scales = split_scales(text)
    name, gains = parse_variant(rest)
    return name, gains, scales


def scaled(params, scales: dict[str, float]):
    """``params`` with each ``scales`` leaf multiplied by its factor."""
    return params.replace(**{k: getattr(params, k) * v for k, v in scales.items()})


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
            near_items.append((key[len("near.") :], value))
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
    near = {k: (list(v) if isinstance(v, list) else v) for k, v in far.items()}
    for key, value in near_items:
        _set(near, name, key, value)
    try:
        return name, schedule.ScheduledGains.from_dict(
            {"near": near, "far": far, "blend_radius_mm": blend["blend_radius"], "blend_width_mm": blend["blend_width"]}
        )
    except ValueError as e:
        raise SystemExit(f"--variant {name}: {e}") from None


def build_parser() -> argparse.ArgumentParser:
    """The sweep's flags (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--variant", action="append", default=[], help="NAME:field=value,... (Gains fields)")
    ap.add_argument(
        "--grid",
        action="append",
        default=[],
        metavar="FIELD=V1,V2,...",
        help="cross product of these values as variants (repeatable)",
    )
    ap.add_argument("--together", action="store_true", help="every variant of an object in one batch")
    ap.add_argument("--experiment", default="exp2", choices=["exp1", "exp2", "exp3"])
    ap.add_argument("--objects", nargs="+", default=None, help="restrict to these objects")
    ap.add_argument(
        "--surfaces",
        nargs="+",
        default=None,
        choices=experiments.SURFACES,
        help="Experiment 2's surfaces (default all)",
    )
    ap.add_argument("--trials", type=int, default=2, help="trials per cell")
    ap.add_argument("--max-moves", type=int, default=300)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--half-spans",
        type=float,
        nargs="+",
        default=None,
        metavar="MM",
        help="half-lengths of the bent sheet for the curved surfaces (default: the scene's own)",
    )
    ap.add_argument(
        "--merge",
        nargs="+",
        default=None,
        metavar="JSON",
        help="join these gain_sweep.json files (same grid) and plot them; no simulation",
    )
    ap.add_argument(
        "--best",
        default=None,
        choices=experiments.SURFACES,
        metavar="SURFACE",
        help="with --merge: write DIR/best_<SURFACE>.json, the gains of the variant with the lowest mean "
        "y_targ there among those that reached every trial",
    )
    return ap


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    if args.best and not args.merge:
        raise SystemExit("--best: only with --merge (it chooses among finished runs)")
    if args.merge:
        return gain_report.merge(args.merge, Path(args.out), best=args.best)
    grid = parse_grid(args.grid)
    spans, runs_of = sweep_runs(args, grid)
    batches = sweep_batches(args)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    info = _common.device_info()
    _common.print_device(info)
    cfg = _common.trial_cfg(args.max_moves)
    header = {
        **info,
        "experiment": args.experiment,
        "trials_per_cell": args.trials,
        "max_moves": args.max_moves,
        "seed": args.seed,
        "together": args.together,
        "grid": grid,
    }
    rows = []
    for b in batches:
        for new in sweep_object(b, spans, runs_of, cfg, args.seed, args.together):
            rows.extend(new)
            results.write_json(out / "gain_sweep.json", {**header, "rows": rows})
    gain_report.plots(rows, grid, out)
    return 0


def sweep_runs(args: argparse.Namespace, grid: dict[str, list[str]]) -> tuple[list, list[tuple]]:
    """The checked ``--half-spans`` and the runs: (variant name, gains, scales, half-span) a variant and span."""
    variants = [parse_full(v) for v in args.variant + grid_variants(grid)]
    if not variants:
        raise SystemExit("give at least one --variant or --grid")
    if args.together and len({isinstance(g, control.Gains) for _, g, _ in variants}) > 1:
        raise SystemExit("--together: the variants must be all plain gains or all schedules (one program)")
    if args.surfaces is not None and args.experiment != "exp2":
        raise SystemExit("--surfaces: only Experiment 2 has several surfaces")
    spans = [None] if args.half_spans is None else list(dict.fromkeys(args.half_spans))
    for L in spans:
        if L is not None:
            try:
                scene_surfaces.SurfaceSpec(kind="convex", half_span_mm=L)
            except ValueError as e:
                raise SystemExit(f"--half-spans: {e}") from None
    runs_of = [(f"{name}@{L:g}" if len(spans) > 1 else name, g, sc, L) for L in spans for name, g, sc in variants]
    return spans, runs_of


def sweep_batches(args: argparse.Namespace) -> list:
    """The experiment's trial batches (one an object), cut to ``--surfaces`` and ``--objects``."""
    batches = (
        experiments.exp2(args.trials, surfaces=tuple(args.surfaces))
        if args.surfaces
        else getattr(experiments, args.experiment)(args.trials)
    )
    if args.objects is not None:
        unknown = sorted(set(args.objects) - {b.object for b in batches})
        if unknown:
            raise SystemExit(
                f"--objects: {unknown} not in {args.experiment}; its objects: {sorted({b.object for b in batches})}"
            )
        batches = [b for b in batches if b.object in args.objects]
    return batches


def sweep_object(b, spans: list, runs_of: list[tuple], cfg, seed: int, together: bool):
    """Run every variant on one object's trials (all in one batch with ``together``); yields each batch's rows."""
    scene = engine.build_scene(catalog.BUILTIN_OBJECTS[b.object], Physics())
    surfaces = np.array([c.get("surface", "planar") for c in b.cells])
    starts = np.array([str(c.get("start", "")) for c in b.cells])
    # placements and physics draws do not depend on the gains: drawn once a sheet, shared by every variant
    bases = {
        L: randomize.draw_params(scene, with_half_span(b.specs, L), control.Gains.paper(), Randomization(), seed)
        for L in spans
    }
    n = len(b.specs)
    runs = [[v] for v in runs_of] if not together else [runs_of]
    for run in runs:
        t0 = time.perf_counter()
        params = batch.concat_trees(
            [scaled(bases[L], sc).replace(gains=randomize.batch_gains(g, n)) for _, g, sc, L in run]
        )
        # the engine picks the controller from the gains' type: one program for plain gains, one for schedules
        ran = engine.run_trials(scene, params, cfg, RunOptions(progress=False))
        res_all, rec_all = ran.results, ran.records
        wall = time.perf_counter() - t0
        rows = []
        for k, (name, gains, sc, L) in enumerate(run):
            res = {key: np.asarray(v)[k * n : (k + 1) * n] for key, v in res_all.items()}
            rec = {key: np.asarray(v)[k * n : (k + 1) * n] for key, v in rec_all.items()}
            _rows(rows, name, gains, sc, b.object, surfaces, starts, res, rec, wall, half_span_mm=L)
        yield rows


def with_half_span(specs: list, half_span_mm: float | None) -> list:
    """``specs`` with each curved surface bent from a sheet of this half-length (``None``: unchanged)."""
    if half_span_mm is None:
        return list(specs)
    out = []
    for s in specs:
        kind = s.surface if isinstance(s.surface, str) else s.surface.kind
        if kind != "planar":
            s = dataclasses.replace(s, surface=scene_surfaces.SurfaceSpec(kind=kind, half_span_mm=half_span_mm))
        out.append(s)
    return out


def _rows(
    rows: list,
    name: str,
    gains,
    scales: dict,
    obj: str,
    surfaces: np.ndarray,
    starts: np.ndarray,
    res: dict,
    rec: dict,
    wall: float,
    half_span_mm: float | None = None,
) -> None:
    """Append (and print) one row per surface of one variant's trials of one object (with a per-start split)."""
    for surface in dict.fromkeys(surfaces):
        m = surfaces == surface
        part = {k: np.asarray(v)[m] for k, v in res.items()}
        s = results.summarize(part)
        by_start = {}
        for st in dict.fromkeys(starts[m]):
            if st:
                ss = results.summarize({k: v[starts[m] == st] for k, v in part.items()})
                by_start[st] = {k: ss[k] for k in ("reached", "trials", "y_targ_mean_mm")}
        diag = stats.trial_diagnostics(part, {k: np.asarray(v)[m] for k, v in rec.items()})
        zz = float(np.nanmean(diag["alpha_flip_frac"]))
        span = None if surface == "planar" else half_span_mm or scene_surfaces.DEFAULT_HALF_SPAN_MM
        rows.append(
            {
                "variant": name,
                "gains": gains.to_dict(),
                "scales": scales,
                "object": obj,
                "surface": str(surface),
                "half_span_mm": span,
                **s,
                "by_start": by_start,
                "zigzag_frac": zz,
                "wall_s": round(wall, 1),
            }
        )
        gain_report.print_row(rows[-1], wall)


def parse_grid(items: list[str]) -> dict[str, list[str]]:
    """``["align_kp=0.1,0.2", ...]`` -> ``{"align_kp": ["0.1", "0.2"], ...}`` (values checked by parse_variant)."""
    grid = {}
    for item in items:
        key, _, values = item.partition("=")
        vals = [v for v in values.split(",") if v]
        if not key or not vals:
            raise SystemExit(f"--grid {item!r}: expected FIELD=V1,V2,...")
        if key in grid:
            raise SystemExit(f"--grid: {key} given twice")
        grid[key] = vals
    return grid


def grid_variants(grid: dict[str, list[str]]) -> list[str]:
    """The cross product of ``grid``'s values as ``--variant`` texts, named by their values."""
    keys = list(grid)
    if not keys:
        return []
    return [
        f"{gain_report.grid_name(keys, combo)}:{gain_report.grid_name(keys, combo)}"
        for combo in itertools.product(*(grid[k] for k in keys))
    ]


if __name__ == "__main__":
    sys.exit(main())
