"""Per-trial diagnostics and per-cell / per-experiment statistics of finished trials (NumPy, no simulation).

Definitions (also written into every report: :data:`mjx_push.reproduce.explain.DEFINITIONS`):

* ``y_targ``: the target's lateral distance from the sensor's central axis in the pushing plane when the trial
  ends (the paper's accuracy measure); mean and sd (``ddof=1``, so ``None`` below 2 trials) over **reached**
  trials only.
* ``distance_end_mm``: the distance (in the pushing plane) from the tip centre to the target after the trial's
  last move, the quantity the 20 mm stop rule tests.
* success at ``r`` mm: the fraction of a cell's trials that ended with the tip still pushing the object (status
  ``reached`` or ``max_moves``) and ``distance_end_mm <= r``. 20 and 40 mm are Hermans et al.'s two levels,
  50 mm Krivic et al.'s (the paper's Section V).
* moves to target: mean number of push moves of the reached trials.
"""

from __future__ import annotations

import math

import numpy as np

from mjx_push import experiments, paper, trial

#: Success thresholds (mm): Hermans et al. (20, 40), Krivic et al. (50).
THRESHOLDS_MM = (20.0, 40.0, 50.0)


#: Statuses whose trials still had the object in front of the tip at the end.
PUSHING_STATUSES = (trial.REACHED, trial.MAX_MOVES)


#: Outcome statuses (``running`` never survives a finished trial).
OUTCOMES = trial.STATUS_NAMES[1:]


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


#: Columns of a trial row (results.json "trials", trials.csv), in order.
TRIAL_COLUMNS = (
    "experiment",
    "perception",
    "object",
    "surface",
    "start",
    "placement",
    "offset_mm",
    "angle_deg",
    "yaw_deg",
    "trial",
    "status",
    "y_targ_mm",
    "distance_end_mm",
    "moves",
    "min_distance_mm",
    "mean_depth_mm",
    "out_of_contact_frac",
    "alpha_flip_frac",
    "zone_entry_y_targ_mm",
    "zone_entry_bearing_deg",
    "final_bearing_deg",
    "final_tilt_deg",
    "toppled",
    "object_target_mm",
    "depth_error_mm",
    "alpha_error_deg",
    "beta_error_deg",
    "sheet_length_mm",
    "sheet_rise_mm",
)


#: Columns of a cell / aggregate row (results.json "cells" and "aggregates", cells.csv, aggregates.csv).
SUMMARY_COLUMNS = (
    "trials",
    "reached",
    "y_targ_mean_mm",
    "y_targ_sd_mm",
    *(f"success_{int(r)}mm" for r in THRESHOLDS_MM),
    "moves_mean",
    *(f"n_{s}" for s in OUTCOMES),
    "n_toppled",
    "closest_approach_median_mm",
    "mean_depth_mm",
    "alpha_flip_frac",
    "zone_entry_y_targ_mean_mm",
    "zone_entry_bearing_mean_deg",
    "final_bearing_mean_deg",
    "depth_error_mm",
    "alpha_error_deg",
    "beta_error_deg",
)


CELL_COLUMNS = ("experiment", "perception", "object", "surface", "start", "offset_mm", "angle_deg", *SUMMARY_COLUMNS)


AGGREGATE_COLUMNS = (
    "experiment",
    "perception",
    "level",
    "group",
    *SUMMARY_COLUMNS,
    "paper_y_targ_mean_mm",
    "paper_y_targ_sd_mm",
)


PERCEPTION_ERRORS = ("depth_error_mm", "alpha_error_deg", "beta_error_deg")


#: A change of the target's offset from the sensor axis inside the approach zone below this (mm) counts as held.
OFFSET_HELD_MM = 0.5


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
    return {
        float(r): (float(success_mask(status, distance_end_mm, r).mean()) if n else float("nan")) for r in thresholds
    }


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


