"""Final-pose metrics (``mjx_push.pose_metrics``): the yaw error against headings built by hand and the trial
records' own heading formula, and Push-T's coverage against analytic overlaps."""

from pathlib import Path

import numpy as np
import pytest

from mjx_push import pose_metrics
from mjx_push.scenes import catalog
from mjx_push.scenes.object_files import object_from_mapping

EXAMPLES = Path(__file__).resolve().parents[1] / "scenes" / "examples"
#: Shapely's overlap of polygons against the analytic area (float64 sums).
AREA_RTOL = 1e-9


def object_pose_w(y, z, heading_deg, tilt_deg=0.0):
    """A work-frame object transform: origin at work (0, y, z), z axis up (work +x) tilted about the heading
    direction by ``tilt_deg``, +x axis at ``heading_deg`` from work +y towards work +z."""
    h = np.deg2rad(heading_deg)
    x_axis = np.array([0.0, np.cos(h), np.sin(h)])
    z_axis = np.array([1.0, 0.0, 0.0])
    t = np.deg2rad(tilt_deg)
    y_axis = np.cross(z_axis, x_axis)
    z_axis = np.cos(t) * z_axis + np.sin(t) * y_axis  # roll about the object's x axis keeps the heading
    y_axis = np.cross(z_axis, x_axis)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([x_axis, y_axis, z_axis])
    T[:3, 3] = [0.0, y, z]
    return T


def test_heading_and_yaw_error():
    T = np.stack([object_pose_w(0, 0, h, tilt) for h, tilt in [(90, 0), (-170, 5), (10, -8), (135, 0)]])
    np.testing.assert_allclose(pose_metrics.object_heading_deg(T), [90, -170, 10, 135], atol=1e-9)
    np.testing.assert_allclose(pose_metrics.yaw_error_deg(T, 90), [0, 100, -80, 45], atol=1e-9)
    np.testing.assert_allclose(pose_metrics.yaw_error_deg(T, 90, symmetry=4), [0, 10, 10, -45], atol=1e-9)
    with pytest.raises(ValueError, match="symmetry: must be an integer >= 1"):
        pose_metrics.yaw_error_deg(T, 0, symmetry=0)


def test_coverage_against_analytic_overlaps():
    square = catalog.BUILTIN_OBJECTS["blue_square"]  # 80 x 80 mm
    assert pose_metrics.coverage(square, (10, 20, 90), (10, 20, 90)) == pytest.approx(1.0, rel=AREA_RTOL)
    assert pose_metrics.coverage(square, (10, 20, 0), (10, 20, 90)) == pytest.approx(1.0, rel=AREA_RTOL)  # 4-fold
    # shifted by 20 mm along a side: the overlap is 60 x 80 of 80 x 80
    assert pose_metrics.coverage(square, (30, 20, 90), (10, 20, 90)) == pytest.approx(0.75, rel=AREA_RTOL)
    t = object_from_mapping("objects/t_block.yaml", EXAMPLES)
    # The T (bar x in [-b, -b + 50], |y| <= 100; stem x in [-b + 50, -b + 200], |y| <= 25) turned 180 deg about
    # its origin: each pair of pieces overlaps over their shared x range times the narrower width.
    b = -float(np.asarray(t.parts[0].vertices_mm)[:, 0].min())
    bar, stem = (-b, -b + 50), (-b + 50, -b + 200)
    turned = {"bar": (b - 50, b), "stem": (b - 200, b - 50)}
    shared = lambda u, v: max(0.0, min(u[1], v[1]) - max(u[0], v[0]))  # noqa: E731
    overlap = (
        shared(bar, turned["bar"]) * 200
        + shared(bar, turned["stem"]) * 50
        + shared(stem, turned["bar"]) * 50
        + shared(stem, turned["stem"]) * 50
    )
    want = overlap / (200 * 50 + 150 * 50)
    assert pose_metrics.coverage(t, (0, 0, 180), (0, 0, 0)) == pytest.approx(want, rel=AREA_RTOL)
