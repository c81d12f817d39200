"""Objects of your own outside ``mjx-push run``: the tactile renderer and the shipped CNN at a T block's internal
corner, ``mjx-push deploy --robot sim`` pushing an object file, the videos' outlines, and union scenes."""

import json
import math
from pathlib import Path

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
import shapely
from shapely import affinity

from mjx_push import contact
from mjx_push.hardware import deploy_cli
from mjx_push.hardware.runlog import read_run
from mjx_push.scenes import catalog, polygons, union
from mjx_push.scenes.object_files import object_from_mapping
from mjx_push.tactile import dataset as ds
from mjx_push.tactile import pipeline
from mjx_push.tactile import render as rnd

EXAMPLES = Path(__file__).resolve().parents[1] / "scenes" / "examples"
CFG = rnd.RenderConfig()
#: Skin points this close (mm) to the T's boundary are left out of the support comparison (float32 SDF).
BOUNDARY_BAND_MM = 0.05
#: The internal corner's two contacts move the markers by more than this (px, noise-free) against a flat face at
#: the same contact label (tests/test_tactile_render.py's threshold for edges and corners).
MIN_GEOMETRY_SHIFT_PX = 3.0
#: The shipped CNN on a face of the T, against the true depth (the deploy test's tolerance on the blue square).
CNN_DEPTH_TOL_MM = 0.5
#: The tip centre's distance from the internal corner along the corner's bisector (mm): 26 / sqrt(2) = 18.4 mm
#: from each face, so the 20 mm tip presses 1.6 mm into both.
CORNER_STANDOFF_MM = 26.0


def t_block():
    return object_from_mapping("objects/t_block.yaml", EXAMPLES)


def sensor_pose(centre_mm, inward_xy) -> np.ndarray:
    """``T_OS``: the tip centre at ``centre_mm`` (object frame), its axis (sensor +z) horizontal along
    ``inward_xy`` (into the object), sensor +x up (object +z)."""
    z = np.r_[np.asarray(inward_xy, np.float64) / np.linalg.norm(inward_xy), 0.0]
    x = np.array([0.0, 0.0, 1.0])
    T = np.eye(4)
    T[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    T[:3, 3] = centre_mm
    return T


def internal_corner_pose(spec) -> np.ndarray:
    """The tip in the T's internal corner where the bar's +x face meets the stem's +y face."""
    bar, stem = (np.asarray(p.vertices_mm) for p in spec.parts)
    if bar[:, 1].max() < stem[:, 1].max():
        bar, stem = stem, bar
    corner = np.array([bar[:, 0].max(), stem[:, 1].max()])
    out = np.array([1.0, 1.0]) / math.sqrt(2.0)
    return sensor_pose(np.r_[corner + CORNER_STANDOFF_MM * out, 20.0], -out)


def skin_points(cfg):
    """The renderer's skin grid, built here from its definition (azimuthal-equidistant map of the ``(u, v)`` grid
    onto the hemisphere): points ``(G, G, 3)``, inward ray directions and which lie on the dome."""
    g = np.linspace(-cfg.skin_half_extent_mm, cfg.skin_half_extent_mm, cfg.skin_grid)
    u, v = np.meshgrid(g, g, indexing="ij")
    rho, R = np.hypot(u, v), cfg.tip_radius_mm
    th, phi = rho / R, np.arctan2(v, u)
    X = R * np.stack([np.sin(th) * np.cos(phi), np.sin(th) * np.sin(phi), np.cos(th)], -1)
    return X, -X / R, rho <= R * math.pi / 2


def test_renderer_and_cnn_see_the_internal_corner():
    spec = t_block()
    prisms = contact.prism_set(spec.parts)
    T_OS = internal_corner_pose(spec)
    delta = np.asarray(jax.jit(rnd.skin_indentation, static_argnums=0)(CFG, jnp.asarray(T_OS, jnp.float32), prisms))
    # where the skin is indented is where the undeformed skin lies inside the T (shapely), on the dome
    X, _, on_dome = skin_points(CFG)
    p = X @ T_OS[:3, :3].T + T_OS[:3, 3]
    t = shapely.union_all([shapely.Polygon(q.vertices_mm) for q in spec.parts])
    inside = shapely.contains_xy(t, p[..., 0], p[..., 1]) & (p[..., 2] > 0) & (p[..., 2] < 40) & on_dome
    far = shapely.distance(t.exterior, shapely.points(p[..., :2])) > BOUNDARY_BAND_MM
    np.testing.assert_array_equal(delta[far] > 0, inside[far])
    # two contacts: the skin is pressed into the bar (left of the corner) and into the stem (below it)
    corner = T_OS[:2, 3] - CORNER_STANDOFF_MM / math.sqrt(2.0)
    assert np.any(inside & (p[..., 0] < corner[0])) and np.any(inside & (p[..., 1] < corner[1]))
    # the markers tell the corner from a flat face at the same contact label
    label = np.asarray(contact.contact_pose(jnp.asarray(T_OS, jnp.float32), jnp.eye(4), prisms)[0])[2:5]
    assert 1.0 < label[0] < 2.0, label
    markers = jax.jit(rnd.render_markers, static_argnums=0)
    c_t, _ = markers(CFG, jnp.asarray(T_OS, jnp.float32), prisms, jnp.zeros(2))
    c_f, _ = markers(CFG, ds.flat_contact_transform(jnp.asarray(label)), ds.flat_surface(), jnp.zeros(2))
    assert np.linalg.norm(np.asarray(c_t - c_f), axis=1).max() > MIN_GEOMETRY_SHIFT_PX
    # the shipped CNN: finite at the corner, and right about the depth on the bar's back face
    graphdef, state, meta = pipeline.load_default()
    estimate = jax.jit(pipeline.make_estimator(graphdef, meta))
    back = float(np.asarray(spec.parts[0].vertices_mm)[:, 0].min())
    T_face = sensor_pose([back - 18.0, 0.0, 20.0], [1.0, 0.0])  # 2 mm into the bar's back, mid-height
    got = [
        np.asarray(estimate(state, jnp.asarray(T, jnp.float32), prisms, jnp.zeros(2), jax.random.key(3)))
        for T in (T_OS, T_face)
    ]
    assert np.all(np.isfinite(got))
    true_z = float(contact.contact_pose(jnp.asarray(T_face, jnp.float32), jnp.eye(4), prisms)[0][2])
    assert true_z == pytest.approx(2.0, abs=1e-3)
    assert abs(got[1][0] - true_z) < CNN_DEPTH_TOL_MM, (got[1], true_z)


def test_deploy_sim_pushes_an_object_file(tmp_path, capsys):
    log = tmp_path / "run"
    obj = str(EXAMPLES / "objects" / "t_block.yaml")
    code = deploy_cli.main(
        [
            "--robot",
            "sim",
            "--perception",
            "oracle",
            "--object",
            obj,
            "--target",
            "0,0,150,0,0,0",
            "--max-moves",
            "40",
            "--log",
            str(log),
            "--quiet",
            "--frame-timeout-s",
            "10",
            "--max-frame-age-s",
            "5",
        ]
    )
    out = capsys.readouterr()
    assert code == 0, out.err  # reached: the sensor within 20 mm of a target 150 mm ahead
    meta = json.loads((log / "meta.json").read_text())
    assert (meta["sim"]["object"], meta["sim"]["object_arg"]) == ("t_block", obj)
    run = read_run(log)
    o = np.array([r["sim"]["object_w_mm"] for r in run.moves])
    assert np.linalg.norm(o[-1, 1:] - o[0, 1:]) > 80.0, o  # the T went along with the tip (~130 mm)
    depth = np.array([r["sim"]["contact"][2] for r in run.moves if r["sim"]["contact"] is not None])
    assert len(depth) and np.all((depth > 0.5) & (depth < 6.0)), depth  # in contact on every tap
    assert deploy_cli.main(["--robot", "sim", "--object", "teapot", "--log", str(tmp_path / "x")]) == 2
    assert "--object: unknown built-in 'teapot'" in capsys.readouterr().err


def work_quat(heading_deg) -> np.ndarray:
    """The work-frame quaternion of an object resting flat (its z along work +x) with its +x axis at
    ``heading_deg`` in the work (y, z) plane."""
    h = np.deg2rad(heading_deg)
    R = np.column_stack([[0.0, np.cos(h), np.sin(h)], [0.0, -np.sin(h), np.cos(h)], [1.0, 0.0, 0.0]])
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, R.ravel())
    return q


