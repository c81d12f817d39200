"""Objects start just touching the tip, in the requested orientation (face, corner, random yaw)."""

import jax.numpy as jnp
import numpy as np
import pytest

from mjx_push import contact, placement, runner
from mjx_push.scenes import objects

GAP_TOL_MM = 0.05
ANGLE_TOL_DEG = 0.5


def _start(surface="planar", pose=(0, 0, 0, 0, 0, 0)):
    return runner.start_matrix(pose, surface)


@pytest.mark.parametrize("name", ["blue_square", "yellow_triangle", "circle", "mug"])
@pytest.mark.parametrize("mode", ["face", "corner", "yaw"])
def test_object_just_touches_tip(name, mode):
    spec = objects.BUILTIN_OBJECTS[name]
    T = _start()
    pl = placement.Placement(mode=mode, angle_deg=30.0 if mode == "yaw" else 0.0)
    _, T_BO = placement.place_object(T, spec, "planar", pl)
    c, n = contact.contact_pose(jnp.asarray(T, jnp.float32), jnp.asarray(T_BO, jnp.float32), contact.prism_set(spec.parts))
    assert float(c[2]) == pytest.approx(-pl.gap_mm, abs=GAP_TOL_MM)
    # The object is in front of the tip: the contact normal opposes the sensor axis.
    assert float(np.asarray(n) @ T[:3, 2]) < -0.5


def test_face_mode_is_perpendicular_and_angle_turns_it():
    spec = objects.BUILTIN_OBJECTS["blue_square"]
    T = _start()
    prisms = contact.prism_set(spec.parts)
    for angle in (-20.0, 0.0, 20.0):
        _, T_BO = placement.place_object(T, spec, "planar", placement.Placement("face", 0.0, angle))
        c, _ = contact.contact_pose(jnp.asarray(T, jnp.float32), jnp.asarray(T_BO, jnp.float32), prisms)
        assert abs(float(c[3])) == pytest.approx(abs(angle), abs=ANGLE_TOL_DEG)


def test_offset_moves_object_sideways():
    spec = objects.BUILTIN_OBJECTS["blue_square"]
    T = _start()
    _, T0 = placement.place_object(T, spec, "planar", placement.Placement("face", 0.0, 0.0))
    _, T1 = placement.place_object(T, spec, "planar", placement.Placement("face", 20.0, 0.0))
    d = T1[:3, 3] - T0[:3, 3]
    assert float(d @ T[:3, 1]) == pytest.approx(-20.0, abs=0.1)
    assert float(d @ T[:3, 2]) == pytest.approx(0.0, abs=0.1)


def test_corner_mode_points_a_vertex_at_the_tip():
    spec = objects.BUILTIN_OBJECTS["blue_square"]
    T = _start()
    _, T_BO = placement.place_object(T, spec, "planar", placement.Placement("corner"))
    outline = objects.object_outline_mm(spec)
    world = (T_BO[:3, :2] @ outline.T).T + T_BO[:3, 3]
    d = np.linalg.norm((world - T[:3, 3])[:, :2], axis=1)  # horizontal: the outline lies at the base
    assert d.min() == pytest.approx(20.5, abs=0.1)


def test_curved_surface_rests_on_it():
    spec = objects.BUILTIN_OBJECTS["red_square"]
    T = _start("convex")
    _, T_BO = placement.place_object(T, spec, "convex", placement.Placement("face"))
    top, n = placement.surface_point_b_mm("convex", T_BO[:2, 3])
    assert T_BO[2, 3] == pytest.approx(top[2] + 0.5, abs=0.5)
    assert float(T_BO[:3, 2] @ n) == pytest.approx(1.0, abs=1e-6)


def test_offset_too_large_is_refused():
    spec = objects.BUILTIN_OBJECTS["red_square"]
    with pytest.raises(ValueError, match="does not cross the sensor axis"):
        placement.place_object(_start(), spec, "planar", placement.Placement("face", 200.0))


SDF_TOL_MM = 1e-3


def test_cylinder_sdf_is_the_exact_circle():
    """The contact geometry of a cylinder part: distance |p - c| - r and the radial normal, against the formula."""
    cyl = objects.Cylinder((5.0, -3.0), 30.0, 0.0, 50.0)
    box = objects.Prism(((60.0, -10.0), (90.0, -10.0), (90.0, 10.0), (60.0, 10.0)), 0.0, 20.0)
    ps = contact.prism_set([cyl, box])
    rng = np.random.default_rng(0)
    ang = rng.uniform(-np.pi, np.pi, 64)
    rad = rng.uniform(10.0, 50.0, 64)
    pts = np.column_stack([5.0 + rad * np.cos(ang), -3.0 + rad * np.sin(ang), rng.uniform(5.0, 45.0, 64)])
    pts = pts[pts[:, 0] < 5.0]  # the half away from the box
    d, n = contact.sdf(ps, jnp.asarray(pts, jnp.float32))
    r = np.hypot(pts[:, 0] - 5.0, pts[:, 1] + 3.0)
    inside_cap = (r < 30.0) & (np.minimum(pts[:, 2], 50.0 - pts[:, 2]) < 30.0 - r)
    side = ~inside_cap
    np.testing.assert_allclose(np.asarray(d)[side], (r - 30.0)[side], atol=SDF_TOL_MM)
    radial = np.column_stack([(pts[:, 0] - 5.0) / r, (pts[:, 1] + 3.0) / r, np.zeros(len(r))])
    np.testing.assert_allclose(np.asarray(n)[side], radial[side], atol=1e-5)
    # The box part still answers for points near it.
    d_box, _ = contact.sdf(ps, jnp.asarray([[95.0, 0.0, 10.0]], jnp.float32))
    assert float(d_box[0]) == pytest.approx(5.0, abs=SDF_TOL_MM)
