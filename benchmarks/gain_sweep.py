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
import json
import sys
import time
from pathlib import Path

import _common
import matplotlib
import matplotlib.pyplot as plt
import numpy as np

from mjx_push import control, engine, experiments, randomize, results, schedule
from mjx_push.engine import batch
from mjx_push.engine.options import RunOptions
from mjx_push.physics import Physics
from mjx_push.reproduce import stats
from mjx_push.scenario import Randomization
from mjx_push.scenes import catalog
from mjx_push.scenes import surfaces as scene_surfaces

matplotlib.use("Agg")  # PNG files only, whatever the display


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


def main(argv=None) -> int:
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
    args = ap.parse_args(argv)
    if args.best and not args.merge:
        raise SystemExit("--best: only with --merge (it chooses among finished runs)")
    if args.merge:
        return merge(args.merge, Path(args.out), best=args.best)
    grid = parse_grid(args.grid)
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
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    info = _common.device_info()
    _common.print_device(info)
    cfg = _common.trial_cfg(args.max_moves)
    rows = []
    for b in batches:
        scene = engine.build_scene(catalog.BUILTIN_OBJECTS[b.object], Physics())
        surfaces = np.array([c.get("surface", "planar") for c in b.cells])
        starts = np.array([str(c.get("start", "")) for c in b.cells])
        # placements and physics draws do not depend on the gains: drawn once a sheet, shared by every variant
        bases = {
            L: randomize.draw_params(
                scene, with_half_span(b.specs, L), control.Gains.paper(), Randomization(), args.seed
            )
            for L in spans
        }
        n = len(b.specs)
        runs = [[v] for v in runs_of] if not args.together else [runs_of]
        for run in runs:
            t0 = time.perf_counter()
            params = batch.concat_trees(
                [scaled(bases[L], sc).replace(gains=randomize.batch_gains(g, n)) for _, g, sc, L in run]
            )
            # the engine picks the controller from the gains' type: one program for plain gains, one for schedules
            ran = engine.run_trials(scene, params, cfg, RunOptions(progress=False))
            res_all, rec_all = ran.results, ran.records
            wall = time.perf_counter() - t0
            for k, (name, gains, sc, L) in enumerate(run):
                res = {key: np.asarray(v)[k * n : (k + 1) * n] for key, v in res_all.items()}
                rec = {key: np.asarray(v)[k * n : (k + 1) * n] for key, v in rec_all.items()}
                _rows(rows, name, gains, sc, b.object, surfaces, starts, res, rec, wall, half_span_mm=L)
            results.write_json(
                out / "gain_sweep.json",
                {
                    **info,
                    "experiment": args.experiment,
                    "trials_per_cell": args.trials,
                    "max_moves": args.max_moves,
                    "seed": args.seed,
                    "together": args.together,
                    "grid": grid,
                    "rows": rows,
                },
            )
    _plots(rows, grid, out)
    return 0


def _plots(rows: list[dict], grid: dict[str, list[str]], out: Path) -> None:
    """Heat maps for a two-key grid, lines for a one-key grid (with the all-object means printed)."""
    if len(grid) == 1:
        ((key, values),) = grid.items()
        for surface in dict.fromkeys(r["surface"] for r in rows):
            mean = grid_table_1d([r for r in rows if r["surface"] == surface], key, values)
            print(
                f"mean y_targ (mm), {surface}, all objects: "
                + ", ".join(f"{key}={v} {m:.2f}" for v, m in zip(values, mean, strict=True))
            )
        paths = plot_line(rows, grid, out)
    elif len(grid) == 2:
        paths = plot_grid(rows, grid, out)
    else:
        paths = []
    if not grid and len({r["variant"] for r in rows}) > 1:
        for surface, table in variant_table(rows).items():
            print(
                f"pooled over objects, {surface}: "
                + ", ".join(
                    f"{v} {t['reached']}/{t['trials']} {t['y_targ_mean_mm']:.2f} +- {t['y_targ_sd_mm']:.2f} mm"
                    if t["reached"]
                    else f"{v} 0/{t['trials']}"
                    for v, t in table.items()
                )
            )
        paths.append(plot_variants(rows, out))
    for path in paths:
        print(f"wrote {path}")


