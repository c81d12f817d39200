"""The tip keeps its height above the surface (the paper's known-surface assumption), checked against the exact arc."""

import jax.numpy as jnp
import numpy as np
import pytest

from mjx_push import frames, surface_follow
from mjx_push.scenes import surfaces

#: The heightfield against the exact arc: float32 data plus the 12.5 mm chord (surfaces.max_hfield_chord_error_mm).
HFIELD_TOL_MM = 0.05


def _height_b(kind, static, xp):
    return surface_follow.height_fn(xp, xp.asarray(surfaces.hfield_data(kind)), static)


@pytest.mark.parametrize("kind", surfaces.SURFACE_KINDS)
def test_height_matches_the_exact_surface(blue_scene, kind):
    """Bilinear heightfield reads (NumPy and jax.numpy) agree with surfaces.surface_x_w_mm across the field."""
    rng = np.random.default_rng(1)
    y_w, z_w = rng.uniform(-290, 490, 300), rng.uniform(-190, 590, 300)
    top_w = np.stack([surfaces.surface_x_w_mm(kind, y_w, z_w), y_w, z_w], -1)
    top_b = frames.work_point_to_base_np(top_w)
    for xp in (np, jnp):
        h = np.asarray(_height_b(kind, blue_scene.static, xp)(xp.asarray(top_b[:, 0]), xp.asarray(top_b[:, 1])))
        np.testing.assert_allclose(h, top_b[:, 2], atol=HFIELD_TOL_MM)


def test_height_holds_the_edge_value_outside_the_field(blue_scene):
    x0, x1, y0, y1 = blue_scene.static.surface_bounds_mm
    h = _height_b("concave", blue_scene.static, np)
    assert h(x0 - 500.0, y0 - 500.0) == pytest.approx(h(x0, y0))
    assert h(x1 + 500.0, (y0 + y1) / 2) == pytest.approx(h(x1, (y0 + y1) / 2))


def test_hold_clearance_moves_only_the_height(blue_scene):
    h = _height_b("convex", blue_scene.static, np)
    T = np.asarray(frames.work_pose_to_base_matrix(jnp.asarray([30.0, 50.0, 300.0, 20.0, -8.0, 3.0])), np.float64)
    held = surface_follow.hold_clearance(T, 25.0, h)
    assert surface_follow.clearance_mm(held, h) == pytest.approx(25.0, abs=1e-9)
    np.testing.assert_array_equal(held[:3, :3], T[:3, :3])
    np.testing.assert_array_equal(held[:2, 3], T[:2, 3])


def test_holder_keeps_the_start_clearance(blue_scene):
    """holder(...) maps any command to the start pose's clearance above the surface, the rest of it untouched."""
    data = surfaces.hfield_data("concave")
    h = surface_follow.height_fn(np, data, blue_scene.static)
    pose = lambda *p: np.asarray(frames.work_pose_to_base_matrix(jnp.asarray(p)), np.float64)  # noqa: E731
    T_start = pose(60.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    hold = surface_follow.holder(np, data, blue_scene.static, T_start)
    T = pose(10.0, 120.0, 350.0, 15.0, 5.0, 0.0)
    held = hold(T)
    assert surface_follow.clearance_mm(held, h) == pytest.approx(surface_follow.clearance_mm(T_start, h), abs=1e-9)
    assert surface_follow.clearance_mm(T, h) != pytest.approx(surface_follow.clearance_mm(T_start, h), abs=1.0)
    np.testing.assert_array_equal(held[:3, :3], T[:3, :3])
    np.testing.assert_array_equal(held[:2, 3], T[:2, 3])
