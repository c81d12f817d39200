"""Tables and text of ``mjx-push reproduce``: per-trial diagnostics, per-cell statistics, results.json, CSV, report.md.

Everything here is NumPy on finished trials (no simulation), so a report can be
re-rendered from the saved raw results (``DIR/raw/*.npz``) at any time.

Definitions (also written into every report):

* ``y_targ``: the target's lateral distance from the sensor's central axis in
  the pushing plane when the trial ends, ``|y|`` of the target in the sensor
  frame (the paper's accuracy measure); mean and sd (``ddof=1``, so
  ``None`` below 2 trials) over **reached** trials only.
* ``distance_end_mm``: the distance (in the pushing plane) from the tip centre to the target after
  the trial's last move, the quantity the 20 mm stop rule tests.
* success at ``r`` mm (``success_20mm`` ...): the fraction of a cell's trials
  that ended with the tip still pushing the object (status ``reached`` or
  ``max_moves``, not ``lost_contact``, ``left_surface`` or ``diverged``) and
  ``distance_end_mm <= r``. 20 and 40 mm are Hermans et al.'s two levels, 50 mm
  Krivic et al.'s (the paper's Section V). A trial is reached when the distance
  drops below 20 mm, so ``success_20mm`` equals the reached rate.
* moves to target: mean number of push moves of the reached trials.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import math
from pathlib import Path

import numpy as np

from mjx_push import experiments, results, trial
from mjx_push.scenario import Physics
from mjx_push.scenes import objects as scene_objects
from mjx_push.scenes import surfaces as scene_surfaces

#: Success thresholds (mm): Hermans et al. (20, 40), Krivic et al. (50).
THRESHOLDS_MM = (20.0, 40.0, 50.0)
#: Statuses whose trials still had the object in front of the tip at the end.
PUSHING_STATUSES = (trial.REACHED, trial.MAX_MOVES)
#: Outcome statuses (``running`` never survives a finished trial).
OUTCOMES = trial.STATUS_NAMES[1:]
#: The controller's approach-zone radius and reference depth (``Gains.paper()``), for the explanations.
APPROACH_RADIUS_MM = 60.0
REFERENCE_DEPTH_MM = 2.0
#: Tilt from the vertical (deg) above which a trial's object counts as toppled (``TrialConfig.max_tilt_deg``).
TOPPLED_DEG = trial.TrialConfig().max_tilt_deg
#: |alpha| (deg) both sides of a sign change must exceed to count as a zig-zag.
ALPHA_FLIP_MIN_DEG = 1.0

#: The columns that make a cell, per experiment (besides perception and object).
CELL_KEYS = {
    "exp1": ("offset_mm", "angle_deg"),
    "exp2": ("surface", "start"),
    "exp3": (),
    "map": ("offset_mm", "angle_deg"),
}
EXPERIMENT_TITLES = {
    "exp1": "Experiment 1: contact offset and angle, blue square, planar",
    "exp2": "Experiment 2: five prisms x three starts x three surfaces",
    "exp3": "Experiment 3: irregular everyday objects, start 2, planar",
    "map": "Robustness map: y_targ over contact offset x angle",
}
#: Columns of a trial row (results.json "trials", trials.csv), in order.
TRIAL_COLUMNS = (
    "experiment", "perception", "object", "surface", "start", "placement", "offset_mm", "angle_deg", "yaw_deg",
    "trial", "status", "y_targ_mm", "distance_end_mm", "moves", "min_distance_mm", "mean_depth_mm",
    "out_of_contact_frac", "alpha_flip_frac", "zone_entry_y_targ_mm", "zone_entry_bearing_deg", "final_bearing_deg",
    "final_tilt_deg", "toppled", "object_target_mm", "depth_error_mm", "alpha_error_deg", "beta_error_deg",
    "sheet_length_mm", "sheet_rise_mm",
)
#: Columns of a cell / aggregate row (results.json "cells" and "aggregates", cells.csv, aggregates.csv).
SUMMARY_COLUMNS = (
    "trials", "reached", "y_targ_mean_mm", "y_targ_sd_mm",
    *(f"success_{int(r)}mm" for r in THRESHOLDS_MM),
    "moves_mean", *(f"n_{s}" for s in OUTCOMES), "n_toppled",
    "closest_approach_median_mm", "mean_depth_mm", "alpha_flip_frac", "zone_entry_y_targ_mean_mm",
    "zone_entry_bearing_mean_deg", "final_bearing_mean_deg",
    "depth_error_mm", "alpha_error_deg", "beta_error_deg",
)
CELL_COLUMNS = ("experiment", "perception", "object", "surface", "start", "offset_mm", "angle_deg", *SUMMARY_COLUMNS)
AGGREGATE_COLUMNS = ("experiment", "perception", "level", "group", *SUMMARY_COLUMNS,
                     "paper_y_targ_mean_mm", "paper_y_targ_sd_mm")
#: Record fields kept in the raw files (enough for the figures, the diagnostics and a video's replay).
RECORD_FIELDS = ("active", "sensor_pos_w", "object_pos_w", "object_heading_deg", "contact_true", "contact_perceived",
                 "distance_mm", "y_targ_mm", "sensor_quat_w", "object_quat_w")
#: The paper's CNN test errors (MAE of depth mm, alpha deg, beta deg; Section III.D), which the oracle's noise copies.
PAPER_CNN_MAE = (0.1, 0.39, 0.34)


# --- one experiment x object x perception: its trials ---------------------------------------------------------


@dataclasses.dataclass
class Unit:
    """The finished trials of one (perception, experiment, object): metadata, per-trial columns, move records."""

    meta: dict
    trials: dict  # column name -> (n,) array
    records: dict  # RECORD_FIELDS -> (n, max_moves, ...) arrays; empty for the robustness map

    @property
    def key(self) -> str:
        return unit_key(self.meta["perception"], self.meta["experiment"], self.meta["object"])

    def __len__(self) -> int:
        return len(self.trials["status"])


def unit_key(perception: str, experiment: str, obj: str) -> str:
    return f"{perception}_{experiment}_{obj}"


def save_unit(path, unit: Unit) -> None:
    arrays = {f"t_{k}": np.asarray(v) for k, v in unit.trials.items()}
    arrays.update({f"m_{k}": np.asarray(v) for k, v in unit.records.items()})
    results.write_npz(path, meta_json=np.array(json.dumps(unit.meta, default=results._jsonable)), **arrays)


def load_unit(path) -> Unit:
    """A saved unit; its diagnostics are recomputed from the move records where it has them (so a newer report
    explains older raw files too)."""
    with np.load(path, allow_pickle=False) as z:
        meta = json.loads(str(z["meta_json"]))
        trials = {k[2:]: z[k] for k in z.files if k.startswith("t_")}
        records = {k[2:]: z[k] for k in z.files if k.startswith("m_")}
    if records and "T_object_w" in trials:
        res = {"status": trials["status"], "T_object_w": trials["T_object_w"], "y_targ_mm": trials["y_targ_mm"],
               "distance_mm": trials["distance_end_mm"]}
        trials.update(trial_diagnostics(res, records))
    return Unit(meta, trials, records)


def load_units(raw_dir) -> list[Unit]:
    """Every saved unit under ``raw_dir``, in experiment, perception, object order."""
    units = [load_unit(p) for p in sorted(Path(raw_dir).glob("*.npz"))]
    order = {e: i for i, e in enumerate(experiments.EXPERIMENTS)}
    perc = {"oracle": 0, "cnn": 1}
    objs = {o: i for i, o in enumerate(scene_objects.BUILTIN_OBJECTS)}
    return sorted(units, key=lambda u: (perc.get(u.meta["perception"], 9), order.get(u.meta["experiment"], 9),
                                        objs.get(u.meta["object"], 99), u.meta["object"]))


# --- per-trial numbers ----------------------------------------------------------------------------------------


def success_mask(status, distance_end_mm, threshold_mm: float) -> np.ndarray:
    """Which trials succeed at ``threshold_mm``: still pushing at the end and within the threshold."""
    status = np.asarray(status)
    d = np.asarray(distance_end_mm, np.float64)
    pushing = np.isin(status, PUSHING_STATUSES)
    with np.errstate(invalid="ignore"):
        return pushing & np.isfinite(d) & (d <= threshold_mm)


def success_rates(status, distance_end_mm, thresholds=THRESHOLDS_MM) -> dict:
    """``{threshold_mm: fraction}`` of :func:`success_mask` (``nan`` for no trials)."""
    n = len(np.asarray(status))
    return {float(r): (float(success_mask(status, distance_end_mm, r).mean()) if n else float("nan"))
            for r in thresholds}


def _masked_mean(x, mask):
    cnt = mask.sum(1)
    s = np.where(mask, x, 0.0).sum(1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(cnt > 0, s / np.maximum(cnt, 1), np.nan)


def tilt_deg(T_object_w) -> np.ndarray:
    """Angle (deg) between each object's up axis and the work x axis (vertical), from ``(n, 4, 4)`` poses."""
    up_x = np.asarray(T_object_w, np.float64)[:, 0, 2]
    with np.errstate(invalid="ignore"):
        return np.rad2deg(np.arccos(np.clip(up_x, -1.0, 1.0)))