def merge(paths: list[str], out: Path, best: str | None = None) -> int:
    """Join the rows of several gain_sweep.json files of one grid into ``out``, with its heat maps (and, with
    ``best``, that surface's best variant as ``out/best_<surface>.json``: :func:`write_best`)."""
    runs = [json.loads(Path(p).read_text()) for p in paths]
    grids = {json.dumps(r.get("grid", {})) for r in runs}
    if len(grids) > 1:
        raise SystemExit(f"--merge: the files have different grids: {sorted(grids)}")
    keep = ("experiment", "trials_per_cell", "max_moves", "seed")
    for k in keep:
        if len({json.dumps(r.get(k)) for r in runs}) > 1:
            raise SystemExit(f"--merge: the files differ in {k!r}: {[r.get(k) for r in runs]}")
    rows = [row for r in runs for row in r["rows"]]
    out.mkdir(parents=True, exist_ok=True)
    grid = runs[0].get("grid", {})
    results.write_json(
        out / "gain_sweep.json",
        {
            **{k: runs[0].get(k) for k in keep},
            "device": runs[0].get("device"),
            "merged_from": list(paths),
            "grid": grid,
            "rows": rows,
        },
    )
    if len(grid) == 2:
        for surface in dict.fromkeys(r["surface"] for r in rows):
            print(
                f"mean y_targ (mm), {surface}, rows {list(grid)[0]}, columns {list(grid)[1]} {list(grid.values())[1]}"
            )
            for v, line in zip(list(grid.values())[0], grid_table(rows, grid, surface), strict=True):
                print(f"  {v:>6s} " + " ".join(f"{x:6.2f}" for x in line))
    _plots(rows, grid, out)
    if best:
        write_best(rows, best, out / f"best_{best}.json")
    return 0


def write_best(rows: list[dict], surface: str, path: Path) -> str:
    """Write the gains of ``surface``'s best variant (lowest pooled mean y_targ among the variants that reached
    every trial) to ``path`` as a gains (or schedule) file; returns its name."""
    table = variant_table([r for r in rows if r["surface"] == surface]).get(surface)
    if not table:
        raise SystemExit(f"--best: no rows on the {surface} surface")
    full = {v: t for v, t in table.items() if t["reached"] == t["trials"] and t["y_targ_mean_mm"] is not None}
    if not full:
        raise SystemExit(f"--best: no variant reached every {surface} trial")
    name = min(full, key=lambda v: full[v]["y_targ_mean_mm"])
    gains = next(r["gains"] for r in rows if r["variant"] == name)
    if "near" in gains:  # a schedule's to_dict
        results.write_json(path, schedule.ScheduledGains.from_dict(gains).to_dict())
    else:
        control.save_gains(control.Gains.from_dict(gains), path)
    t = full[name]
    print(
        f"best on {surface}: {name}, {t['y_targ_mean_mm']:.2f} ± {t['y_targ_sd_mm']:.2f} mm over {t['trials']} "
        f"trials -> {path}",
        flush=True,
    )
    return name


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
        mean, sd = s["y_targ_mean_mm"], s["y_targ_sd_mm"]
        acc = f"{mean:6.2f} +- {sd:5.2f}" if mean is not None else "   n/a        "
        bad = {k: v for k, v in s["status_counts"].items() if v and k != "reached"}
        print(
            f"{name:12s} {obj:15s} {surface:8s} reached {s['reached']:3d}/{s['trials']:<3d} "
            f"y_targ {acc} mm  zig-zag {zz * 100:4.1f} %  {bad}  ({wall:.0f} s)",
            flush=True,
        )
        if len(by_start) > 1:
            print(
                "    by start: "
                + ", ".join(
                    f"{k} {v['reached']}/{v['trials']} "
                    + ("n/a" if v["y_targ_mean_mm"] is None else f"{v['y_targ_mean_mm']:.2f} mm")
                    for k, v in by_start.items()
                ),
                flush=True,
            )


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
        f"{_grid_name(keys, combo)}:{_grid_name(keys, combo)}" for combo in itertools.product(*(grid[k] for k in keys))
    ]


def _grid_name(keys, values) -> str:
    """A grid cell's variant name (and its ``--variant`` body): ``field=v,field=v``."""
    return ",".join(f"{k}={v}" for k, v in zip(keys, values, strict=True))


def grid_table(rows: list[dict], grid: dict[str, list[str]], surface: str) -> np.ndarray:
    """Mean y_targ (mm, reached trials of every object) per grid cell, ``[len(values 0), len(values 1)]``."""
    (k0, v0), (k1, v1) = grid.items()
    table = np.full((len(v0), len(v1)), np.nan)
    for i, a in enumerate(v0):
        for j, c in enumerate(v1):
            name = _grid_name((k0, k1), (a, c))
            sel = [r for r in rows if r["variant"] == name and r["surface"] == surface and r["reached"]]
            if sel:
                table[i, j] = sum(r["y_targ_mean_mm"] * r["reached"] for r in sel) / sum(r["reached"] for r in sel)
    return table


def plot_grid(rows: list[dict], grid: dict[str, list[str]], out: Path) -> list[Path]:
    """One heat map a surface of :func:`grid_table`, each cell labelled with its value."""
    (k0, v0), (k1, v1) = grid.items()
    paths = []
    for surface in dict.fromkeys(r["surface"] for r in rows):
        table = grid_table(rows, grid, surface)
        fig, ax = plt.subplots(figsize=(1.2 * len(v1) + 2, 0.9 * len(v0) + 1.5))
        im = ax.imshow(table, cmap="viridis_r", origin="lower")
        for (i, j), v in np.ndenumerate(table):
            ax.text(j, i, "n/a" if np.isnan(v) else f"{v:.2f}", ha="center", va="center", color="w", fontsize=9)
        ax.set_xticks(range(len(v1)), v1)
        ax.set_yticks(range(len(v0)), v0)
        ax.set_xlabel(k1)
        ax.set_ylabel(k0)
        ax.set_title(f"mean y_targ (mm), {surface}, all objects")
        fig.colorbar(im, ax=ax, label="mm")
        paths.append(_save(fig, out / f"gain_grid_{surface}.png"))
    return paths


