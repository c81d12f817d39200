"""scenes/: objects, surfaces, the MJCF builder, and C MuJoCo vs MJX agreement.

The MJX comparisons compile ``mjx.step`` once per object (blue_square and mug,
~20-30 s each on a 2-core CPU) through a module-scoped fixture; the planar,
convex and concave blue_square scenes and the hfield-swap test share one
compile.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mujoco import mjx

from mjx_push import frames, mjx_adapter
from mjx_push.physics import Physics
from mjx_push.scenes import builder, catalog, export, footprint, objects, surfaces
from mjx_push.scenes.catalog import BUILTIN_OBJECTS
from mjx_push.scenes.objects import ObjectSpec, Prism

# --- tolerances ------------------------------------------------------------------

#: Object position, C vs MJX, after resting 0.2 s. C MuJoCo makes one contact
#: per overlapped hfield prism (~13 per part), MJX keeps 4, so the soft foam
#: carries the object at a different sink (measured gap ~0.3-0.5 mm).
REST_POS_TOL_MM = 1.0
#: Object tilt, C vs MJX, after resting (same cause).
REST_TILT_TOL_DEG = 1.0
#: Object position after 0.2 s of pushing at 75 mm/s (the tip is kinematic, so
#: the object follows it to within the indentation difference).
PUSH_POS_TOL_MM = 1.5
#: Object yaw after the push.
PUSH_YAW_TOL_DEG = 1.5
#: TacTip indentation at the end of the push (sphere-mesh: one contact in both).
PUSH_DEPTH_TOL_MM = 0.5
#: Planar-built model with the convex hfield swapped in vs the convex-built
#: model: identical compiled structure and data, so float32 round-off only.
SWAP_TOL_MM = 1e-3
#: Resting drift allowed over 1 s (C MuJoCo), after 0.5 s to settle.
REST_DRIFT_TOL_MM = 1.0
#: Hfield (piecewise linear, 12.5 mm columns) vs the exact arc.
HFIELD_HEIGHT_TOL_MM = 0.05

N_REST, N_PUSH, PUSH_SPEED_MM_S, RETRACT_MM = 40, 40, 75.0, 2.0


# --- objects ---------------------------------------------------------------------


def test_builtin_object_names():
    assert set(BUILTIN_OBJECTS) == {
        "blue_square",
        "red_square",
        "yellow_triangle",
        "circle",
        "hexagon",
        "mustard_bottle",
        "spray_bottle",
        "mug",
        "soft_toy",
        "rubiks_cube",
    }
    assert isinstance(BUILTIN_OBJECTS["circle"].parts[0], objects.Cylinder)
    assert len(BUILTIN_OBJECTS["mug"].parts) == 2
    for name in catalog.PRISM_OBJECTS:
        spec = BUILTIN_OBJECTS[name]
        assert np.ptp(objects.object_outline_mm(spec), axis=0).max() <= 80.0 + 1e-9, name


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(vertices_mm=((0, 0), (1, 0))), "vertices_mm"),
        (dict(vertices_mm=((0, 0), (2, 0), (1, 0.2), (2, 2), (0, 2))), "vertices_mm"),  # reflex vertex
        (dict(vertices_mm=((0, 0), (1, 0), (2, 0), (1, 1))), "vertices_mm"),  # collinear
        (dict(vertices_mm=objects.regular_polygon(3, 10) * 7), "vertices_mm"),  # too many (and repeated)
        (dict(z_min_mm=-1.0), "z_min_mm"),
        (dict(z_max_mm=0.0), "z_max_mm"),
    ],
)
def test_prism_validation_names_field(kwargs, field):
    args = dict(vertices_mm=((0, 0), (10, 0), (0, 10)), z_min_mm=0.0, z_max_mm=10.0)
    args.update(kwargs)
    with pytest.raises(ValueError, match=field):
        Prism(**args)


def test_prism_too_many_vertices_and_clockwise():
    with pytest.raises(ValueError, match="at most 20"):
        Prism(tuple((math.cos(a), math.sin(a)) for a in np.linspace(0, 2 * math.pi, 22)[:-1]), 0, 1)
    cw = Prism(((0, 0), (0, 10), (10, 10), (10, 0)), 0, 5)
    assert objects.polygon_area_mm2(cw.vertices_mm) > 0  # reordered counter-clockwise


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(centre_mm=(0.0,)), "centre_mm"),
        (dict(centre_mm=(0.0, float("nan"))), "centre_mm"),
        (dict(radius_mm=0.0), "radius_mm"),
        (dict(radius_mm="40"), "radius_mm"),
        (dict(radius_mm=True), "radius_mm"),
        (dict(z_min_mm=-1.0), "z_min_mm"),
        (dict(z_max_mm=0.0), "z_max_mm"),
    ],
)
def test_cylinder_validation_names_field(kwargs, field):
    args = dict(centre_mm=(0.0, 0.0), radius_mm=40.0, z_min_mm=0.0, z_max_mm=50.0)
    args.update(kwargs)
    with pytest.raises(ValueError, match=field):
        objects.Cylinder(**args)


def test_cylinder_geometry_and_recentring():
    """Exact disc area and centroid; the stand-in polygon is inscribed; recentring moves the centre."""
    c = objects.Cylinder((10.0, -5.0), 30.0, 0.0, 20.0)
    assert c.volume_mm3 == pytest.approx(math.pi * 900.0 * 20.0)
    assert np.allclose(np.linalg.norm(np.asarray(c.vertices_mm) - (10.0, -5.0), axis=1), 30.0)
    assert len(c.vertices_mm) == objects.CYLINDER_OUTLINE_VERTICES
    off = objects.recentre_parts((c, Prism(((40.0, -5.0), (60.0, -5.0), (60.0, 5.0), (40.0, 5.0)), 0.0, 20.0)))
    assert np.allclose(objects.footprint_centroid_mm(off), 0.0, atol=1e-9)
    assert isinstance(off[0], objects.Cylinder) and off[0].radius_mm == 30.0
    pts = footprint.footprint_samples_mm(ObjectSpec("disc", (objects.Cylinder((0.0, 0.0), 30.0, 0.0, 20.0),), 0.1, 0.5))
    assert np.linalg.norm(pts, axis=1).max() < 30.0 and len(pts) == pytest.approx(4000, rel=0.05)
    with pytest.raises(ValueError, match="support"):
        builder.build_mjcf("circle", "planar", Physics(support="mesh"))


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(mass_kg=0.0), "mass_kg"),
        (dict(friction=-0.1), "friction"),
        (dict(tip_friction=0.0), "tip_friction"),
        (dict(name="bad name"), "name"),
        (dict(rgba=(1, 1, 1)), "rgba"),
        (dict(parts=()), "parts"),
        (dict(parts=(Prism(((0, 0), (10, 0), (0, 10)), 5.0, 10.0),)), "parts"),  # floating
    ],
)
def test_object_validation_names_field(kwargs, field):
    args = dict(name="ok", parts=(Prism(((0, 0), (10, 0), (0, 10)), 0.0, 10.0),), mass_kg=0.1, friction=0.5)
    args.update(kwargs)
    with pytest.raises(ValueError, match=field):
        ObjectSpec(**args)


def test_polygon_prism_recentres_and_regular_polygon():
    spec = objects.polygon_prism("tri", [(0, 0), (0, 30), (30, 0)], 40.0, 0.05, 0.5)  # clockwise input
    assert np.allclose(objects.footprint_centroid_mm(spec.parts), 0.0, atol=1e-9)
    hexagon = np.asarray(objects.regular_polygon(6, 40.0))
    assert np.allclose(np.linalg.norm(hexagon, axis=1), 40.0)
    with pytest.raises(ValueError, match="height_mm"):
        objects.polygon_prism("p", [(0, 0), (1, 0), (0, 1)], 0.0, 0.1, 0.5)


def test_outline_and_notch():
    sq = BUILTIN_OBJECTS["blue_square"]
    outline = objects.object_outline_mm(sq)
    assert outline.shape == (4, 2) and objects.polygon_area_mm2(outline) == pytest.approx(6400.0)
    notch = footprint.object_notch_mm(sq)
    assert notch.shape == (2, 2)
    assert notch[0] == pytest.approx([40.0, 0.0]) and notch[1, 0] < 40.0
    mug_outline = objects.object_outline_mm(BUILTIN_OBJECTS["mug"])
    assert mug_outline[:, 0].max() == pytest.approx(72.0)  # the handle (the body is centred on the origin)


@pytest.mark.parametrize("name", ["blue_square", "yellow_triangle", "circle", "mug", "mustard_bottle", "soft_toy"])
def test_mass_properties_match_mujoco(name):
    """Explicit inertial == what MuJoCo computes from the same meshes and cylinder geoms at uniform density."""
    spec = BUILTIN_OBJECTS[name]
    mp = footprint.object_mass_properties(spec)
    rho = spec.mass_kg / sum(p.volume_mm3 for p in spec.parts) * 1e9  # kg/m^3
    meshes = "".join(
        f'<mesh name="p{i}" vertex="{builder.fmt_numbers(builder.prism_mesh_vertices_m(p))}"/>'
        for i, p in enumerate(spec.parts)
        if isinstance(p, objects.Prism)
    )
    geoms = "".join(f'<geom {builder.part_geom_attrs(f"p{i}", p)} density="{rho}"/>' for i, p in enumerate(spec.parts))
    xml = f"<mujoco><asset>{meshes}</asset><worldbody><body><freejoint/>{geoms}</body></worldbody></mujoco>"
    m = mujoco.MjModel.from_xml_string(xml)
    assert m.body_mass[1] == pytest.approx(spec.mass_kg, rel=1e-6)
    assert np.allclose(m.body_ipos[1] * 1000, mp.com_mm, atol=1e-4)
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, m.body_iquat[1])
    R = R.reshape(3, 3)
    I_mj = R @ np.diag(m.body_inertia[1]) @ R.T
    assert np.allclose(I_mj, mp.inertia_com_kg_mm2 * 1e-6, rtol=1e-5, atol=1e-10)  # ~3e-7 of the diagonal


# --- surfaces --------------------------------------------------------------------


def test_surface_heights():
    c = surfaces.WORK_AREA_CENTRE_YZ_MM
    L = surfaces.DEFAULT_HALF_SPAN_MM
    assert surfaces.height_mm("convex", 0.0, c[1]) == pytest.approx(45.0)
    assert surfaces.height_mm("convex", 0.0, c[1] + L) == pytest.approx(0.0, abs=1e-9)
    assert surfaces.height_mm("concave", 0.0, c[1]) == pytest.approx(0.0, abs=1e-9)
    assert surfaces.height_mm("concave", 50.0, c[1] - L) == pytest.approx(45.0)
    assert np.all(surfaces.height_mm("planar", [0, 1], [2, 3]) == 0.0)
    z = np.linspace(-200, 600, 17)
    for kind in surfaces.SURFACE_KINDS:
        h_np = surfaces.height_mm(kind, 10.0, z)
        h_j = np.asarray(surfaces.height_mm_jnp(kind, 10.0, jnp.asarray(z, jnp.float32)))
        assert np.allclose(h_np, h_j, atol=1e-3)
        g = jax.grad(lambda zz, kind=kind: surfaces.height_mm_jnp(kind, 0.0, zz))(jnp.float32(123.0))
        assert np.isfinite(g)
        assert surfaces.max_hfield_chord_error_mm(kind) < HFIELD_HEIGHT_TOL_MM


def test_slope_deg_matches_the_arc_and_its_height():
    """The slope of each arc: asin(d / R) in closed form, and the finite-difference slope of height_mm."""
    c = surfaces.WORK_AREA_CENTRE_YZ_MM[1]
    for kind, sign in (("convex", -1.0), ("concave", 1.0)):
        spec = surfaces.SurfaceSpec(kind=kind, half_span_mm=375.0)
        for d in (-250.0, 0.0, 120.0, 200.0):
            want = sign * np.degrees(np.arcsin(d / spec.radius_mm))
            assert float(surfaces.slope_deg(spec, c + d)) == pytest.approx(want, abs=1e-9)
            h = surfaces.height_mm(spec, 0.0, np.array([c + d - 0.01, c + d + 0.01]))
            assert float(surfaces.slope_deg(spec, c + d)) == pytest.approx(
                np.degrees(np.arctan((h[1] - h[0]) / 0.02)), abs=1e-3
            )
        assert float(surfaces.slope_deg(spec, c + 400.0)) == 0.0  # beyond the sheet: flat
    assert np.all(surfaces.slope_deg("planar", [0.0, 400.0]) == 0.0)


def test_surface_spec_validation():
    with pytest.raises(ValueError, match="kind"):
        surfaces.SurfaceSpec(kind="wavy")
    with pytest.raises(ValueError, match="sagitta_mm"):
        surfaces.SurfaceSpec(kind="convex", sagitta_mm=60.0)
    with pytest.raises(ValueError, match="surface"):
        surfaces.surface_spec(3)
    e = surfaces.surface_extent()
    assert e.contains(100.0, 200.0) and not e.contains(100.0, 700.0) and not e.contains(100.0, 590.0, margin_mm=20)


@pytest.mark.parametrize("kind", surfaces.SURFACE_KINDS)
def test_hfield_layout_matches_height(kind):
    """Rays onto the compiled hfield hit the analytic surface: row/column order, scale and position."""
    m, idx = builder.build_model("blue_square", kind)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    for y_w in (-250.0, 100.0, 450.0):
        for z_w in (-150.0, 0.0, 113.0, 200.0, 351.0, 550.0):
            top_b = frames.work_point_to_base_np([100.0, y_w, z_w]) / 1000.0
            dist = mujoco.mj_rayHfield(m, d, idx.surface_geom_id, top_b, np.array([0.0, 0.0, -1.0]))
            hit_x_w = 100.0 - dist * 1000.0
            assert hit_x_w == pytest.approx(float(surfaces.surface_x_w_mm(kind, y_w, z_w)), abs=HFIELD_HEIGHT_TOL_MM)


@pytest.mark.parametrize("kind", surfaces.SURFACE_KINDS)
def test_xml_elevation_roundtrip(kind):
    """MuJoCo's own parse of the exported elevation equals hfield_data() (flip + [0, 1] rescale)."""
    m = mujoco.MjModel.from_xml_string(builder.build_mjcf("red_square", kind))
    assert np.allclose(m.hfield_data, surfaces.hfield_data(kind), atol=1e-6)
    assert m.hfield_data.dtype == np.float32 and m.hfield_nrow[0] * m.hfield_ncol[0] == surfaces.hfield_data(kind).size


