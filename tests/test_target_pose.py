"""A scenario's target object pose (``mjx_push.target_pose``): the goal against the T block's geometry, each
trial's yaw error, goal distance and coverage against hand-built poses, the summary's rates, rotational
symmetry from the footprint, and the scenario field's validation."""

import math

import numpy as np
import pytest
import shapely
from shapely import affinity

from mjx_push import api, target_pose, trial
from mjx_push.scenario import ScenarioError
from mjx_push.scenes import catalog

#: The placement's bisection puts the tip 20 mm + the 0.5 mm gap from the face to well below this (mm).
GOAL_ATOL_MM = 1e-3
#: Coverage and distances are float64 shapely / NumPy sums.
RTOL = 1e-9
T_OUTLINE = [[0, -100], [50, -100], [50, -25], [200, -25], [200, 25], [50, 25], [50, 100], [0, 100]]


def object_pose_w(y, z, heading_deg):
    """A work-frame object transform resting flat (z along work +x), +x at ``heading_deg`` in the (y, z) plane."""
    h = np.deg2rad(heading_deg)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([[0.0, np.cos(h), np.sin(h)], [0.0, -np.sin(h), np.cos(h)], [1.0, 0.0, 0.0]])
    T[:3, 3] = [0.0, y, z]
    return T


def test_rotational_symmetry_from_the_top_view():
    got = {
        n: target_pose.rotational_symmetry(catalog.BUILTIN_OBJECTS[n])
        for n in ("blue_square", "yellow_triangle", "hexagon", "mug")
    }
    assert got == {"blue_square": 4, "yellow_triangle": 3, "hexagon": 6, "mug": 1}  # the mug's handle breaks it
    assert target_pose.rotational_symmetry(api.load("push_t_cell").object) == 1


def test_goal_is_the_t_in_front_of_a_sensor_at_the_target():
    sc = api.load("push_t_cell")
    back_to_centroid = shapely.Polygon(T_OUTLINE).centroid.x  # the bar's back is at x = 0
    standoff = back_to_centroid + 20.0 + 0.5  # the tip's radius and the placement's gap
    h = math.radians(sc.target_heading_deg)
    want = [sc.target[1] + standoff * math.cos(h), sc.target[2] + standoff * math.sin(h), sc.target_heading_deg]
    np.testing.assert_allclose(target_pose.object_goal(sc), want, atol=GOAL_ATOL_MM)


def test_trial_metrics_against_hand_built_poses():
    square = catalog.BUILTIN_OBJECTS["blue_square"]  # 80 x 80 mm, 4-fold
    goal = np.array([100.0, 300.0, 30.0])
    h = math.radians(30.0)
    poses = np.stack(
        [
            object_pose_w(100, 300, 30),  # on the goal
            object_pose_w(100 + 20 * math.cos(h), 300 + 20 * math.sin(h), 120),  # 20 mm along a side, turned 90 deg
            object_pose_w(100, 300, 41),  # turned 11 deg
            np.full((4, 4), np.nan),  # diverged
        ]
    )
    rows = target_pose.trial_metrics(square, poses, goal, 4)
    assert rows[3] == {"yaw_error_deg": None, "object_goal_mm": None, "coverage": None}
    assert [r["yaw_error_deg"] for r in rows[:3]] == pytest.approx([0.0, 0.0, 11.0], abs=1e-4)
    assert [r["object_goal_mm"] for r in rows[:3]] == pytest.approx([0.0, 20.0, 0.0], abs=1e-4)
    assert rows[0]["coverage"] == pytest.approx(1.0, rel=RTOL)
    assert rows[1]["coverage"] == pytest.approx(60 * 80 / 80**2, abs=1e-6)  # 60 x 80 of 80 x 80
    turned = shapely.Polygon(np.asarray(square.parts[0].vertices_mm))
    overlap = affinity.rotate(turned, 11.0, origin=(0, 0)).intersection(turned).area / turned.area
    assert rows[2]["coverage"] == pytest.approx(overlap, abs=1e-6)


def test_summary_rates_over_all_trials_means_over_reached():
    rows = [
        {"yaw_error_deg": -3.0, "object_goal_mm": 4.0, "coverage": 0.97},
        {"yaw_error_deg": 5.0, "object_goal_mm": 8.0, "coverage": 0.92},
        {"yaw_error_deg": 40.0, "object_goal_mm": 90.0, "coverage": 0.96},
        {"yaw_error_deg": None, "object_goal_mm": None, "coverage": None},
    ]
    status = [trial.REACHED, trial.REACHED, trial.MAX_MOVES, trial.DIVERGED]
    s = target_pose.summarize(rows, status, np.array([1.0, 2.0, 3.0]), 1)
    assert s["success_rate"] == {"diffusion_policy_95": 0.5, "maniskill3_90": 0.75}  # 0.97, 0.96; and 0.92
    assert (s["yaw_error_abs_mean_deg"], s["object_goal_mean_mm"]) == (4.0, 6.0)
    assert s["coverage_mean"] == pytest.approx(0.945, rel=RTOL)
    assert s["yaw_error_abs_sd_deg"] == pytest.approx(math.sqrt(2.0), rel=RTOL)
    none = target_pose.summarize(rows[3:], status[3:], np.zeros(3), 1)
    assert none["yaw_error_abs_mean_deg"] is None and none["success_rate"]["maniskill3_90"] == 0.0
    assert "n/a" in target_pose.format_scores(none)


def test_scenario_field():
    assert api.load("quick_push").target_heading_deg is None
    with pytest.raises(ScenarioError, match=r"target_heading_deg: must be in \[-180, 180\], got 200"):
        api.make_scenario(object="blue_square", target_heading_deg=200)
    sc = api.load("quick_push")
    trials, summary = [{"trial": 0}], {"trials": 1}
    assert target_pose.scored(sc, {}, trials, summary) == (trials, summary)  # no target heading: unchanged
