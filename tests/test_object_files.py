"""A scenario's ``object:`` in every form (``scenes.object_files``, ``scenes.compound``): the objects built, their
mass properties against independent sums, which fit the union scene's slots, and errors that name the field."""

from pathlib import Path

import numpy as np
import pytest
import shapely

from mjx_push.scenes import catalog, compound, footprint, objects, union
from mjx_push.scenes.object_files import ObjectError, object_from_mapping

EXAMPLES = Path(__file__).resolve().parents[1] / "scenes" / "examples"
OBJECT_FILES = ("t_block", "l_shape", "u_channel", "l_bracket")
#: Mass properties: float64 sums over a few parts against a 1 mm voxel grid (midpoint rule, exact for boxes).
MASS_RTOL = 1e-9
INERTIA_RTOL = 1e-3
L_SHAPE = [[0, 0], [80, 0], [80, 30], [30, 30], [30, 100], [0, 100]]


def example(name):
    return object_from_mapping(f"objects/{name}.yaml", EXAMPLES)


def test_every_form():
    assert object_from_mapping("mug") is catalog.BUILTIN_OBJECTS["mug"]
    tweaked = object_from_mapping({"name": "blue_square", "friction": 0.3, "mass_kg": 0.2})
    assert (tweaked.friction, tweaked.mass_kg) == (0.3, 0.2)
    assert tweaked.parts == catalog.BUILTIN_OBJECTS["blue_square"].parts
    ell = object_from_mapping({"name": "ell", "vertices_mm": L_SHAPE, "height_mm": 50, "mass_kg": 0.2, "friction": 0.5})
    assert len(ell.parts) == 2 and ell.mass_kg == 0.2
    can = object_from_mapping({"name": "can", "radius_mm": 33, "height_mm": 120, "mass_kg": 0.2, "friction": 0.4})
    assert isinstance(can.parts[0], objects.Cylinder) and can.parts[0].radius_mm == 33
    for name in OBJECT_FILES:
        assert example(name).name == name
    mesh = object_from_mapping({"name": "b", "mesh": str(EXAMPLES / "objects" / "l_bracket.stl"), "friction": 0.5})
    assert len(mesh.parts) == 2


def test_footprint_centroid_is_the_origin_and_mass_from_density():
    t = example("t_block")
    outline = shapely.Polygon([[0, -100], [50, -100], [50, -25], [200, -25], [200, 25], [50, 25], [50, 100], [0, 100]])
    np.testing.assert_allclose(t.mass_kg, outline.area * 40 * 0.5e-6, rtol=MASS_RTOL)  # 0.5 g/cm^3
    np.testing.assert_allclose(objects.footprint_centroid_mm(t.parts), [0, 0], atol=1e-9)
    shift = np.asarray(outline.centroid.coords[0])
    np.testing.assert_allclose(np.asarray(t.parts[0].vertices_mm).min(0)[0], -shift[0], atol=1e-9)


def _voxel_mass_properties(spec, com_mm):
    """Mass-normalised COM and inertia about ``com_mm`` from a 1 mm voxel grid over the parts (boxes here)."""
    lo = np.min([np.r_[np.min(p.vertices_mm, 0), p.z_min_mm] for p in spec.parts], 0)
    hi = np.max([np.r_[np.max(p.vertices_mm, 0), p.z_max_mm] for p in spec.parts], 0)
    axes = [np.arange(a + 0.5, b, 1.0) for a, b in zip(lo, hi, strict=True)]
    x, y, z = np.meshgrid(*axes, indexing="ij")
    inside = np.zeros(x.shape, bool)
    for p in spec.parts:
        v = np.asarray(p.vertices_mm)
        in_xy = shapely.contains_xy(shapely.Polygon(v), x, y)
        inside |= in_xy & (z > p.z_min_mm) & (z < p.z_max_mm)
    pts = np.stack([x[inside], y[inside], z[inside]], -1)
    m = spec.mass_kg / len(pts)
    r = pts - com_mm
    inertia = m * (np.sum(r * r) * np.eye(3) - r.T @ r)
    return pts.mean(0), inertia


def test_parts_list_mass_properties_and_a_given_centre_of_mass():
    u = example("u_channel")
    np.testing.assert_allclose(u.mass_kg, (90 * 25 + 2 * 25 * 55) * 45 * 0.5e-6, rtol=MASS_RTOL)
    mp = footprint.object_mass_properties(u)
    com, inertia = _voxel_mass_properties(u, mp.com_mm)
    np.testing.assert_allclose(mp.com_mm, com, atol=1e-9)
    np.testing.assert_allclose(mp.inertia_com_kg_mm2, inertia, rtol=INERTIA_RTOL, atol=1e-6 * np.abs(inertia).max())
    # a given centre of mass (parts' frame) moves with the recentring; inertia is the uniform body's about it
    parts = [{"vertices_mm": [[0, 0], [90, 0], [90, 25], [0, 25]], "height_mm": 45}]
    given = compound.multipart_object("bar", parts, 0.5, mass_kg=0.1, com_mm=[50, 12.5, 20])
    np.testing.assert_allclose(given.com_mm, [5, 0, 20])
    mp = footprint.object_mass_properties(given)
    _, inertia = _voxel_mass_properties(given, np.array([5.0, 0.0, 20.0]))
    np.testing.assert_allclose(mp.inertia_com_kg_mm2, inertia, rtol=INERTIA_RTOL, atol=1e-6 * np.abs(inertia).max())