# --- builder ---------------------------------------------------------------------


def test_every_scene_builds_and_puts():
    for name in BUILTIN_OBJECTS:
        for kind in surfaces.SURFACE_KINDS:
            m, idx = builder.build_model(name, kind)
            spec = BUILTIN_OBJECTS[name]
            assert len(idx.object_geom_ids) == len(spec.parts)
            assert len(idx.tip_object_pair_ids) == len(spec.parts)
            assert len(idx.object_surface_pair_ids) == Physics().support_points
            assert m.body_mass[idx.object_body_id] == pytest.approx(spec.mass_kg)
            assert np.all(m.geom_contype == 0) and np.all(m.geom_conaffinity == 0)
            for p, g in zip(idx.tip_object_pair_ids, idx.object_geom_ids, strict=True):
                assert {m.pair_geom1[p], m.pair_geom2[p]} == {idx.tip_geom_id, g}
                assert m.pair_friction[p, 0] == pytest.approx(spec.tip_friction)
            for p in idx.object_surface_pair_ids:
                g = ({m.pair_geom1[p], m.pair_geom2[p]} - {idx.surface_geom_id}).pop()
                assert m.geom_bodyid[g] == idx.object_body_id and m.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE
                assert m.pair_friction[p, 0] == pytest.approx(spec.friction)
            assert m.geom_type[idx.tip_geom_id] == mujoco.mjtGeom.mjGEOM_SPHERE
            assert m.geom_size[idx.tip_geom_id, 0] == pytest.approx(0.020)
            assert m.body_mocapid[idx.sensor_body_id] == idx.mocap_id == 0
            assert idx.object_qpos_adr == 0 and idx.object_qvel_adr == 0
            mjx.put_model(m)