PERCEPTION_ERRORS = ("depth_error_mm", "alpha_error_deg", "beta_error_deg")
#: A change of the target's offset from the sensor axis inside the approach zone below this (mm) counts as held.
OFFSET_HELD_MM = 0.5


def _bearing(y_targ_mm, distance_mm):
    """Angle (deg) of the target off the sensor axis: ``asin(y_targ / distance)``."""
    with np.errstate(invalid="ignore", divide="ignore"):
        r = np.asarray(y_targ_mm, np.float64) / np.asarray(distance_mm, np.float64)
        return np.rad2deg(np.arcsin(np.clip(r, 0.0, 1.0)))


def trial_diagnostics(res: dict, rec: dict | None, target_w=experiments.TARGET_W) -> dict:
    """Per-trial numbers that explain outcomes (all ``(n,)``; ``nan`` where a record is missing).

    ``min_distance_mm``: closest approach of the tip centre to the target over
    the trial; ``mean_depth_mm``: mean true tactile depth at the observations;
    ``out_of_contact_frac``: fraction of moves observed without contact;
    ``alpha_flip_frac``: fraction of consecutive moves whose contact angle alpha
    changed sign (both beyond 1 deg: the tip zig-zagging across a corner);
    ``zone_entry_y_targ_mm`` / ``zone_entry_bearing_deg``: the target's
    distance from the sensor axis, and its bearing ``asin(y_targ / distance)``,
    at the first move inside the approach zone (where target alignment switches
    off); ``final_bearing_deg``: the bearing at the end; ``depth_error_mm``,
    ``alpha_error_deg``, ``beta_error_deg``: mean absolute perception error
    (perceived - true contact pose) at the observations;
    ``final_tilt_deg`` / ``toppled``: the object's tilt from the vertical at the
    end; ``object_target_mm``: distance of the object's origin from the target
    in the surface plane at the end.
    """
    status = np.asarray(res["status"])
    n = len(status)
    T_o = np.asarray(res["T_object_w"], np.float64)
    tilt = tilt_deg(T_o)
    obj_target = np.linalg.norm(T_o[:, 1:3, 3] - np.asarray(target_w[1:3]), axis=1)
    nan = np.full(n, np.nan)
    out = {
        "final_bearing_deg": _bearing(res.get("y_targ_mm", nan), res.get("distance_mm", nan)),
        "final_tilt_deg": tilt,
        "toppled": np.nan_to_num(tilt, nan=180.0) > TOPPLED_DEG,
        "object_target_mm": obj_target,
    }
    if rec and "active" in rec:
        act = np.asarray(rec["active"], bool)
        dist = np.asarray(rec["distance_mm"], np.float64)
        depth = np.asarray(rec["contact_true"], np.float64)[..., 0]
        alpha = np.asarray(rec["contact_true"], np.float64)[..., 1]
        with np.errstate(invalid="ignore"):
            out["min_distance_mm"] = np.where(act, dist, np.inf).min(1) if act.shape[1] else np.full(n, np.nan)
            out["min_distance_mm"] = np.where(np.isfinite(out["min_distance_mm"]), out["min_distance_mm"], np.nan)
            out["mean_depth_mm"] = _masked_mean(depth, act)
            out["out_of_contact_frac"] = _masked_mean((depth <= 0).astype(np.float64), act)
            pair = act[:, 1:] & act[:, :-1]
            big = (np.abs(alpha[:, 1:]) > ALPHA_FLIP_MIN_DEG) & (np.abs(alpha[:, :-1]) > ALPHA_FLIP_MIN_DEG)
            flip = (np.sign(alpha[:, 1:]) != np.sign(alpha[:, :-1])) & big
            out["alpha_flip_frac"] = _masked_mean(flip.astype(np.float64), pair)
            inside = act & (dist < APPROACH_RADIUS_MM)
            first = np.argmax(inside, axis=1)
            y = np.asarray(rec["y_targ_mm"], np.float64) if "y_targ_mm" in rec else np.full(act.shape, np.nan)
            out["zone_entry_y_targ_mm"] = np.where(inside.any(1), y[np.arange(n), first], np.nan)
            d_entry = np.where(inside.any(1), dist[np.arange(n), first], np.nan)
            out["zone_entry_bearing_deg"] = _bearing(out["zone_entry_y_targ_mm"], d_entry)
            if "contact_perceived" in rec:
                err = np.abs(np.asarray(rec["contact_perceived"], np.float64) - rec["contact_true"])
                for j, k in enumerate(PERCEPTION_ERRORS):
                    out[k] = _masked_mean(err[..., j], act)
    for k in ("min_distance_mm", "mean_depth_mm", "out_of_contact_frac", "alpha_flip_frac", "zone_entry_y_targ_mm",
              "zone_entry_bearing_deg", *PERCEPTION_ERRORS):
        if k not in out:
            out[k] = nan.copy()
    return out


