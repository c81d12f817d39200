"""The report's generated prose: each experiment's gap to the paper, explained from its numbers."""

from __future__ import annotations

import numpy as np

from mjx_push import experiments, paper, trial
from mjx_push.reproduce.stats import (
    ALPHA_FLIP_MIN_DEG,
    OFFSET_HELD_MM,
    PERCEPTION_ERRORS,
    TOPPLED_DEG,
    nanmean,
    nanmedian,
    subset,
    summarize,
)
from mjx_push.reproduce.tables import fmt_mm, fmt_n, pct, status_text
from mjx_push.scenes import catalog
from mjx_push.scenes import objects as scene_objects
from mjx_push.scenes import surfaces as scene_surfaces


def _max_moves_line(t: dict, status, max_moves: int) -> str:
    """Where the trials that ran out of moves got to: stuck near the target, or never near it."""
    mm = status == trial.MAX_MOVES
    dmin = np.asarray(t["min_distance_mm"], np.float64)
    close = mm & (dmin < paper.APPROACH_RADIUS_MM)
    far = mm & ~(dmin < paper.APPROACH_RADIUS_MM)
    s = (
        f"Of the {int(mm.sum())} max_moves trials, {int(close.sum())} came inside the "
        f"{paper.APPROACH_RADIUS_MM:.0f} mm approach zone (target alignment off) but never within 20 mm"
    )
    if close.any():
        s += f" (median closest approach {fmt_n(nanmedian(dmin[close]))}: circling or stalled near the target)"
    if far.any():
        s += f"; {int(far.sum())} never reached the zone (median closest approach {fmt_n(nanmedian(dmin[far]))})"
    rm = np.asarray(t["moves"])[status == trial.REACHED]
    if len(rm):
        s += f". Reached trials needed {np.median(rm):.0f} moves (median; max {rm.max()}) of the {max_moves} allowed"
        if max_moves < 1.5 * np.max(rm):
            s += ", so some max_moves trials may only have been cut short"
    return s + "."


def _zone_line(row: dict) -> str | None:
    """Where the target's offset from the sensor axis arose: before the approach zone, or inside it."""
    ye, be, bs = (
        row.get(k) for k in ("zone_entry_y_targ_mean_mm", "zone_entry_bearing_mean_deg", "final_bearing_mean_deg")
    )
    yf = row["y_targ_mean_mm"]
    if None in (ye, be, bs, yf):
        return None
    # With alignment off, a straight push keeps the target's offset from the axis while its bearing grows
    # as the distance shrinks (60 -> 20 mm: about 3x), so the offset, not the bearing, says where the error arose.
    s = (
        f"Target off the sensor axis (reached trials, mean): {ye:.2f} mm (bearing {be:.1f} deg) on entering the "
        f"{paper.APPROACH_RADIUS_MM:.0f} mm approach zone, where target alignment switches off, and {yf:.2f} mm "
        f"(bearing {bs:.1f} deg) at the stop: "
    )
    if abs(yf - ye) < OFFSET_HELD_MM:
        s += (
            "the offset held inside the zone (its bearing grew only because the distance shrank), so the "
            "error was made before it, by the alignment loop"
        )
    elif yf > ye:
        s += (
            f"{ye:.2f} mm of it was there before the zone (the alignment loop's) and {yf - ye:.2f} mm grew "
            "inside it, where only tactile servoing steers (the pushed object turned the sensor)"
        )
    else:
        s += "the error was made before the zone, by the alignment loop, and shrank inside it"
    return s + "."