def test_sensor_frame():
    m, idx = builder.build_model("blue_square", "planar")
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, m.body_quat[idx.sensor_body_id])
    R = R.reshape(3, 3)
    assert np.allclose(R[:, 2], [1, 0, 0], atol=1e-6)  # S +z = work +z = base +x
    assert np.allclose(R[:, 0], [0, 0, 1], atol=1e-6)  # S +x = work +x = up
    assert np.allclose(m.body_pos[idx.sensor_body_id] * 1000, [-85.0, -330.0, 70.0], atol=1e-4)
    with pytest.raises(ValueError, match="solver"):
        Physics(solver="PGS")


def test_export_matches_builder(tmp_path):
    paths = export.export_builtin_scenes(tmp_path)
    assert len(paths) == len(BUILTIN_OBJECTS) * len(surfaces.SURFACE_KINDS)
    for p in paths:
        assert p.stat().st_size < 20_000
    mujoco.MjModel.from_xml_path(str(paths[0]))
    committed = export.DEFAULT_OUT
    if committed.is_dir():
        for p in paths:
            c = committed / p.name
            assert c.is_file() and c.read_text() == p.read_text(), f"{c} is stale: run python -m mjx_push.scenes.export"


def test_resting_objects_stay_put_c():
    for name in BUILTIN_OBJECTS:
        for kind in surfaces.SURFACE_KINDS:
            m, idx = builder.build_model(name, kind)
            d = mujoco.MjData(m)
            d.mocap_pos[idx.mocap_id] = m.body_pos[idx.sensor_body_id] - np.array([0.01, 0.0, 0.0])
            for _ in range(int(0.5 / m.opt.timestep)):
                mujoco.mj_step(m, d)
            p0 = d.qpos[:3].copy()
            for _ in range(int(1.0 / m.opt.timestep)):
                mujoco.mj_step(m, d)
            drift_mm = np.linalg.norm(d.qpos[:3] - p0) * 1000
            assert drift_mm < REST_DRIFT_TOL_MM, (name, kind, drift_mm)