# --- cells and aggregates -------------------------------------------------------------------------------------


def _f(x):
    """A JSON/CSV-ready float: ``None`` for nan/inf."""
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def _nanmedian(x):
    x = np.asarray(x, np.float64)
    x = x[np.isfinite(x)]
    return float(np.median(x)) if len(x) else None


def _nanmean(x):
    x = np.asarray(x, np.float64)
    x = x[np.isfinite(x)]
    return float(np.mean(x)) if len(x) else None


def summarize(t: dict) -> dict:
    """The :data:`SUMMARY_COLUMNS` of a set of trials given as columns (``status``, ``y_targ_mm``, ...)."""
    status = np.asarray(t["status"])
    n = len(status)
    reached = status == trial.REACHED
    y = np.asarray(t["y_targ_mm"], np.float64)[reached]
    succ = success_rates(status, t["distance_end_mm"])
    row = {
        "trials": int(n),
        "reached": int(reached.sum()),
        "y_targ_mean_mm": _f(y.mean()) if len(y) else None,
        "y_targ_sd_mm": _f(y.std(ddof=1)) if len(y) > 1 else None,
    }
    for r in THRESHOLDS_MM:
        row[f"success_{int(r)}mm"] = _f(succ[r])
    row["moves_mean"] = _f(np.asarray(t["moves"])[reached].mean()) if reached.any() else None
    for i, s in enumerate(trial.STATUS_NAMES):
        if s in OUTCOMES:
            row[f"n_{s}"] = int(np.sum(status == i))
    nan = np.full(n, np.nan)
    row["n_toppled"] = int(np.sum(np.asarray(t.get("toppled", np.zeros(n)), bool)))
    row["closest_approach_median_mm"] = _nanmedian(t.get("min_distance_mm", nan))
    row["mean_depth_mm"] = _nanmean(t.get("mean_depth_mm", nan))
    row["alpha_flip_frac"] = _nanmean(t.get("alpha_flip_frac", nan))
    col = lambda c: np.asarray(t.get(c, nan), np.float64)[reached]  # noqa: E731
    row["zone_entry_y_targ_mean_mm"] = _nanmean(col("zone_entry_y_targ_mm"))
    row["zone_entry_bearing_mean_deg"] = _nanmean(col("zone_entry_bearing_deg"))
    row["final_bearing_mean_deg"] = _nanmean(col("final_bearing_deg"))
    for k in PERCEPTION_ERRORS:
        row[k] = _nanmean(t.get(k, nan))
    return row


def concat_trials(units) -> dict:
    """One column table of every trial of ``units``."""
    units = list(units)
    if not units:
        return {c: np.array([]) for c in TRIAL_COLUMNS}
    def col(u, c):  # a column missing from an older raw file reads as nan
        return np.asarray(u.trials[c]) if c in u.trials else np.full(len(u), np.nan)

    return {c: np.concatenate([col(u, c) for u in units]) for c in TRIAL_COLUMNS}


def _subset(t: dict, mask) -> dict:
    return {k: np.asarray(v)[mask] for k, v in t.items()}


def _value(v):
    if isinstance(v, (np.floating, float)):
        return _f(v)
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, np.str_):
        return str(v)
    return v


def _common(t: dict, col):
    vals = np.unique(np.asarray(t[col]))
    if len(vals) != 1:
        return None
    return _value(vals[0])


def cell_rows(t: dict) -> list[dict]:
    """One :data:`CELL_COLUMNS` row per (experiment, perception, object, cell keys), in first-seen order."""
    n = len(t["status"])
    rows, seen = [], {}
    for i in range(n):
        e = str(t["experiment"][i])
        key = (e, str(t["perception"][i]), str(t["object"][i])) + tuple(_value(t[k][i]) for k in CELL_KEYS[e])
        seen.setdefault(key, []).append(i)
    for key, idx in seen.items():
        sub = _subset(t, np.asarray(idx))
        row = {"experiment": key[0], "perception": key[1], "object": key[2]}
        for c in ("surface", "start", "offset_mm", "angle_deg"):
            row[c] = _common(sub, c)
        row.update(summarize(sub))
        rows.append({c: row[c] for c in CELL_COLUMNS})
    return rows


def _paper(experiment, group):
    key = {"exp1": "exp1", "exp3": "exp3"}.get(experiment) or (f"exp2_{group}" if experiment == "exp2" else None)
    return experiments.PAPER.get(key, (None, None)) if key else (None, None)


def aggregate_rows(t: dict) -> list[dict]:
    """Experiment-level rows beside the paper's figures.

    Exp 1; Exp 2 per surface and per object x surface; Exp 3; the map.
    """
    rows = []
    exps = [e for e in experiments.EXPERIMENTS if e in set(np.asarray(t["experiment"]).tolist())]
    percs = [p for p in ("oracle", "cnn") if p in set(np.asarray(t["perception"]).tolist())]
    for p in percs:
        for e in exps:
            m = (np.asarray(t["experiment"]) == e) & (np.asarray(t["perception"]) == p)
            if not m.any():
                continue
            groups = [("experiment", "all", m)]
            if e == "exp2":
                surf = np.asarray(t["surface"])
                groups = [("surface", s, m & (surf == s)) for s in experiments.SURFACES if (m & (surf == s)).any()]
                obj = np.asarray(t["object"])
                for s in experiments.SURFACES:
                    for o in dict.fromkeys(obj[m].tolist()):
                        mm = m & (surf == s) & (obj == o)
                        if mm.any():
                            groups.append(("object_surface", f"{o}/{s}", mm))
            for level, g, mm in groups:
                pm, ps = _paper(e, g) if level != "object_surface" else (None, None)
                row = {"experiment": e, "perception": p, "level": level, "group": g, **summarize(_subset(t, mm)),
                       "paper_y_targ_mean_mm": pm, "paper_y_targ_sd_mm": ps}
                rows.append({c: row[c] for c in AGGREGATE_COLUMNS})
    return rows