def explain(row: dict, t: dict, max_moves: int, label: str) -> list:
    """One aggregate's gap to the paper, generated from its numbers: ``[headline, [details...]]``."""
    n, r = row["trials"], row["reached"]
    pm, ps = row.get("paper_y_targ_mean_mm"), row.get("paper_y_targ_sd_mm")
    head = f"**{label}**: {r} of {n} trials reached the target ({pct(r / n if n else None)})"
    if row["y_targ_mean_mm"] is not None:
        head += f" with y_targ {fmt_mm(row['y_targ_mean_mm'], row['y_targ_sd_mm'])} mm"
        if pm:
            head += f", {row['y_targ_mean_mm'] / pm:.1f} x the paper's {fmt_mm(pm, ps)} mm"
    elif pm:
        head += f"; the paper: {fmt_mm(pm, ps)} mm"
    head += "."
    out = []
    status = np.asarray(t["status"])
    fails = n - r
    if fails:
        out.append(
            f"Of the {fails} failure(s): {status_text(row)}"
            + (f"; {row['n_toppled']} objects ended toppled (tilt > {TOPPLED_DEG:.0f} deg)" if row["n_toppled"] else "")
            + "."
        )
    if (status == trial.MAX_MOVES).any():
        out.append(_max_moves_line(t, status, max_moves))
    lc = status == trial.LOST_CONTACT
    if lc.any():
        frac = nanmean(np.asarray(t["out_of_contact_frac"])[lc])
        out.append(
            f"{int(lc.sum())} trial(s) lost contact ({trial.TrialConfig().lost_contact_moves} observations in a "
            f"row without touching the object); before that, {pct(frac)} of their observations had no contact."
        )
    zone = _zone_line(row)
    if zone:
        out.append(zone)
    if row.get("depth_error_mm") is not None:
        errs = ", ".join(f"{row[k]:.2f}" for k in PERCEPTION_ERRORS)
        out.append(
            f"Perception error at the observations (mean |perceived - true| of depth mm, alpha deg, beta deg): "
            f"{errs}; the paper's CNN test errors: {', '.join(f'{v:.2f}' for v in paper.CNN_MAE)}."
        )
    kinds = set(np.asarray(t.get("surface", [])).tolist())
    if len(kinds) == 1 and kinds != {"planar"}:
        (kind,) = kinds
        spec = surface_of(t, np.ones(n, bool), kind)
        if spec is not None:
            how = (
                "calibrated length"
                if spec.half_span_mm == scene_surfaces.DEFAULT_HALF_SPAN_MM
                else "length set by --sheet-length"
            )
            out.append(
                f"Surface: a {2 * spec.half_span_mm:.0f} mm sheet ({how}) bent to a {spec.sagitta_mm:.0f} mm "
                f"rise, {experiments.slope_at_target_deg(spec):.1f} deg steep at the target."
            )
    if row["mean_depth_mm"] is not None:
        out.append(
            f"Mean tactile depth at the observations {row['mean_depth_mm']:.2f} mm (reference "
            f"{paper.REFERENCE_CONTACT[2]:.0f} mm); the contact angle alpha changed sign between consecutive moves in "
            f"{pct(row['alpha_flip_frac'])} of moves (the tip zig-zagging across a face or corner)."
        )
    return [head, out]


#: A polygon part whose longest edge is under this fraction of its perimeter stands for a round section (the soft
#: toy's 12-gon body; not a rounded rectangle, whose flat faces dominate). Cylinder parts are smooth, never faceted.
ROUND_MAX_EDGE_FRACTION = 0.125


#: The facet explanation applies when round shapes zig-zag this many times as often as the rest, and in at
#: least this fraction of moves.
ROUND_ZIGZAG_RATIO, ROUND_ZIGZAG_MIN = 1.5, 0.1


def round_sides(spec) -> int:
    """Sides of the object's faceted round-section part (0 if none): see :data:`ROUND_MAX_EDGE_FRACTION`."""
    best = 0
    for p in spec.parts:
        if isinstance(p, scene_objects.Cylinder):
            continue
        v = np.asarray(p.vertices_mm, np.float64)
        edges = np.linalg.norm(np.roll(v, -1, axis=0) - v, axis=1)
        if edges.max() < ROUND_MAX_EDGE_FRACTION * edges.sum():
            best = max(best, len(v))
    return best


def by_value(t, col, mask=None):
    v = np.asarray(t[col])
    m = np.ones(len(v), bool) if mask is None else mask
    return {k: m & (v == k) for k in dict.fromkeys(v[m].tolist())}