# --- C MuJoCo vs MJX -------------------------------------------------------------


def _mocap_trajectory(m, idx) -> np.ndarray:
    """Tip 2 mm back from touching for N_REST steps, then along its axis at PUSH_SPEED_MM_S."""
    axis = np.array([1.0, 0.0, 0.0])  # sensor +z in base at the default pose
    start = m.body_pos[idx.sensor_body_id] - RETRACT_MM / 1000.0 * axis
    dt = m.opt.timestep
    travel = np.concatenate([np.zeros(N_REST), np.arange(1, N_PUSH + 1) * dt * PUSH_SPEED_MM_S / 1000.0])
    return start + travel[:, None] * axis


def _run_c(m, idx, traj, qpos0=None):
    d = mujoco.MjData(m)
    if qpos0 is not None:
        d.qpos[:] = qpos0
    qpos, depth = [], []
    objg = set(idx.object_geom_ids)
    for p in traj:
        d.mocap_pos[idx.mocap_id] = p
        mujoco.mj_step(m, d)
        qpos.append(d.qpos.copy())
        pen = [
            -d.contact[i].dist
            for i in range(d.ncon)
            if idx.tip_geom_id in (d.contact[i].geom1, d.contact[i].geom2)
            and {int(d.contact[i].geom1), int(d.contact[i].geom2)} & objg
        ]
        depth.append(max(pen) if pen else 0.0)
    return np.array(qpos), np.array(depth)


