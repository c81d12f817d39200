"""Mesh files as objects (``scenes.meshes``): the 2.5D decomposition against the mesh (trimesh's volume and
centre of mass, analytic volumes, shapely Hausdorff distances), the committed example against its generator,
and errors that name the file and the problem."""

from pathlib import Path

import numpy as np
import pytest
import trimesh

from mjx_push.scenes import example_meshes, footprint, meshes, objects

#: NumPy deprecations become errors here: a newer NumPy removes what they warn of (2-D np.cross did so).
pytestmark = pytest.mark.filterwarnings("error::DeprecationWarning")

EXAMPLE = Path(__file__).resolve().parents[1] / "scenes" / "examples" / "objects" / "l_bracket.stl"
#: A bottle of revolution: (radius, z) profile, mm; 48 sections around.
BOTTLE_PROFILE = [[0, 0], [35, 0], [35, 120], [25, 150], [12, 165], [12, 190], [0, 190]]
BOTTLE_SECTIONS = 48
BOTTLE_TOLERANCE_MM = 2.0
#: A stack of drums fits the bottle's volume to the tolerance's order (measured +0.9 %).
BOTTLE_VOLUME_RTOL = 0.02


def test_l_bracket_is_exact():
    spec, fit = meshes.mesh_object(EXAMPLE, "l_bracket", 0.5, density_g_cm3=1.0)
    assert (fit.bands, fit.parts, fit.dropped) == (2, 2, 0)
    flange, upright = spec.parts
    assert (flange.z_min_mm, flange.z_max_mm, upright.z_min_mm, upright.z_max_mm) == (0.0, 15.0, 15.0, 75.0)
    np.testing.assert_allclose(np.ptp(np.asarray(flange.vertices_mm), 0), [60, 80])
    np.testing.assert_allclose(np.ptp(np.asarray(upright.vertices_mm), 0), [12, 80])
    volume = 60 * 80 * 15 + 12 * 80 * 60
    np.testing.assert_allclose([fit.mesh_volume_mm3, fit.parts_volume_mm3], volume, rtol=1e-12)
    assert fit.footprint_hausdorff_mm < 1e-9 and fit.section_hausdorff_mm < 1e-9
    np.testing.assert_allclose(spec.mass_kg, volume * 1e-6, rtol=1e-6)
    # the centre of mass is the mesh's (trimesh), in the object frame (footprint centroid at the origin)
    m = trimesh.load(EXAMPLE)
    want = np.asarray(m.center_mass) - np.r_[m.bounds[0, :2] + [30, 40], m.bounds[0, 2]]
    np.testing.assert_allclose(footprint.object_mass_properties(spec).com_mm, want, atol=1e-9)


def test_committed_mesh_is_the_generators(tmp_path):
    example_meshes.main(["--out", str(tmp_path)])
    assert (tmp_path / "l_bracket.stl").read_bytes() == EXAMPLE.read_bytes()
    assert EXAMPLE.stat().st_size < 4096


def _bottle(path, scale=1.0):
    mesh = trimesh.creation.revolve(np.asarray(BOTTLE_PROFILE, float), sections=BOTTLE_SECTIONS)
    mesh.apply_scale(scale)
    mesh.export(path)
    return mesh


def _polygon_solid_volume(profile, sections):
    """Volume of the revolved profile as trimesh builds it: frusta of regular ``sections``-gons (exact)."""
    k = 0.5 * sections * np.sin(2 * np.pi / sections)  # area of the n-gon of circumradius 1
    vol = 0.0
    for (r0, z0), (r1, z1) in zip(profile, profile[1:], strict=False):
        vol += k * (z1 - z0) * (r0 * r0 + r0 * r1 + r1 * r1) / 3
    return vol


