"""The example scenarios of objects of your own (the Push-T T block, an L shape, a mesh file) push their object
towards the target in ``mjx-push run`` (``run_job.run_scenario``) on the CPU, stay on it, and draw its true outline
in ``trajectories.png``; the T block's run scores its final pose against a target heading."""

import json

import matplotlib.pyplot as plt
import numpy as np
import pytest
import shapely
from shapely import affinity

from mjx_push import api, plots, pose_metrics, run_job, trial
from mjx_push.engine.options import RunOptions

#: Moves per run (~3.5 mm a move towards the target once the first sideways moves are done). The runs use fixed
#: batches (``mjx-push run --pool-slots 0``): their program compiles faster on the CPU than the pool's.
MOVES = 25
#: After MOVES moves the object is at least this much closer to the target (mm, in the surface plane).
MIN_APPROACH_MM = 30.0
#: The share of moves with the tip on the object (true contact depth > 0).
MIN_CONTACT_SHARE = 0.8
#: results.json rounds the yaw error to 1e-4 deg; the records' heading is float32.
YAW_TOL_DEG = 1e-3
SCENARIOS = {"push_t_block": 8, "l_shape": 6, "mesh_bracket": 4}  # the top view's corners: a T, an L, a rectangle


def _drawn_outline(npz, spec, k: int) -> np.ndarray:
    """The first outline ``plots.draw_trial`` draws for trial 0 of the run's records (the figure's own call)."""
    rec = {key.removeprefix("move_"): npz[key] for key in npz.files if key.startswith("move_")}
    fig, ax = plt.subplots()
    try:
        plots.draw_trial(ax, rec, 0, spec, (200, 400), every=k)
        return np.asarray(ax.patches[0].get_xy())
    finally:
        plt.close(fig)


@pytest.mark.parametrize("name", SCENARIOS)
def test_scenario_pushes_its_object_to_the_target(name, tmp_path):
    changes = {"contact_offset_mm": (0.0,), "contact_angle_deg": (0.0,), "trials": 1, "max_moves": MOVES}
    if name == "push_t_block":
        changes["target_heading_deg"] = 60.0
    sc = api.load(name, **changes)
    summary = run_job.run_scenario(sc, tmp_path, RunOptions(layout="batch", progress=False))  # --pool-slots 0
    assert summary["status_counts"]["max_moves"] + summary["status_counts"]["reached"] == 1, summary
    npz = np.load(tmp_path / "trajectories.npz")
    act = npz["move_active"][0]
    assert act.sum() == MOVES
    assert np.mean(npz["move_contact_true"][0, act, 0] > 0) > MIN_CONTACT_SHARE  # the tip stays on the object
    path = npz["move_object_pos_w"][0, act]
    d = np.linalg.norm(path[:, 1:] - np.asarray(sc.target[1:3]), axis=1)
    assert d[0] - d[-1] > MIN_APPROACH_MM, d
    assert (tmp_path / "trajectories.png").stat().st_size > 10_000
    # the figure's outline is the object's true top view (shapely's union of its parts) at the recorded pose
    xy = _drawn_outline(npz, sc.object, MOVES)
    o, h = path[0, 1:3], float(npz["move_object_heading_deg"][0, 0])
    want = shapely.union_all([shapely.Polygon(p.vertices_mm) for p in sc.object.parts])
    want = affinity.translate(affinity.rotate(want, h, origin=(0, 0)), *o)
    got = shapely.Polygon(xy)
    assert len(np.unique(np.round(xy, 6), axis=0)) == SCENARIOS[name]
    assert shapely.symmetric_difference(got, want).area < 1e-6 * want.area
    doc = json.loads((tmp_path / "results.json").read_text())
    if name != "push_t_block":
        assert "target_pose" not in doc["summary"] and "coverage" not in doc["trials"][0]
        return
    # the final yaw error against the target heading, from the records' last heading (float32)
    final = float(npz["move_object_heading_deg"][0, act][-1])
    yaw = doc["trials"][0]["yaw_error_deg"]
    assert yaw == pytest.approx(float(pose_metrics.wrap_deg(final - 60.0)), abs=YAW_TOL_DEG)
    entry = doc["summary"]["target_pose"]
    assert entry["symmetry"] == 1 and entry["goal_yz_heading"][2] == 60.0
    assert 0.0 <= doc["trials"][0]["coverage"] <= 1.0
    status = trial.STATUS_NAMES.index(doc["trials"][0]["status"])
    if status != trial.REACHED:  # means are over reached trials, as y_targ's
        assert entry["yaw_error_abs_mean_deg"] is None
    assert "Push-T success" in run_job.format_summary(doc["summary"])