def test_video_overlay_draws_the_true_outline():
    from mjx_push.physics import Physics
    from mjx_push.scenario import Sheet
    from mjx_push.viz import record
    from mjx_push.viz import render as scene_render

    spec = t_block()
    n, heading, pos = 3, 30.0, np.array([0.0, 100.0, 200.0])
    moves = {
        "active": np.ones(n, bool),
        "sensor_pos_w": np.tile(pos, (n, 1)),
        "object_pos_w": np.tile(pos, (n, 1)),
        "object_quat_w": np.tile(work_quat(heading), (n, 1)),
    }
    rt = record.RecordedTrial(
        "t", "t", spec, Sheet().surfaces()["planar"], Physics(), np.zeros(6), "reached", 1.0, moves
    )
    ov = scene_render.overlay(rt, outline_every=2)
    assert [k for k, _ in ov.outlines] == [0, 2] and all(len(loop) == 8 for _, loop in ov.outlines)  # a T, not its hull
    ring = polygons.top_view_outlines_mm(spec)[0]
    got = shapely.Polygon(scene_render.outline_yz(spec, pos, work_quat(heading), ring))
    want = affinity.translate(
        affinity.rotate(
            shapely.union_all([shapely.Polygon(p.vertices_mm) for p in spec.parts]), heading, origin=(0, 0)
        ),
        pos[1],
        pos[2],
    )
    assert shapely.symmetric_difference(got, want).area < 1e-6 * want.area


def test_union_scenes_grow_for_objects_that_do_not_fit():
    """``build_union`` sizes its slots to the objects it is given: an object that does not fit the built-ins'
    union (``slot_misfit`` says why) makes a larger one, never a silently wrong one."""
    u_channel = object_from_mapping("objects/u_channel.yaml", EXAMPLES)
    base = union.build_union(["blue_square", "mug", "mustard_bottle"])
    assert "3 prisms" in union.slot_misfit(base, u_channel)
    grown = union.build_union(["blue_square", "mug", "mustard_bottle", u_channel])
    assert (base.mesh_slots, grown.mesh_slots) == (2, 3)
    assert union.slot_misfit(grown, u_channel) is None
    assert union.slot_misfit(grown, catalog.BUILTIN_OBJECTS["mug"]) is None