def trial_rows(t: dict) -> list[dict]:
    """:data:`TRIAL_COLUMNS` rows; ``y_targ_mm`` only for reached trials, status by name."""
    rows = []
    for i in range(len(t["status"])):
        row = {c: _value(np.asarray(t[c])[i]) for c in TRIAL_COLUMNS}
        row["status"] = trial.STATUS_NAMES[int(t["status"][i])]
        row["toppled"] = bool(t["toppled"][i])
        row["trial"] = int(t["trial"][i])
        row["moves"] = int(t["moves"][i])
        if row["status"] != "reached":
            row["y_targ_mm"] = None
        rows.append(row)
    return rows


# --- files ----------------------------------------------------------------------------------------------------


def csv_text(rows: list[dict], columns) -> str:
    """CSV with a header; ``None`` as an empty field, floats at full precision (``repr``), so it round-trips."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for r in rows:
        w.writerow(["" if r[c] is None else (repr(r[c]) if isinstance(r[c], float) else r[c]) for c in columns])
    return buf.getvalue()


def write_csv(path, rows, columns) -> None:
    results._atomic_write_bytes(Path(path), csv_text(rows, columns).encode())


def read_csv(path) -> list[dict]:
    """Rows of a CSV written by :func:`write_csv`, numbers parsed, empty fields ``None``."""

    def parse(v):
        if v == "":
            return None
        if v in ("True", "False"):
            return v == "True"
        try:
            return int(v)
        except ValueError:
            pass
        try:
            return float(v)
        except ValueError:
            return v

    with open(path, newline="") as fh:
        return [{k: parse(v) for k, v in r.items()} for r in csv.DictReader(fh)]


# --- report text ----------------------------------------------------------------------------------------------


def fmt_mm(m, s=None, digits=2) -> str:
    if m is None:
        return "n/a"
    return f"{m:.{digits}f} ± {s:.{digits}f}" if s is not None else f"{m:.{digits}f}"


def pct(x) -> str:
    return "n/a" if x is None else f"{100 * x:.0f} %"


def status_text(row: dict, skip=("reached",)) -> str:
    parts = [f"{s} {row[f'n_{s}']}" for s in OUTCOMES if s not in skip and row[f"n_{s}"]]
    return ", ".join(parts) if parts else "none"


def md_table(header, rows) -> str:
    out = ["| " + " | ".join(header) + " |", "| " + " | ".join("---" for _ in header) + " |"]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(out)


def summary_cells(row: dict) -> list[str]:
    return [
        f"{row['reached']}/{row['trials']}",
        fmt_mm(row["y_targ_mean_mm"], row["y_targ_sd_mm"]),
        " / ".join(pct(row[f"success_{int(r)}mm"]) for r in THRESHOLDS_MM),
        "n/a" if row["moves_mean"] is None else f"{row['moves_mean']:.0f}",
        status_text(row),
    ]


SUMMARY_HEADER = ["reached", "y_targ mm (reached)", "success 20 / 40 / 50 mm", "moves", "other outcomes"]


def _n(x, unit=" mm", digits=0):
    return "n/a" if x is None else f"{x:.{digits}f}{unit}"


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
        out.append(f"Of the {fails} failure(s): {status_text(row)}"
                   + (f"; {row['n_toppled']} objects ended toppled (tilt > {TOPPLED_DEG:.0f} deg)"
                      if row["n_toppled"] else "")
                   + ".")
    mm = status == trial.MAX_MOVES
    if mm.any():
        dmin = np.asarray(t["min_distance_mm"], np.float64)
        close = mm & (dmin < APPROACH_RADIUS_MM)
        far = mm & ~(dmin < APPROACH_RADIUS_MM)
        s = (f"Of the {int(mm.sum())} max_moves trials, {int(close.sum())} came inside the "
             f"{APPROACH_RADIUS_MM:.0f} mm approach zone (target alignment off) but never within 20 mm")
        if close.any():
            s += f" (median closest approach {_n(_nanmedian(dmin[close]))}: circling or stalled near the target)"
        if far.any():
            s += f"; {int(far.sum())} never reached the zone (median closest approach {_n(_nanmedian(dmin[far]))})"
        rm = np.asarray(t["moves"])[status == trial.REACHED]
        if len(rm):
            s += (f". Reached trials needed {np.median(rm):.0f} moves (median; max {rm.max()}) of the {max_moves} "
                  "allowed")
            if max_moves < 1.5 * np.max(rm):
                s += ", so some max_moves trials may only have been cut short"
        out.append(s + ".")
    lc = status == trial.LOST_CONTACT
    if lc.any():
        frac = _nanmean(np.asarray(t["out_of_contact_frac"])[lc])
        out.append(f"{int(lc.sum())} trial(s) lost contact ({trial.TrialConfig().lost_contact_moves} observations in a "
                   f"row without touching the object); before that, {pct(frac)} of their observations had no contact.")
    ye, be, bs = (row.get(k) for k in ("zone_entry_y_targ_mean_mm", "zone_entry_bearing_mean_deg",
                                        "final_bearing_mean_deg"))
    yf = row["y_targ_mean_mm"]
    if None not in (ye, be, bs, yf):
        # With alignment off, a straight push keeps the target's offset from the axis while its bearing grows
        # as the distance shrinks (60 -> 20 mm: about 3x), so the offset, not the bearing, says where the error arose.
        s = (f"Target off the sensor axis (reached trials, mean): {ye:.2f} mm (bearing {be:.1f} deg) on entering the "
             f"{APPROACH_RADIUS_MM:.0f} mm approach zone, where target alignment switches off, and {yf:.2f} mm "
             f"(bearing {bs:.1f} deg) at the stop: ")
        if abs(yf - ye) < OFFSET_HELD_MM:
            s += ("the offset held inside the zone (its bearing grew only because the distance shrank), so the "
                  "error was made before it, by the alignment loop")
        elif yf > ye:
            s += (f"{ye:.2f} mm of it was there before the zone (the alignment loop's) and {yf - ye:.2f} mm grew "
                  "inside it, where only tactile servoing steers (the pushed object turned the sensor)")
        else:
            s += "the error was made before the zone, by the alignment loop, and shrank inside it"
        out.append(s + ".")
    if row.get("depth_error_mm") is not None:
        errs = ", ".join(f"{row[k]:.2f}" for k in PERCEPTION_ERRORS)
        out.append(f"Perception error at the observations (mean |perceived - true| of depth mm, alpha deg, beta deg): "
                   f"{errs}; the paper's CNN test errors: {', '.join(f'{v:.2f}' for v in PAPER_CNN_MAE)}.")
    kinds = set(np.asarray(t.get("surface", [])).tolist())
    if len(kinds) == 1 and kinds != {"planar"}:
        (kind,) = kinds
        spec = surface_of(t, np.ones(n, bool), kind)
        if spec is not None:
            how = ("calibrated length" if spec.half_span_mm == scene_surfaces.DEFAULT_HALF_SPAN_MM
                   else "length set by --sheet-length")
            out.append(f"Surface: a {2 * spec.half_span_mm:.0f} mm sheet ({how}) bent to a {spec.sagitta_mm:.0f} mm "
                       f"rise, {experiments.slope_at_target_deg(spec):.1f} deg steep at the target.")
    if row["mean_depth_mm"] is not None:
        out.append(f"Mean tactile depth at the observations {row['mean_depth_mm']:.2f} mm (reference "
                   f"{REFERENCE_DEPTH_MM:.0f} mm); the contact angle alpha changed sign between consecutive moves in "
                   f"{pct(row['alpha_flip_frac'])} of moves (the tip zig-zagging across a face or corner).")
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


def _by(t, col, mask=None):
    v = np.asarray(t[col])
    m = np.ones(len(v), bool) if mask is None else mask
    return {k: m & (v == k) for k in dict.fromkeys(v[m].tolist())}


def explain_curved(t: dict) -> list:
    """Experiment 2: how each curved surface differs from the planar one, as ``[headline, [details]]`` items."""
    out = []
    surf = np.asarray(t["surface"])
    obj = np.asarray(t["object"])
    status = np.asarray(t["status"])
    rows = {s: summarize(_subset(t, surf == s)) for s in experiments.SURFACES if (surf == s).any()}
    if "planar" not in rows or len(rows) < 2:
        return out
    p = rows["planar"]
    ppl = experiments.PAPER["exp2_planar"][0]
    for s, row in rows.items():
        if s == "planar":
            continue
        pm = experiments.PAPER[f"exp2_{s}"][0]
        head = (f"**{s} vs planar**: reached {pct(row['reached'] / row['trials'])} vs "
                f"{pct(p['reached'] / p['trials'])}; y_targ {fmt_mm(row['y_targ_mean_mm'], row['y_targ_sd_mm'])} vs "
                f"{fmt_mm(p['y_targ_mean_mm'], p['y_targ_sd_mm'])} mm")
        if row["y_targ_mean_mm"] and p["y_targ_mean_mm"]:
            head += f" (ratio {row['y_targ_mean_mm'] / p['y_targ_mean_mm']:.1f}; the paper's {pm / ppl:.1f})"
        details = [f"Failures {status_text(row)} vs {status_text(p)}; toppled {row['n_toppled']} vs {p['n_toppled']}; "
                   f"zig-zag in {pct(row['alpha_flip_frac'])} vs {pct(p['alpha_flip_frac'])} of moves; mean depth "
                   f"{_n(row['mean_depth_mm'], ' mm', 2)} vs {_n(p['mean_depth_mm'], ' mm', 2)}."]
        objs = list(dict.fromkeys(obj[surf == s].tolist()))
        rate = {o: float(np.mean(status[(surf == s) & (obj == o)] == trial.REACHED)) for o in objs}
        if objs:
            o = min(objs, key=lambda k: rate[k])
            ro = summarize(_subset(t, (surf == s) & (obj == o)))
            rp = summarize(_subset(t, (surf == "planar") & (obj == o)))
            details.append(f"Weakest object here: {o}, {ro['reached']}/{ro['trials']} reached (planar "
                           f"{rp['reached']}/{rp['trials']}); failures {status_text(ro)}; median closest approach "
                           f"{_n(ro['closest_approach_median_mm'])}.")
        details.append(surface_note(t, s))
        out.append([head + ".", details])
    if "circle" in set(obj.tolist()):
        parts = []
        for s in rows:
            rc = summarize(_subset(t, (obj == "circle") & (surf == s)))
            parts.append(f"{s} {rc['reached']}/{rc['trials']} reached, "
                         f"y_targ {fmt_mm(rc['y_targ_mean_mm'], rc['y_targ_sd_mm'])} mm")
        out.append(["**The circle**, the paper's weakest shape on the curved surfaces (no point of its perimeter "
                    "meets every controller goal once the centre of friction is off the axis): "
                    + "; ".join(parts) + ".", []])
    return out


def surface_of(t: dict, on, kind: str):
    """The ``SurfaceSpec`` of the trials ``on`` surface ``kind``, from their sheet columns (the default sheet where
    the raw files predate them); None if those trials ran on sheets of more than one shape."""
    shapes = {(float(a), float(b)) for a, b in zip(np.asarray(t.get("sheet_length_mm", []), np.float64)[on],
                                                     np.asarray(t.get("sheet_rise_mm", []), np.float64)[on])
              if np.isfinite(a) and np.isfinite(b)}
    if not shapes:
        return scene_surfaces.surface_spec(kind)
    if len(shapes) > 1:
        return None
    (length, rise), = shapes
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
        r = summarize(_subset(t, on & (start == st)))
        if r["trials"]:
            parts.append(f"{st} {fmt_mm(r['y_targ_mean_mm'])} mm")
    calibrated = spec.half_span_mm == scene_surfaces.DEFAULT_HALF_SPAN_MM
    rise = "the paper's rise" if spec.sagitta_mm == scene_surfaces.PAPER_SAGITTA_MM else "set by --sheet-rise"
    return (f"The surface is a {2 * spec.half_span_mm:.0f} mm sheet bent into an arc of radius {spec.radius_mm:.0f} mm "
            f"that rises {spec.sagitta_mm:.0f} mm ({rise}), {slope:.1f} deg steep at the target"
            + ("" if calibrated else " (sheet length set by --sheet-length)") + ". "
            + ("The paper does not give the sheet's length: it is calibrated, the length at which Table 1's gains give "
               "the real robot's convex and concave means (`benchmarks/sheet_calibration.py`; `benchmarks/RESULTS.md`, "
               "*The bent sheet's length, calibrated*). " if calibrated else "")
            + f"By start: {', '.join(parts) or 'n/a'}. The diagonal approaches (starts 1 and 3) cross that slope near "
            "the target, and the error grows with it: on the 600 mm sheet assumed before the calibration, Table 1's "
            "gains gave 9.0-9.4 mm convex and 6.0-6.4 mm concave (`benchmarks/RESULTS.md`, *The curved surfaces "
            "against the bent sheet's length*).")


def explain_facets(t: dict) -> list:
    """Round shapes modelled as polygons against the rest: zig-zag and reach rate, as ``[headline, [details]]``.

    A round section given as a many-sided polygon (:func:`round_sides`; a
    ``Cylinder`` part is smooth instead) makes the tip jump across its vertices,
    and the alpha servo turns the sensor with each jump.
    """
    obj = np.asarray(t["object"])
    names = list(dict.fromkeys(obj.tolist()))
    sides = {o: round_sides(scene_objects.BUILTIN_OBJECTS[o]) for o in names if o in scene_objects.BUILTIN_OBJECTS}
    round_ = [o for o, n in sides.items() if n]
    other = [o for o, n in sides.items() if not n]
    if not round_ or not other:
        return []
    flips = np.asarray(t["alpha_flip_frac"], np.float64)
    reached = np.asarray(t["status"]) == trial.REACHED
    groups = {k: np.isin(obj, v) for k, v in (("round", round_), ("other", other))}
    z = {k: _nanmean(flips[m]) for k, m in groups.items()}
    r = {k: float(reached[m].mean()) for k, m in groups.items()}
    head = (f"**Faceted round shapes** ({', '.join(f'{o} ({sides[o]}-gon)' for o in round_)}): zig-zag in "
            f"{pct(z['round'])} of moves, {pct(r['round'])} reached; the other objects ({', '.join(other)}): "
            f"{pct(z['other'])}, {pct(r['other'])} reached")
    if not z["round"] > max(ROUND_ZIGZAG_RATIO * z["other"], ROUND_ZIGZAG_MIN):
        return [[head + ".", ["Here the round shapes zig-zag no more than the others: the perceived angle does not "
                              "jump at their vertices (the CNN reads a gel-smoothed image of each vertex; the oracle "
                              "reports the facet's normal, which jumps)."]]]
    kp_alpha = float(experiments.gains_for("exp2").kp[3])
    detail = ("These round sections are polygons (a cylinder part would be smooth). At each vertex the perceived "
              f"contact angle jumps by the polygon's exterior angle, and the alpha servo (Kp {kp_alpha:g}) turns "
              "the sensor by most of that jump, onto the neighbouring face. The result is a move-by-move "
              "oscillation that target alignment amplifies. A real cylinder's angle changes smoothly. `benchmarks/gain_sweep.py` "
              "measures the effect of the alpha gains (docs/reproduce.md, *Known gaps*).")
    return [[head + ".", [detail]]]


def explain_irregular(t: dict) -> list:
    """Experiment 3, object by object (size, parts, outcomes), as ``[headline, []]`` items."""
    out = []
    for o, m in _by(t, "object").items():
        row = summarize(_subset(t, m))
        spec = scene_objects.BUILTIN_OBJECTS.get(o)
        s = f"**{o}**"
        if spec:
            h = max(p.z_max_mm for p in spec.parts)
            w = float(np.ptp(scene_objects.object_outline_mm(spec), axis=0).min())
            s += f" ({h:.0f} mm tall, {w:.0f} mm narrowest width, {len(spec.parts)} part(s))"
        s += (f": {row['reached']}/{row['trials']} reached, "
              f"y_targ {fmt_mm(row['y_targ_mean_mm'], row['y_targ_sd_mm'])} mm; failures {status_text(row)}")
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
        out.append(f"y_targ over the reached points: median {np.median(y):.2f} mm, "
                   f"range {y.min():.2f}-{y.max():.2f} mm.")
    lim = 0.5 * np.max(np.abs(off)) if len(off) else 0
    parts = []
    for name, m in ((f"|offset| <= {lim:.0f} mm", np.abs(off) <= lim), (f"|offset| > {lim:.0f} mm", np.abs(off) > lim),
                    ("angle < 0", ang < 0), ("angle = 0", ang == 0), ("angle > 0", ang > 0)):
        if m.any():
            parts.append(f"{name}: {pct(ok[m].mean())} reached")
    out.append("By region: " + "; ".join(parts) + ".")
    return out


def notes_section(notes_text: str | None) -> str:
    head = "## Analysis notes (hand-written)\n\n"
    if notes_text:
        return head + notes_text.strip() + "\n"
    return head + ("<!-- LEAD: extend here. This section is the verbatim content of `--notes FILE` (default "
                   "DIR/notes.md); everything else in this report is generated from the numbers. -->\n\n"
                   "_No hand-written notes yet: write them into `notes.md` in this folder and re-render with "
                   "`mjx-push reproduce --report-only --out DIR`._\n")


DEFINITIONS = f"""\
- **y_targ**: the target's lateral distance from the sensor's central axis in the pushing plane when the
  trial ends, i.e. |y| of the target in the sensor frame (the paper's accuracy measure; the target's height
  above or below the tip centre is not part of it). Mean ± sd (ddof = 1) over *reached* trials only; failed trials are counted, never averaged in.