def explain_curved(t: dict) -> list:
    """Experiment 2: how each curved surface differs from the planar one, as ``[headline, [details]]`` items."""
    out = []
    surf = np.asarray(t["surface"])
    obj = np.asarray(t["object"])
    status = np.asarray(t["status"])
    rows = {s: summarize(subset(t, surf == s)) for s in experiments.SURFACES if (surf == s).any()}
    if "planar" not in rows or len(rows) < 2:
        return out
    p = rows["planar"]
    ppl = paper.RESULTS_MM["exp2_planar"][0]
    for s, row in rows.items():
        if s == "planar":
            continue
        pm = paper.RESULTS_MM[f"exp2_{s}"][0]
        head = (
            f"**{s} vs planar**: reached {pct(row['reached'] / row['trials'])} vs "
            f"{pct(p['reached'] / p['trials'])}; y_targ {fmt_mm(row['y_targ_mean_mm'], row['y_targ_sd_mm'])} vs "
            f"{fmt_mm(p['y_targ_mean_mm'], p['y_targ_sd_mm'])} mm"
        )
        if row["y_targ_mean_mm"] and p["y_targ_mean_mm"]:
            head += f" (ratio {row['y_targ_mean_mm'] / p['y_targ_mean_mm']:.1f}; the paper's {pm / ppl:.1f})"
        details = [
            f"Failures {status_text(row)} vs {status_text(p)}; toppled {row['n_toppled']} vs {p['n_toppled']}; "
            f"zig-zag in {pct(row['alpha_flip_frac'])} vs {pct(p['alpha_flip_frac'])} of moves; mean depth "
            f"{fmt_n(row['mean_depth_mm'], ' mm', 2)} vs {fmt_n(p['mean_depth_mm'], ' mm', 2)}."
        ]
        objs = list(dict.fromkeys(obj[surf == s].tolist()))
        rate = {o: float(np.mean(status[(surf == s) & (obj == o)] == trial.REACHED)) for o in objs}
        if objs:
            o = min(objs, key=lambda k: rate[k])
            ro = summarize(subset(t, (surf == s) & (obj == o)))
            rp = summarize(subset(t, (surf == "planar") & (obj == o)))
            details.append(
                f"Weakest object here: {o}, {ro['reached']}/{ro['trials']} reached (planar "
                f"{rp['reached']}/{rp['trials']}); failures {status_text(ro)}; median closest approach "
                f"{fmt_n(ro['closest_approach_median_mm'])}."
            )
        details.append(surface_note(t, s))
        out.append([head + ".", details])
    if "circle" in set(obj.tolist()):
        parts = []
        for s in rows:
            rc = summarize(subset(t, (obj == "circle") & (surf == s)))
            parts.append(
                f"{s} {rc['reached']}/{rc['trials']} reached, "
                f"y_targ {fmt_mm(rc['y_targ_mean_mm'], rc['y_targ_sd_mm'])} mm"
            )
        out.append(
            [
                "**The circle**, the paper's weakest shape on the curved surfaces (no point of its perimeter "
                "meets every controller goal once the centre of friction is off the axis): " + "; ".join(parts) + ".",
                [],
            ]
        )
    return out


def surface_of(t: dict, on, kind: str):
    """The ``SurfaceSpec`` of the trials ``on`` surface ``kind``, from their sheet columns (the default sheet where
    the raw files predate them); None if those trials ran on sheets of more than one shape."""
    shapes = {
        (float(a), float(b))
        for a, b in zip(
            np.asarray(t.get("sheet_length_mm", []), np.float64)[on],
            np.asarray(t.get("sheet_rise_mm", []), np.float64)[on],
            strict=True,
        )
        if np.isfinite(a) and np.isfinite(b)
    }
    if not shapes:
        return scene_surfaces.surface_spec(kind)
    if len(shapes) > 1:
        return None
    ((length, rise),) = shapes
    return scene_surfaces.bent_surfaces(length, rise)[kind]