@jax.jit
def _run_mjx(mx, d0, traj, tip_geom, obj_geoms):
    def body(d, p):
        d = d.replace(mocap_pos=d.mocap_pos.at[0].set(p))
        d = mjx.step(mx, d)
        c = mjx_adapter.contacts(d)
        tip = (c.geom == tip_geom).any(1) & jnp.isin(c.geom, obj_geoms).any(1)
        return d, (d.qpos, jnp.max(jnp.where(tip, -c.dist, 0.0)))

    return jax.lax.scan(body, d0, traj)[1]


def _mjx_traj(m, idx, traj, hfield=None, qpos0=None):
    mx = mjx.put_model(m)
    if hfield is not None:
        mx = builder.with_surface(mx, hfield)
    d0 = mjx.make_data(mx)
    if qpos0 is not None:
        d0 = d0.replace(qpos=jax.device_put(np.asarray(qpos0, d0.qpos.dtype), d0.qpos.sharding))
    q, dep = _run_mjx(mx, d0, jnp.asarray(traj, jnp.float32), idx.tip_geom_id, jnp.asarray(idx.object_geom_ids))
    return np.asarray(q), np.asarray(dep)


#: The three blue_square scenes share one compile; the mug's body is a
#: cylinder like the circle (plus a second, handle part), so it stands in for
#: the circle too (MJX's sphere-cylinder collider against C MuJoCo's) and keeps
#: the file's compile time to two objects.
COMPARE_CASES = [
    ("blue_square", "planar"),
    ("blue_square", "convex"),
    ("blue_square", "concave"),
    ("mug", "planar"),
]