- **reached**: the tip centre came within 20 mm of the target in the pushing plane (the paper's stop rule); other outcomes:
  `max_moves` (move budget spent), `lost_contact` ({trial.TrialConfig().lost_contact_moves} observations in a row
  without contact), `left_surface` (object off the foam, lifted, or toppled past {TOPPLED_DEG:.0f} deg), `diverged`.
- **success at r mm** (20 / 40 mm: Hermans et al.; 50 mm: Krivic et al.): fraction of trials that ended still
  pushing the object (`reached` or `max_moves`) with the distance from the tip centre to the target after the
  last move <= r. At 20 mm this is the reached rate.
- **moves**: mean push moves (one ~5 mm tap cycle each) of the reached trials.
- **closest approach**: the smallest tip-to-target distance during a trial (median over trials).
- **zig-zag**: fraction of consecutive moves where the contact angle alpha changed sign
  (both |alpha| > {ALPHA_FLIP_MIN_DEG:.0f} deg).
"""


# --- the whole report -----------------------------------------------------------------------------------------

PERCEPTION_TITLES = {"oracle": "oracle perception (true contact pose + the paper's CNN error)",
                     "cnn": "CNN perception (rendered TacTip image -> shipped pose CNN)"}
FULL_RUN_HINT = "mjx-push reproduce --experiment all --out DIR"


def _runs_table(units) -> str:
    rows = []
    for u in units:
        m = u.meta
        w = m.get("wall_s", {})
        rows.append([m["perception"], m["experiment"], m["object"], len(u), m.get("trials_per_cell", ""),
                     m.get("max_moves", ""), m.get("seed", ""), m.get("device", ""),
                     " / ".join(f"{w[k]:.0f}" if isinstance(w.get(k), (int, float)) else "-"
                                for k in ("setup", "compile", "run")),
                     "quick" if m.get("quick") else "full", _schedule(m)])
    return md_table(["perception", "experiment", "object", "trials", "per cell", "max moves", "seed", "device",
                     "batch setup / compile / run (s)", "mode", "schedule"], rows)


#: The physics every documented figure used (``scenario.Physics()``'s speed settings): a run with others says so.
DEFAULT_PHYSICS = {k: getattr(Physics(), k) for k in ("timestep_s", "iterations", "ls_iterations")}


def _schedule(meta: dict) -> str:
    """How a batch ran: fixed chunks, or a refilling pool and its use of the slot-moves; in one program for every
    object (``--one-program``); with speed settings other than the default physics."""
    if meta.get("pool_slots"):
        st = meta.get("pool_stats") or {}
        use = f", {st['utilisation'] * 100:.0f} % used" if "utilisation" in st else ""
        how = f"pool of {meta['pool_slots']}{use}"
    else:
        how = f"chunks of {meta['chunk']}" if meta.get("chunk") else "-"
    if meta.get("one_program"):
        how += "; one program for all objects"
    ph = {**DEFAULT_PHYSICS, **{k: v for k, v in (meta.get("physics") or {}).items() if k in DEFAULT_PHYSICS}}
    if ph != DEFAULT_PHYSICS:
        how += f"; physics {ph['timestep_s'] * 1000:g} ms, Newton {ph['iterations']}/{ph['ls_iterations']}"
    return how


def _summary_table(aggs) -> str:
    rows = []
    for a in aggs:
        if a["level"] == "object_surface":
            continue
        paper = fmt_mm(a["paper_y_targ_mean_mm"], a["paper_y_targ_sd_mm"]) if a["paper_y_targ_mean_mm"] else "-"
        rows.append([a["perception"], a["experiment"], a["group"], *summary_cells(a)[:2], paper, *summary_cells(a)[2:]])
    return md_table(["perception", "experiment", "group", "reached", "y_targ mm (ours)", "y_targ mm (paper)",
                     "success 20 / 40 / 50 mm", "moves", "other outcomes"], rows)


def _cell_table(cells, keys) -> str:
    return md_table([*keys, *SUMMARY_HEADER], [[("-" if c[k] is None else c[k]) for k in keys] + summary_cells(c)
                                                for c in cells])


def write_report(out_dir, units: list, notes_text: str | None = None, command: str | None = None,
                 skipped=(), generated: str | None = None, figure_executor=None) -> dict:
    """Write results.json, the CSVs, the PNGs and report.md for ``units``; returns the results.json content.

    ``figure_executor``: a ``concurrent.futures`` executor (processes, already started) that draws the figures
    side by side while this process writes the tables; None draws them here, one after the other."""
    import datetime

    from mjx_push import figures

    pending = []

    def draw(fn, *args, **kw):
        if figure_executor is None:
            fn(*args, **kw)
        else:
            pending.append(figure_executor.submit(fn, *args, **kw))

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    generated = generated or datetime.datetime.now().astimezone().isoformat(timespec="seconds")
    t = concat_trials(units)
    cells, aggs, trows = cell_rows(t), aggregate_rows(t), trial_rows(t)
    percs = [p for p in ("oracle", "cnn") if any(u.meta["perception"] == p for u in units)]
    figs: dict[str, str] = {}
    for p in percs:
        sel = lambda e: [u for u in units if u.meta["perception"] == p and u.meta["experiment"] == e]  # noqa: E731
        suffix = f" ({p})"
        for u in sel("exp1")[:1]:
            if u.records:
                figs[f"{p}_exp1"] = f"fig9_exp1_{p}.png"
                draw(figures.fig9, out / figs[f"{p}_exp1"], u, title_suffix=suffix)
        if sel("exp2") and all(u.records for u in sel("exp2")):
            figs[f"{p}_exp2"] = f"fig10_exp2_{p}.png"
            draw(figures.fig10, out / figs[f"{p}_exp2"], sel("exp2"), title_suffix=suffix)
        if sel("exp3") and all(u.records for u in sel("exp3")):
            figs[f"{p}_exp3"] = f"fig11_exp3_{p}.png"
            draw(figures.fig11, out / figs[f"{p}_exp3"], sel("exp3"), title_suffix=suffix)
        for u in sel("map")[:1]:
            figs[f"{p}_map"] = f"map_{p}.png"
            draw(figures.robustness_map, out / figs[f"{p}_map"], u, title_suffix=suffix)
    doc = {
        "generated": generated,
        "command": command,
        "definitions": {
            "y_targ_mm": "lateral distance of the target from the sensor's central axis in the pushing plane "
                         "(|y| of the target in the sensor frame) at the end; "
                         "statistics over reached trials",
            "distance_end_mm": "distance from the tip centre to the target in the pushing plane after the last move",
            "success_rmm": "fraction of trials ending reached or max_moves with distance_end_mm <= r",
            "thresholds_mm": list(THRESHOLDS_MM),
            "y_targ_sd": "ddof=1; null below 2 reached trials",
        },
        "runs": [u.meta for u in units],
        "skipped": list(skipped),
        "aggregates": aggs,
        "cells": cells,
        "trials": trows,
        "figures": figs,
    }
    results.write_json(out / "results.json", doc)
    write_csv(out / "cells.csv", cells, CELL_COLUMNS)
    write_csv(out / "aggregates.csv", aggs, AGGREGATE_COLUMNS)
    write_csv(out / "trials.csv", trows, TRIAL_COLUMNS)
    for f in pending:  # every figure drawn (a failure raises here) before report.md points at them
        f.result()
    (out / "report.md.tmp").write_text(render_markdown(units, t, cells, aggs, figs, notes_text, command, skipped,
                                                      generated))
    (out / "report.md.tmp").replace(out / "report.md")
    return doc


def _gain_changes(experiment: str, gains: dict) -> list[str]:
    """``field=value (Table 1: value)`` for every gain that differs from the experiment's Table 1 set; for a
    schedule (``near`` / ``far`` sets) each set's changes, prefixed, and the blend."""
    if "near" in gains and "far" in gains:
        near = [f"near.{c}" for c in _gain_changes(experiment, gains["near"])]
        far = [f"far.{c}" for c in _gain_changes(experiment, gains["far"])]
        if not near and not far:
            return []
        return [f"schedule (blend at {gains['blend_radius_mm']:g} mm, width {gains['blend_width_mm']:g} mm)",
                *near, *far]
    ref = experiments.gains_for(experiment).to_dict()
    out = []
    for f, v in gains.items():
        a, b = np.asarray(v, np.float64), np.asarray(ref.get(f, np.nan), np.float64)
        if a.shape != b.shape or not np.allclose(a, b, rtol=1e-5, atol=1e-7):
            fmt = lambda x: np.array2string(np.asarray(x), precision=3, separator=", ")  # noqa: E731
            out.append(f"{f}={fmt(a)} (Table 1: {fmt(b)})")
    return out


def gains_note(units) -> list[str]:
    """Report lines saying whose gains the trials ran with: Table 1's, or which units and surfaces differ and how."""
    lines, known = [], 0
    for u in units:
        g = u.meta.get("gains")
        if not g:
            continue
        known += 1
        by_surface = g if all(isinstance(v, dict) for v in g.values()) else {"all surfaces": g}
        for surface, gs in by_surface.items():
            changes = _gain_changes(u.meta["experiment"], gs)
            if changes:
                e = u.meta["experiment"]
                label = f"Exp. {e[3:]}" if e.startswith("exp") else e
                lines.append(f"> - {u.meta['perception']}, {label}, {u.meta['object']}, {surface}: " + "; ".join(changes))
    if not known:
        return []
    if not lines:
        return ["Gains: Table 1's (`Gains.paper()`) for every trial, Experiment 3's with the beta servo's kp and ki "
                "zeroed as in the paper.", ""]
    return ["> **Gains other than Table 1's** (`--gains`): the paper's figures beside ours came from its own gains.",
            *lines, ""]


def render_markdown(units, t, cells, aggs, figs, notes_text, command, skipped, generated) -> str:
    quick = any(u.meta.get("quick") for u in units)
    modes = {bool(u.meta.get("quick")) for u in units}
    L = ["# Lloyd & Lepora's pushing experiments, reproduced in MJX", ""]
    L.append(f"Generated {generated}" + (f" by `{command}`" if command else "") + ".")
    L.append("")
    if quick:
        L += ["> **Quick run.** Few trials per cell, a shorter move budget and a subset of the objects: every table "
              "and figure is produced, but the statistics are not comparable to the paper's. The full run (on a GPU, "
              f"docs/reproduce.md): `{FULL_RUN_HINT}`.", ""]
    if len(modes) > 1:
        L += ["> **Mixed runs**: this folder holds quick and full results (see *Runs*); compare rows with care.", ""]
    if skipped:
        L += ["> **Not run** (time limit): " + ", ".join(skipped) + ".", ""]
    L += gains_note(units)
    L += ["## Runs", "", "One row per (perception, experiment, object); each object's trials of all experiments ran as "
          "one vmapped batch (compile and run times are the batch's), in fixed chunks or through a pool of slots that "
          "starts the next trial as one ends (*schedule*; `mjx_push.pool`).", "", _runs_table(units), ""]
    L += ["## Summary beside the paper", "", _summary_table(aggs), ""]
    L += ["## Definitions", "", DEFINITIONS]
    percs = [p for p in ("oracle", "cnn") if any(u.meta["perception"] == p for u in units)]
    tp = np.asarray(t["perception"])
    te = np.asarray(t["experiment"])
    for p in percs:
        L += [f"## Results: {PERCEPTION_TITLES.get(p, p)}", ""]
        gaps = []
        for e in experiments.EXPERIMENTS:
            m = (tp == p) & (te == e)
            if not m.any():
                continue
            sub = _subset(t, m)
            ecells = [c for c in cells if c["perception"] == p and c["experiment"] == e]
            eaggs = [a for a in aggs if a["perception"] == p and a["experiment"] == e]
            max_moves = max(int(u.meta.get("max_moves", 0)) for u in units
                            if u.meta["perception"] == p and u.meta["experiment"] == e)
            L += [f"### {EXPERIMENT_TITLES[e]}", ""]
            if f"{p}_{e}" in figs:
                L += [f"![{e}]({figs[f'{p}_{e}']})", ""]
            if e == "exp1":
                L += [_cell_table(ecells, ["offset_mm", "angle_deg"]), ""]
                gaps += ["Experiment 1:", explain(eaggs[0], sub, max_moves, "Experiment 1")]
            elif e == "exp2":
                os_rows = [a for a in eaggs if a["level"] == "object_surface"]
                L += ["Per object and surface (all starts):", "",
                      md_table(["object / surface", *SUMMARY_HEADER],
                               [[a["group"], *summary_cells(a)] for a in os_rows]),
                      "", "<details><summary>Per object, surface and start</summary>", "",
                      _cell_table(ecells, ["object", "surface", "start"]), "", "</details>", ""]
                gaps.append("Experiment 2, per surface:")
                for a in eaggs:
                    if a["level"] == "surface":
                        gaps.append(explain(a, _subset(sub, np.asarray(sub["surface"]) == a["group"]), max_moves,
                                            f"Experiment 2, {a['group']}"))
                curved = explain_curved(sub)
                if curved:
                    gaps += ["Curved surfaces against the planar one (Experiment 2):", *curved]
                gaps += explain_facets(sub)
            elif e == "exp3":
                L += [_cell_table(ecells, ["object"]), ""]
                gaps += ["Experiment 3:", explain(eaggs[0], sub, max_moves, "Experiment 3")]
                gaps += ["Irregular objects, one by one (Experiment 3):", *explain_irregular(sub)]
                gaps += explain_facets(sub)
            elif e == "map":
                L += [f"- {x}" for x in explain_map(sub)] + [""]
        if gaps:
            L += ["### Gaps to the paper (generated from the numbers)", ""]
            for g in gaps:
                if isinstance(g, str):
                    L += ["", g, ""]
                else:
                    L.append(f"- {g[0]}")
                    L += [f"  - {d}" for d in g[1]]
            L += ["", "The paper's own explanations of its curved-surface gap (Section V): controller goals that "
                  "cannot all be met on a slope (worst for the circle), second-order curvature effects the first-order "
                  "derivative term cannot correct, and support forces that shift as an object turns (the blue square "
                  "rocking on two corners on the concave surface).", ""]
    L += [notes_section(notes_text), ""]
    L += ["## Files", "",
          "- `results.json`: runs, definitions, `aggregates`, `cells`, `trials` (the CSVs hold the same rows)",
          "- `aggregates.csv`, `cells.csv`, `trials.csv`",
          "- " + (", ".join(f"`{f}`" for f in figs.values()) or "no figures"),
          "- `raw/*.npz`: the finished trials and move records per (perception, experiment, object); "
          "`mjx-push reproduce --report-only --out DIR` re-renders this report from them", ""]
    return "\n".join(L)