def _save(fig, path: Path) -> Path:
    """Lay out, write (80 dpi) and close ``fig``."""
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


def plot_line(rows: list[dict], grid: dict[str, list[str]], out: Path) -> list[Path]:
    """For a one-key grid: mean y_targ (reached trials) against the key's value, a line an object and
    the all-object mean (weighted by reached trials), one plot a surface."""
    ((key, values),) = grid.items()
    x = [float(v) for v in values]
    paths = []
    for surface in dict.fromkeys(r["surface"] for r in rows):
        fig, ax = plt.subplots(figsize=(6, 4))
        sel = [r for r in rows if r["surface"] == surface]
        for obj in dict.fromkeys(r["object"] for r in sel):
            ys = []
            for v in values:
                r = [r for r in sel if r["object"] == obj and r["variant"] == _grid_name((key,), (v,))]
                ys.append(r[0]["y_targ_mean_mm"] if r and r[0]["y_targ_mean_mm"] is not None else np.nan)
            ax.plot(x, ys, "o-", alpha=0.7, label=obj)
        mean = grid_table_1d(sel, key, values)
        ax.plot(x, mean, "ks-", lw=2.5, label="all objects")
        ax.set_xlabel(key)
        ax.set_ylabel("mean y_targ, reached trials (mm)")
        ax.set_title(f"{surface}")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        paths.append(_save(fig, out / f"gain_line_{surface}.png"))
    return paths


def variant_table(rows: list[dict]) -> dict[str, dict[str, dict]]:
    """surface -> variant -> pooled over objects: trials, reached, mean and sd of y_targ over reached trials (mm).

    Rows hold each object's reached-trial mean and sample sd (``results.summarize``, ddof 1); they are pooled
    exactly, so the sd is the sample sd over every reached trial of the surface, not the spread of the
    per-object means.
    """
    out: dict[str, dict[str, dict]] = {}
    for surface in dict.fromkeys(r["surface"] for r in rows):
        out[surface] = {}
        for v in dict.fromkeys(r["variant"] for r in rows):
            sel = [r for r in rows if r["surface"] == surface and r["variant"] == v]
            n = sum(r["reached"] for r in sel)
            hit = [r for r in sel if r["reached"]]
            m = sum(r["y_targ_mean_mm"] * r["reached"] for r in hit) / n if n else None
            # sum of squares about the pooled mean: within-row (n_i - 1) sd_i^2 plus between-row n_i (m_i - m)^2
            ss = (
                sum(
                    (r["reached"] - 1) * r["y_targ_sd_mm"] ** 2 + r["reached"] * (r["y_targ_mean_mm"] - m) ** 2
                    for r in hit
                )
                if n
                else None
            )
            out[surface][v] = {
                "trials": sum(r["trials"] for r in sel),
                "reached": n,
                "y_targ_mean_mm": m,
                "y_targ_sd_mm": None if not n else (ss / (n - 1)) ** 0.5 if n > 1 else 0.0,
            }
    return out


def plot_variants(rows: list[dict], out: Path) -> Path:
    """Named variants (no grid): DIR/gain_variants.png, the pooled mean y_targ +- sd a variant, a panel a surface."""
    table = variant_table(rows)
    fig, axes = plt.subplots(1, len(table), figsize=(4.5 * len(table), 4.5), squeeze=False)
    for ax, (surface, t) in zip(axes[0], table.items(), strict=True):
        names = list(t)
        mean = [np.nan if t[v]["y_targ_mean_mm"] is None else t[v]["y_targ_mean_mm"] for v in names]
        sd = [0.0 if t[v]["y_targ_sd_mm"] is None else t[v]["y_targ_sd_mm"] for v in names]
        y = np.arange(len(names))
        ax.barh(y, mean, xerr=sd, color="tab:blue", alpha=0.75, capsize=3)
        ax.set_yticks(y, [f"{v} ({t[v]['reached']}/{t[v]['trials']})" for v in names], fontsize=8)
        ax.invert_yaxis()
        ax.set_xlabel("mean y_targ +- sd, reached trials (mm)")
        ax.set_title(surface)
        ax.grid(axis="x", alpha=0.3)
    return _save(fig, out / "gain_variants.png")


def grid_table_1d(rows: list[dict], key: str, values: list[str]) -> np.ndarray:
    """Mean y_targ (mm, reached trials of every object in ``rows``) per value of a one-key grid."""
    out = np.full(len(values), np.nan)
    for i, v in enumerate(values):
        sel = [r for r in rows if r["variant"] == _grid_name((key,), (v,)) and r["reached"]]
        if sel:
            out[i] = sum(r["y_targ_mean_mm"] * r["reached"] for r in sel) / sum(r["reached"] for r in sel)
    return out


if __name__ == "__main__":
    sys.exit(main())