#: The settings the tip's softness was calibrated at (scenes/README.md: 1.5-3 mm at 50-100 mm/s pushes), which
#: this push's depth bounds assume; the simulator's default physics has a softer, condim-4 tip.
CALIBRATION = Physics(iterations=4, ls_iterations=6, tip_condim=3, tip_timeconst_s=0.015)


@pytest.fixture(scope="module")
def runs():
    out = {}
    for name, kind in COMPARE_CASES:
        m, idx = builder.build_model(name, kind, CALIBRATION)
        traj = _mocap_trajectory(m, idx)
        out[(name, kind)] = (m, idx, traj, _run_c(m, idx, traj), _mjx_traj(m, idx, traj))
    return out


def _tilt_deg(q):
    """Angle between the object's z axis and base z."""
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, np.asarray(q, np.float64) / np.linalg.norm(q))
    return math.degrees(math.acos(np.clip(R[8], -1, 1)))


def _yaw_deg(q):
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, np.asarray(q, np.float64) / np.linalg.norm(q))
    return math.degrees(math.atan2(R[3], R[0]))


@pytest.mark.parametrize("case", COMPARE_CASES)
def test_mjx_matches_c(runs, case):
    m, idx, traj, (qc, depc), (qj, depj) = runs[case]
    assert np.all(np.isfinite(qj))
    r = N_REST - 1
    assert np.linalg.norm(qc[r, :3] - qj[r, :3]) * 1000 < REST_POS_TOL_MM
    assert abs(_tilt_deg(qc[r, 3:7]) - _tilt_deg(qj[r, 3:7])) < REST_TILT_TOL_DEG
    e = -1
    moved_mm = (qc[e, 0] - qc[r, 0]) * 1000
    assert moved_mm > 5.0  # the tip really pushed the object
    assert np.linalg.norm(qc[e, :3] - qj[e, :3]) * 1000 < PUSH_POS_TOL_MM
    assert abs(_yaw_deg(qc[e, 3:7]) - _yaw_deg(qj[e, 3:7])) < PUSH_YAW_TOL_DEG
    assert 0.5 < depc[e] * 1000 < 5.0 and 0.5 < depj[e] * 1000 < 5.0
    assert abs(depc[e] - depj[e]) * 1000 < PUSH_DEPTH_TOL_MM