def _bearing(y_targ_mm, distance_mm):
    """Angle (deg) of the target off the sensor axis: ``asin(y_targ / distance)``."""
    with np.errstate(invalid="ignore", divide="ignore"):
        r = np.asarray(y_targ_mm, np.float64) / np.asarray(distance_mm, np.float64)
        return np.rad2deg(np.arcsin(np.clip(r, 0.0, 1.0)))


def _record_diagnostics(rec: dict, n: int) -> dict:
    """The per-move records' part of :func:`trial_diagnostics`."""
    out = {}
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
        inside = act & (dist < paper.APPROACH_RADIUS_MM)
        first = np.argmax(inside, axis=1)
        y = np.asarray(rec["y_targ_mm"], np.float64) if "y_targ_mm" in rec else np.full(act.shape, np.nan)
        out["zone_entry_y_targ_mm"] = np.where(inside.any(1), y[np.arange(n), first], np.nan)
        d_entry = np.where(inside.any(1), dist[np.arange(n), first], np.nan)
        out["zone_entry_bearing_deg"] = _bearing(out["zone_entry_y_targ_mm"], d_entry)
        if "contact_perceived" in rec:
            err = np.abs(np.asarray(rec["contact_perceived"], np.float64) - rec["contact_true"])
            for j, k in enumerate(PERCEPTION_ERRORS):
                out[k] = _masked_mean(err[..., j], act)
    return out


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
        out.update(_record_diagnostics(rec, n))
    for k in (
        "min_distance_mm",
        "mean_depth_mm",
        "out_of_contact_frac",
        "alpha_flip_frac",
        "zone_entry_y_targ_mm",
        "zone_entry_bearing_deg",
        *PERCEPTION_ERRORS,
    ):
        if k not in out:
            out[k] = nan.copy()
    return out


def _f(x):
    """A JSON/CSV-ready float: ``None`` for nan/inf."""
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def nanmedian(x):
    x = np.asarray(x, np.float64)
    x = x[np.isfinite(x)]
    return float(np.median(x)) if len(x) else None


def nanmean(x):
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
    row["closest_approach_median_mm"] = nanmedian(t.get("min_distance_mm", nan))
    row["mean_depth_mm"] = nanmean(t.get("mean_depth_mm", nan))
    row["alpha_flip_frac"] = nanmean(t.get("alpha_flip_frac", nan))
    col = lambda c: np.asarray(t.get(c, nan), np.float64)[reached]  # noqa: E731
    row["zone_entry_y_targ_mean_mm"] = nanmean(col("zone_entry_y_targ_mm"))
    row["zone_entry_bearing_mean_deg"] = nanmean(col("zone_entry_bearing_deg"))
    row["final_bearing_mean_deg"] = nanmean(col("final_bearing_deg"))
    for k in PERCEPTION_ERRORS:
        row[k] = nanmean(t.get(k, nan))
    return row


def concat_trials(units) -> dict:
    """One column table of every trial of ``units``."""
    units = list(units)
    if not units:
        return {c: np.array([]) for c in TRIAL_COLUMNS}

    def col(u, c):  # a column missing from an older raw file reads as nan
        return np.asarray(u.trials[c]) if c in u.trials else np.full(len(u), np.nan)

    return {c: np.concatenate([col(u, c) for u in units]) for c in TRIAL_COLUMNS}


def subset(t: dict, mask) -> dict:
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
        sub = subset(t, np.asarray(idx))
        row = {"experiment": key[0], "perception": key[1], "object": key[2]}
        for c in ("surface", "start", "offset_mm", "angle_deg"):
            row[c] = _common(sub, c)
        row.update(summarize(sub))
        rows.append({c: row[c] for c in CELL_COLUMNS})
    return rows


def _paper(experiment, group):
    key = {"exp1": "exp1", "exp3": "exp3"}.get(experiment) or (f"exp2_{group}" if experiment == "exp2" else None)
    return paper.RESULTS_MM.get(key, (None, None)) if key else (None, None)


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
                row = {
                    "experiment": e,
                    "perception": p,
                    "level": level,
                    "group": g,
                    **summarize(subset(t, mm)),
                    "paper_y_targ_mean_mm": pm,
                    "paper_y_targ_sd_mm": ps,
                }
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