def surface_note(t: dict, kind: str) -> str:
    """The curved surface's geometry (the paper gives its rise; the bent sheet's length is calibrated) and the
    y_targ of each start on it: the slope the diagonal approaches cross near the target sets the error."""
    on = np.asarray(t["surface"]) == kind
    spec = surface_of(t, on, kind)
    if spec is None:
        lengths = sorted({float(v) for v in np.asarray(t["sheet_length_mm"], np.float64)[on]})
        return f"These {kind} trials ran on sheets of several shapes (lengths {lengths} mm): compare them apart."
    slope = experiments.slope_at_target_deg(spec)
    start = np.asarray(t["start"])
    parts = []
    for st in experiments.STARTS_W:
        r = summarize(subset(t, on & (start == st)))
        if r["trials"]:
            parts.append(f"{st} {fmt_mm(r['y_targ_mean_mm'])} mm")
    calibrated = spec.half_span_mm == scene_surfaces.DEFAULT_HALF_SPAN_MM
    rise = "the paper's rise" if spec.sagitta_mm == scene_surfaces.PAPER_SAGITTA_MM else "set by --sheet-rise"
    return (
        f"The surface is a {2 * spec.half_span_mm:.0f} mm sheet bent into an arc of radius {spec.radius_mm:.0f} mm "
        f"that rises {spec.sagitta_mm:.0f} mm ({rise}), {slope:.1f} deg steep at the target"
        + ("" if calibrated else " (sheet length set by --sheet-length)")
        + ". "
        + (
            "The paper does not give the sheet's length: it is calibrated, the length at which Table 1's gains give "
            "the real robot's convex and concave means (`benchmarks/sheet_calibration.py`; "
            "`benchmarks/results/HISTORY.md`, "
            "*The bent sheet's length, calibrated*). "
            if calibrated
            else ""
        )
        + f"By start: {', '.join(parts) or 'n/a'}. The diagonal approaches (starts 1 and 3) cross that slope near "
        "the target, and the error grows with it (`benchmarks/results/HISTORY.md`, *The curved surfaces against the "
        "bent sheet's length*)."
    )


def explain_facets(t: dict) -> list:
    """Round shapes modelled as polygons against the rest: zig-zag and reach rate, as ``[headline, [details]]``.

    A round section given as a many-sided polygon (:func:`round_sides`; a
    ``Cylinder`` part is smooth instead) makes the tip jump across its vertices,
    and the alpha servo turns the sensor with each jump.
    """
    obj = np.asarray(t["object"])
    names = list(dict.fromkeys(obj.tolist()))
    sides = {o: round_sides(catalog.BUILTIN_OBJECTS[o]) for o in names if o in catalog.BUILTIN_OBJECTS}
    round_ = [o for o, n in sides.items() if n]
    other = [o for o, n in sides.items() if not n]
    if not round_ or not other:
        return []
    flips = np.asarray(t["alpha_flip_frac"], np.float64)
    reached = np.asarray(t["status"]) == trial.REACHED
    groups = {k: np.isin(obj, v) for k, v in (("round", round_), ("other", other))}
    z = {k: nanmean(flips[m]) for k, m in groups.items()}
    r = {k: float(reached[m].mean()) for k, m in groups.items()}
    head = (
        f"**Faceted round shapes** ({', '.join(f'{o} ({sides[o]}-gon)' for o in round_)}): zig-zag in "
        f"{pct(z['round'])} of moves, {pct(r['round'])} reached; the other objects ({', '.join(other)}): "
        f"{pct(z['other'])}, {pct(r['other'])} reached"
    )
    if not z["round"] > max(ROUND_ZIGZAG_RATIO * z["other"], ROUND_ZIGZAG_MIN):
        return [
            [
                head + ".",
                [
                    "Here the round shapes zig-zag no more than the others: the perceived angle does not "
                    "jump at their vertices (the CNN reads a gel-smoothed image of each vertex; the oracle "
                    "reports the facet's normal, which jumps)."
                ],
            ]
        ]
    kp_alpha = float(experiments.gains_for("exp2").kp[3])
    detail = (
        "These round sections are polygons (a cylinder part would be smooth). At each vertex the perceived "
        f"contact angle jumps by the polygon's exterior angle, and the alpha servo (Kp {kp_alpha:g}) turns "
        "the sensor by most of that jump, onto the neighbouring face. The result is a move-by-move "
        "oscillation that target alignment amplifies. A real cylinder's angle changes smoothly. "
        "`benchmarks/gain_sweep.py` "
        "measures the effect of the alpha gains (docs/reproduce.md, *Known gaps*)."
    )
    return [[head + ".", [detail]]]