def test_hfield_swap_equals_built_surface(runs):
    """Planar-built model + convex hfield_data == convex-built model, with no recompile."""
    m_conv, idx, traj, _, (q_conv, dep_conv) = runs[("blue_square", "convex")]
    m_plan, _ = builder.build_model("blue_square", "planar", CALIBRATION)
    n_compiled = _run_mjx._cache_size()
    q_swap, dep_swap = _mjx_traj(m_plan, idx, traj, hfield="convex", qpos0=m_conv.qpos0)
    assert _run_mjx._cache_size() == n_compiled
    assert np.max(np.abs(q_swap[:, :3] - q_conv[:, :3])) * 1000 < SWAP_TOL_MM
    assert np.max(np.abs(dep_swap - dep_conv)) * 1000 < SWAP_TOL_MM


#: A pushed prism must turn at the rate quasi-static pushing mechanics predicts for a flat base on foam
#: (sticking point contact, uniform pressure): this is the plant the target-alignment loop steers.
TURN_RATE_RATIO = (0.6, 1.2)


@pytest.mark.parametrize("obj", ["blue_square", "red_square"])
def test_pushed_object_turns_like_a_uniform_pressure_base(obj):
    from mjx_push.physics import Physics
    from mjx_push.scenes import calibrate

    feet = Physics()
    for off in (10.0, 20.0):
        r = calibrate.turn_c(obj, off, feet)
        assert r.yaw_deg > 0 and r.advance_mm > 15
        assert TURN_RATE_RATIO[0] <= r.rate_deg_per_mm / r.theory_deg_per_mm <= TURN_RATE_RATIO[1], r


def test_corner_support_turns_the_large_square_too_slowly():
    """The 80 mm square on MJX's 4 hfield-mesh corner contacts turns ~half as fast: why feet are the default."""
    from mjx_push.physics import Physics
    from mjx_push.scenes import calibrate

    feet = Physics()
    mesh = calibrate.turn_c("blue_square", 10.0, feet.replace(support="mesh"))
    assert mesh.rate_deg_per_mm < 0.7 * calibrate.turn_c("blue_square", 10.0, feet).rate_deg_per_mm


@pytest.mark.parametrize("name", ["blue_square", "mustard_bottle", "mug"])
@pytest.mark.parametrize("kind", surfaces.SURFACE_KINDS)
def test_shipped_mjcf_is_the_physics_the_simulator_runs(name, kind):
    """Each exported scene (scenes/mjcf, what a user opens in mujoco.viewer) has the runtime model's options and
    contact pairs: the default physics config, built the way the engine builds it."""
    from mjx_push.physics import Physics

    shipped = mujoco.MjModel.from_xml_path(str(export.DEFAULT_OUT / f"{name}_{kind}.xml"))
    runtime, _ = builder.build_model(name, kind, Physics())
    for f in ("timestep", "iterations", "ls_iterations", "cone", "impratio", "integrator", "solver", "tolerance"):
        assert getattr(shipped.opt, f) == getattr(runtime.opt, f), f
    assert shipped.npair == runtime.npair
    for f in ("pair_dim", "pair_friction", "pair_solref", "pair_solimp", "pair_margin", "pair_gap"):
        np.testing.assert_allclose(getattr(shipped, f), getattr(runtime, f), rtol=1e-6, err_msg=f)
    np.testing.assert_allclose(shipped.body_mass, runtime.body_mass, rtol=1e-6)
    assert shipped.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC and shipped.pair_dim.max() == Physics().tip_condim
