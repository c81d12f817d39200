"""A scenario's target object pose (``target_heading_deg``) and how close each trial's final object pose comes.

The paper's target is the sensor's: ``y_targ`` is the sensor's distance from it when the controller stops, with
the object still in front of the tip. Push-T scores the object's pose instead. Given a target heading, the
object's goal is where the scenario's placement (contact offset and angle 0) puts the object in front of a
sensor standing at the target, turned to that heading: for the T block pushed on its bar, its footprint
centroid 88.4 mm beyond the target along the heading. Each trial then gets the final object yaw error, the
object's distance from its goal and Push-T's coverage of the goal footprint (:mod:`mjx_push.pose_metrics`).
"""

from __future__ import annotations

import numpy as np
import shapely
from shapely import affinity

from mjx_push import placement, pose_metrics, randomize, trial
from mjx_push.scenes import polygons

#: Rotational symmetry orders tried (a round footprint reads as the largest: its yaw error means nothing).
MAX_SYMMETRY = 12
#: A turn by ``360 / k`` deg is a symmetry when the footprint's symmetric difference with itself turned is below
#: this share of its area (a 128-gon circle passes; a 2 % off-square rectangle does not).
SYMMETRY_AREA_RTOL = 1e-3
#: Push-T's success thresholds on coverage, by benchmark.
SUCCESS_COVERAGE = {
    "diffusion_policy_95": pose_metrics.DIFFUSION_POLICY_COVERAGE,
    "maniskill3_90": pose_metrics.MANISKILL_COVERAGE,
}


def rotational_symmetry(spec) -> int:
    """The largest ``k <= MAX_SYMMETRY`` for which turning the object seen from above (every part) by ``360 / k``
    deg about its origin leaves it the same (a square: 4, the T block and a mug with its handle: 1)."""
    fp = shapely.union_all([polygons.part_polygon(p) for p in spec.parts])
    for k in range(MAX_SYMMETRY, 1, -1):
        turned = affinity.rotate(fp, 360.0 / k, origin=(0, 0))
        if shapely.symmetric_difference(fp, turned).area < SYMMETRY_AREA_RTOL * fp.area:
            return k
    return 1


def object_goal(sc) -> np.ndarray:
    """``(y_mm, z_mm, heading_deg)`` of the object's goal for scenario ``sc`` (which has a target heading): the
    object placed in front of a sensor at the target as at the start (offset and angle 0), turned to the heading."""
    surface = sc.surface_spec
    T_BS = randomize.start_matrix(sc.start, surface)
    _, T_BO = placement.place_object(T_BS, sc.object, surface, placement.Placement(sc.placement))
    tip_obj = (np.linalg.inv(T_BO) @ np.r_[T_BS[:3, 3], 1.0])[:2]  # the tip centre in the object's frame
    h = np.deg2rad(sc.target_heading_deg)
    R = np.array([[np.cos(h), -np.sin(h)], [np.sin(h), np.cos(h)]])
    yz = np.asarray(sc.target[1:3], np.float64) - R @ tip_obj
    return np.array([yz[0], yz[1], float(sc.target_heading_deg)])


def trial_metrics(spec, T_object_w, goal, symmetry: int) -> list[dict]:
    """Per trial: the signed final yaw error (deg, wrapped by ``symmetry``), the object origin's distance from
    the goal in the surface plane (mm) and Push-T's coverage of the goal footprint; None where the pose is not
    finite (a diverged trial)."""
    T = np.asarray(T_object_w, np.float64)
    poses = pose_metrics.pose_yz_heading(T)
    yaw = pose_metrics.yaw_error_deg(T, goal[2], symmetry)
    rows = []
    for i, p in enumerate(poses):
        if not np.all(np.isfinite(T[i])):
            rows.append({"yaw_error_deg": None, "object_goal_mm": None, "coverage": None})
            continue
        rows.append(
            {
                "yaw_error_deg": round(float(yaw[i]), 4),
                "object_goal_mm": round(float(np.hypot(*(p[:2] - goal[:2]))), 4),
                "coverage": round(pose_metrics.coverage(spec, p, goal), 6),
            }
        )
    return rows


def _mean_sd(x: np.ndarray) -> tuple[float | None, float | None]:
    if not len(x):
        return None, None
    return float(x.mean()), float(x.std(ddof=1)) if len(x) > 1 else 0.0


def summarize(rows: list[dict], status, goal, symmetry: int) -> dict:
    """The summary's ``target_pose`` entry: the goal, |yaw error|, goal distance and coverage over reached trials
    (as ``y_targ``), and Push-T's success rates over all trials (a trial without a final pose fails)."""
    reached = np.asarray(status) == trial.REACHED
    ok = np.array([r["coverage"] is not None for r in rows], bool)
    use = reached & ok
    yaw = np.abs([r["yaw_error_deg"] for r, u in zip(rows, use, strict=True) if u])
    dist = np.array([r["object_goal_mm"] for r, u in zip(rows, use, strict=True) if u])
    cov_all = np.array([r["coverage"] if r["coverage"] is not None else 0.0 for r in rows])
    (ym, ys), (dm, ds), (cm, cs) = _mean_sd(yaw), _mean_sd(dist), _mean_sd(cov_all[use])
    return {
        "goal_yz_heading": [round(float(v), 4) for v in goal],
        "symmetry": symmetry,
        "yaw_error_abs_mean_deg": ym,
        "yaw_error_abs_sd_deg": ys,
        "object_goal_mean_mm": dm,
        "object_goal_sd_mm": ds,
        "coverage_mean": cm,
        "coverage_sd": cs,
        "success_rate": {k: float(np.mean(cov_all > v)) if len(rows) else None for k, v in SUCCESS_COVERAGE.items()},
    }


def scenario_metrics(sc, results: dict) -> tuple[list[dict], dict] | None:
    """``(per-trial rows, summary entry)`` of a run of ``sc``, or None when ``sc`` has no target heading."""
    if sc.target_heading_deg is None:
        return None
    goal, sym = object_goal(sc), rotational_symmetry(sc.object)
    rows = trial_metrics(sc.object, results["T_object_w"], goal, sym)
    return rows, summarize(rows, results["status"], goal, sym)


def scored(sc, results: dict, trials: list[dict], summary: dict) -> tuple[list[dict], dict]:
    """``trials`` (``results.per_trial``) and ``summary`` with the target-pose scores added: each trial's
    :func:`trial_metrics` and the summary's ``target_pose``; unchanged when ``sc`` has no target heading."""
    got = scenario_metrics(sc, results)
    if got is None:
        return trials, summary
    rows, entry = got
    return [{**t, **r} for t, r in zip(trials, rows, strict=True)], {**summary, "target_pose": entry}


def format_scores(entry: dict) -> str:
    """One line of the summary's ``target_pose`` entry, for the command's output."""
    yaw, cov = entry["yaw_error_abs_mean_deg"], entry["coverage_mean"]
    rates = entry["success_rate"]
    return (
        f"|yaw error| {'n/a' if yaw is None else f'{yaw:.1f} deg'}, coverage "
        f"{'n/a' if cov is None else f'{cov * 100:.1f} %'} over reached trials; Push-T success "
        f"{rates['diffusion_policy_95'] * 100:.0f} % (> 95 %), {rates['maniskill3_90'] * 100:.0f} % (> 90 %)"
    )