def test_bottle_of_revolution_becomes_stacked_cylinders(tmp_path):
    mesh = _bottle(tmp_path / "bottle.stl")
    spec, fit = meshes.mesh_object(tmp_path / "bottle.stl", "bottle", 0.5, tolerance_mm=BOTTLE_TOLERANCE_MM)
    # an STL holds float32 coordinates
    np.testing.assert_allclose(fit.mesh_volume_mm3, _polygon_solid_volume(BOTTLE_PROFILE, BOTTLE_SECTIONS), rtol=1e-6)
    np.testing.assert_allclose(fit.mesh_volume_mm3, mesh.volume, rtol=1e-6)
    assert abs(fit.volume_rel_error) < BOTTLE_VOLUME_RTOL
    assert all(isinstance(p, objects.Cylinder) for p in spec.parts)
    assert fit.section_hausdorff_mm <= BOTTLE_TOLERANCE_MM
    # seen from above, the widest drum against the 48-gon: its radius sits between the polygon's in and out radii
    assert fit.footprint_hausdorff_mm < 35 * (1 - np.cos(np.pi / BOTTLE_SECTIONS)) + 1e-6
    zs = sorted({p.z_min_mm for p in spec.parts} | {p.z_max_mm for p in spec.parts})
    assert zs[0] == 0.0 and zs[-1] == pytest.approx(190.0)


def test_scale_converts_a_mesh_in_metres(tmp_path):
    _bottle(tmp_path / "b_m.stl", scale=1e-3)
    a, fa = meshes.mesh_object(tmp_path / "b_m.stl", "b", 0.5, scale=1000.0, tolerance_mm=BOTTLE_TOLERANCE_MM)
    _bottle(tmp_path / "b_mm.stl")
    b, fb = meshes.mesh_object(tmp_path / "b_mm.stl", "b", 0.5, tolerance_mm=BOTTLE_TOLERANCE_MM)
    assert fa.parts == fb.parts
    np.testing.assert_allclose(fa.mesh_volume_mm3, fb.mesh_volume_mm3, rtol=1e-6)
    with pytest.raises(meshes.MeshError, match=r"b_m.stl: degenerate: .* in metres: then set scale: 1000"):
        meshes.load_mesh(tmp_path / "b_m.stl")


def test_a_hollow_cup_is_filled():
    """Cuts are filled (the tip pushes from outside), and the fit says how much that adds."""
    cup = trimesh.creation.annulus(r_min=30, r_max=40, height=80)
    parts, fit = meshes.mesh_parts(meshes_loaded(cup), "cup.stl", tolerance_mm=1.0)
    np.testing.assert_allclose(fit.volume_rel_error, 40**2 / (40**2 - 30**2) - 1, rtol=0.02)


def meshes_loaded(mesh):
    mesh = mesh.copy()
    mesh.apply_translation([0, 0, -mesh.bounds[0, 2]])
    return mesh


def test_bad_meshes_name_the_file_and_the_problem(tmp_path):
    box = trimesh.creation.box([40, 40, 40])
    cases = {"missing.stl": r"missing.stl: mesh file not found", "box.step": r"box.step: unsupported mesh format"}
    (tmp_path / "box.step").write_text("solid")
    (tmp_path / "garbage.ply").write_bytes(b"ply\nformat nonsense\n\x00\x01")
    cases["garbage.ply"] = r"garbage.ply: (cannot be read|holds no triangles)"
    open_box = box.copy()
    open_box.update_faces(np.arange(len(box.faces)) != 0)
    open_box.export(tmp_path / "open.stl")
    cases["open.stl"] = r"open.stl: not watertight \(\d+ open edges\)"
    trimesh.creation.box([40, 40, 1]).export(tmp_path / "flat.obj")
    cases["flat.obj"] = r"flat.obj: degenerate: extents 40 x 40 x 1 mm"
    trimesh.creation.box([500, 40, 40]).export(tmp_path / "huge.stl")
    cases["huge.stl"] = r"huge.stl: too large: extents 500 x 40 x 40 mm"
    for name, match in cases.items():
        with pytest.raises(meshes.MeshError, match=match):
            meshes.mesh_object(tmp_path / name, "x", 0.5)
    # a staircase (side view) of 18 steps: more height bands than an object may have parts
    profile = [(0, 0)] + [(100 - 5 * k, 4 * k + d) for k in range(18) for d in (0, 4)] + [(0, 72)]
    example_meshes.extrude_profile(profile, 40).export(tmp_path / "steps.stl")
    with pytest.raises(
        meshes.MeshError,
        match=r"steps.stl: decomposes into 18 convex parts in 18 height bands, more "
        r"than 16; raise tolerance_mm",
    ):
        meshes.mesh_object(tmp_path / "steps.stl", "x", 0.5, levels=144)