def explain_irregular(t: dict) -> list:
    """Experiment 3, object by object (size, parts, outcomes), as ``[headline, []]`` items."""
    out = []
    for o, m in by_value(t, "object").items():
        row = summarize(subset(t, m))
        spec = catalog.BUILTIN_OBJECTS.get(o)
        s = f"**{o}**"
        if spec:
            h = max(p.z_max_mm for p in spec.parts)
            w = float(np.ptp(scene_objects.object_outline_mm(spec), axis=0).min())
            s += f" ({h:.0f} mm tall, {w:.0f} mm narrowest width, {len(spec.parts)} part(s))"
        s += (
            f": {row['reached']}/{row['trials']} reached, "
            f"y_targ {fmt_mm(row['y_targ_mean_mm'], row['y_targ_sd_mm'])} mm; failures {status_text(row)}"
        )
        if row["n_toppled"]:
            s += f"; {row['n_toppled']} ended toppled"
        out.append([s + ".", []])
    return out


def explain_map(t: dict) -> list[str]:
    status = np.asarray(t["status"])
    off = np.asarray(t["offset_mm"], np.float64)
    ang = np.asarray(t["angle_deg"], np.float64)
    ok = status == trial.REACHED
    out = [f"{int(ok.sum())} of {len(ok)} grid points reached the target."]
    if ok.any():
        y = np.asarray(t["y_targ_mm"], np.float64)[ok]
        out.append(
            f"y_targ over the reached points: median {np.median(y):.2f} mm, range {y.min():.2f}-{y.max():.2f} mm."
        )
    lim = 0.5 * np.max(np.abs(off)) if len(off) else 0
    parts = []
    for name, m in (
        (f"|offset| <= {lim:.0f} mm", np.abs(off) <= lim),
        (f"|offset| > {lim:.0f} mm", np.abs(off) > lim),
        ("angle < 0", ang < 0),
        ("angle = 0", ang == 0),
        ("angle > 0", ang > 0),
    ):
        if m.any():
            parts.append(f"{name}: {pct(ok[m].mean())} reached")
    out.append("By region: " + "; ".join(parts) + ".")
    return out


def notes_section(notes_text: str | None) -> str:
    head = "## Analysis notes (hand-written)\n\n"
    if notes_text:
        return head + notes_text.strip() + "\n"
    return head + (
        "<!-- LEAD: extend here. This section is the verbatim content of `--notes FILE` (default "
        "DIR/notes.md); everything else in this report is generated from the numbers. -->\n\n"
        "_No hand-written notes yet: write them into `notes.md` in this folder and re-render with "
        "`mjx-push reproduce --report-only --out DIR`._\n"
    )


DEFINITIONS = f"""\
- **y_targ**: the target's lateral distance from the sensor's central axis in the pushing plane when the
  trial ends, i.e. |y| of the target in the sensor frame (the paper's accuracy measure; the target's height
  above or below the tip centre is not part of it). Mean ± sd (ddof = 1) over *reached* trials only; failed
  trials are counted, never averaged in.
- **reached**: the tip centre came within 20 mm of the target in the pushing plane (the paper's stop rule); other
  outcomes: `max_moves` (move budget spent), `lost_contact` ({trial.TrialConfig().lost_contact_moves} observations
  in a row without contact), `left_surface` (object off the foam, lifted, or toppled past {TOPPLED_DEG:.0f} deg),
  `diverged`.
- **success at r mm** (20 / 40 mm: Hermans et al.; 50 mm: Krivic et al.): fraction of trials that ended still
  pushing the object (`reached` or `max_moves`) with the distance from the tip centre to the target after the
  last move <= r. At 20 mm this is the reached rate.
- **moves**: mean push moves (one ~5 mm tap cycle each) of the reached trials.
- **closest approach**: the smallest tip-to-target distance during a trial (median over trials).
- **zig-zag**: fraction of consecutive moves where the contact angle alpha changed sign
  (both |alpha| > {ALPHA_FLIP_MIN_DEG:.0f} deg).
"""