def test_which_objects_fit_the_union_slots():
    u = union.build_union(["blue_square", "mug", "mustard_bottle"])  # every slot kind filled, as all built-ins
    assert (u.mesh_slots, u.cylinder_slots) == (2, 1)
    for name in ("t_block", "l_shape", "l_bracket"):
        assert union.slot_misfit(u, example(name)) is None, name
    assert "3 prisms" in union.slot_misfit(u, example("u_channel"))
    big = object_from_mapping(
        {"name": "g", "vertices_mm": objects.regular_polygon(16, 40), "height_mm": 40, "friction": 0.5}
    )
    assert "vertices" in union.slot_misfit(u, big)


BAD = [
    ("teapot", ObjectError, r"object: unknown built-in 'teapot'"),
    ({"vertices_mm": L_SHAPE, "height_mm": 50, "mass_kg": 0.1}, ObjectError, r"object.friction: required"),
    (
        {"vertices_mm": L_SHAPE, "height_mm": 50, "friction": 0.5, "density": 3},
        ObjectError,
        r"object: unknown key\(s\) \['density'\]",
    ),
    (
        {"vertices_mm": [[0, 0], [40, 40], [40, 0], [0, 40]], "height_mm": 50, "friction": 0.5},
        ObjectError,
        r"object.vertices_mm: the outline crosses itself: .* first offending vertex 3",
    ),
    (
        {"vertices_mm": [[[0, 0], [40, 0], [0, 40]], [[1, 1], [5, 1], [1, 5]]], "height_mm": 50, "friction": 0.5},
        ObjectError,
        r"object.vertices_mm: holes are not supported",
    ),
    ({"vertices_mm": L_SHAPE, "radius_mm": 3, "height_mm": 50, "friction": 0.5}, ObjectError, r"exactly one of"),
    (
        {"vertices_mm": L_SHAPE, "height_mm": 50, "friction": 0.5, "mass_kg": 1, "density_g_cm3": 1},
        ObjectError,
        r"object.mass_kg: give mass_kg or density_g_cm3, not both",
    ),
    (
        {"vertices_mm": L_SHAPE, "height_mm": 50, "friction": 0.5, "com_mm": [70, 90, 10]},
        ObjectError,
        r"object.com_mm: .* outside the base's support polygon",
    ),
    (
        {"radius_mm": -3, "height_mm": 50, "friction": 0.5},
        ObjectError,
        r"object.radius_mm: must be a finite number > 0",
    ),
    ({"name": "two words", "radius_mm": 3, "height_mm": 50, "friction": 0.5}, ObjectError, r"object.name: must match"),
    (
        {"parts": [{"radius_mm": 20, "height_mm": 10}, {"radius_mm": -1, "height_mm": 5}], "friction": 0.5},
        ObjectError,
        r"object.parts\[1\].radius_mm: must be a finite number > 0, got -1",
    ),
    (
        {
            "parts": [{"radius_mm": 20, "height_mm": 10}, {"radius_mm": 20, "height_mm": 5, "offset_mm": [10, 0]}],
            "friction": 0.5,
        },
        ObjectError,
        r"object.parts: entries 0 and 1 overlap by .* mm\^3",
    ),
    (
        {"parts": [{"radius_mm": 20, "height_mm": 10, "offset_mm": [0, 0, 5]}], "friction": 0.5},
        ObjectError,
        r"object.parts: at least one part must rest on the surface",
    ),
    ({"parts": [{"radius_mm": 20}], "friction": 0.5}, ObjectError, r"object.parts\[0\].height_mm: required"),
    (
        {"parts": [{"radius_mm": 20, "height_mm": 5, "colour": 1}], "friction": 0.5},
        ObjectError,
        r"object.parts\[0\]: unknown key\(s\) \['colour'\]",
    ),
    ({"mesh": "nowhere.stl", "friction": 0.5}, ObjectError, r"object.mesh: .*nowhere.stl: mesh file not found"),
    ("objects/nothing.yaml", ObjectError, r"object: object file not found: .*nothing.yaml"),
    ({"name": "mug", "height_mm": 3}, ObjectError, r"object: unknown key\(s\) \['height_mm'\] for a built-in"),
    (3, ObjectError, r"object: expected a built-in name, an object file or a mapping"),
]


@pytest.mark.parametrize("d, err, match", BAD)
def test_bad_objects_name_the_field(d, err, match):
    with pytest.raises(err, match=match):
        object_from_mapping(d, EXAMPLES)


def test_object_file_errors_name_the_file(tmp_path):
    (tmp_path / "bad.yaml").write_text("vertices_mm: [[0, 0], [40, 40], [40, 0], [0, 40]]\nheight_mm: 5\nfriction: 1\n")
    with pytest.raises(ObjectError, match=r"object \(bad.yaml\).vertices_mm: the outline crosses itself"):
        object_from_mapping("bad.yaml", tmp_path)
