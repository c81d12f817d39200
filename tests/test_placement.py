"""Objects start just touching the tip, in the requested orientation (face, corner, random yaw)."""

import jax.numpy as jnp
import numpy as np
import pytest

from mjx_push import contact, placement, randomize
from mjx_push.reproduce import config as rconfig
from mjx_push.reproduce import plan as rplan
from mjx_push.scenes import catalog, objects

GAP_TOL_MM = 0.05
ANGLE_TOL_DEG = 0.5


def _start(surface="planar", pose=(0, 0, 0, 0, 0, 0)):
    return randomize.start_matrix(pose, surface)


@pytest.mark.parametrize("name", ["blue_square", "yellow_triangle", "circle", "mug"])
@pytest.mark.parametrize("mode", ["face", "corner", "yaw"])
def test_object_just_touches_tip(name, mode):
    spec = catalog.BUILTIN_OBJECTS[name]
    T = _start()
    pl = placement.Placement(mode=mode, angle_deg=30.0 if mode == "yaw" else 0.0)
    _, T_BO = placement.place_object(T, spec, "planar", pl)
    c, n = contact.contact_pose(
        jnp.asarray(T, jnp.float32), jnp.asarray(T_BO, jnp.float32), contact.prism_set(spec.parts)
    )
    assert float(c[2]) == pytest.approx(-pl.gap_mm, abs=GAP_TOL_MM)
    # The object is in front of the tip: the contact normal opposes the sensor axis.
    assert float(np.asarray(n) @ T[:3, 2]) < -0.5


def test_face_mode_is_perpendicular_and_angle_turns_it():
    spec = catalog.BUILTIN_OBJECTS["blue_square"]
    T = _start()
    prisms = contact.prism_set(spec.parts)
    for angle in (-20.0, 0.0, 20.0):
        _, T_BO = placement.place_object(T, spec, "planar", placement.Placement("face", 0.0, angle))
        c, _ = contact.contact_pose(jnp.asarray(T, jnp.float32), jnp.asarray(T_BO, jnp.float32), prisms)
        assert abs(float(c[3])) == pytest.approx(abs(angle), abs=ANGLE_TOL_DEG)


def test_offset_moves_object_sideways():
    spec = catalog.BUILTIN_OBJECTS["blue_square"]
    T = _start()
    _, T0 = placement.place_object(T, spec, "planar", placement.Placement("face", 0.0, 0.0))
    _, T1 = placement.place_object(T, spec, "planar", placement.Placement("face", 20.0, 0.0))
    d = T1[:3, 3] - T0[:3, 3]
    assert float(d @ T[:3, 1]) == pytest.approx(-20.0, abs=0.1)
    assert float(d @ T[:3, 2]) == pytest.approx(0.0, abs=0.1)


def test_corner_mode_points_a_vertex_at_the_tip():
    spec = catalog.BUILTIN_OBJECTS["blue_square"]
    T = _start()
    _, T_BO = placement.place_object(T, spec, "planar", placement.Placement("corner"))
    outline = objects.object_outline_mm(spec)
    world = (T_BO[:3, :2] @ outline.T).T + T_BO[:3, 3]
    d = np.linalg.norm((world - T[:3, 3])[:, :2], axis=1)  # horizontal: the outline lies at the base
    assert d.min() == pytest.approx(20.5, abs=0.1)


def test_curved_surface_rests_on_it():
    spec = catalog.BUILTIN_OBJECTS["red_square"]
    T = _start("convex")
    _, T_BO = placement.place_object(T, spec, "convex", placement.Placement("face"))
    top, n = placement.surface_point_b_mm("convex", T_BO[:2, 3])
    assert T_BO[2, 3] == pytest.approx(top[2] + 0.5, abs=0.5)
    assert float(T_BO[:3, 2] @ n) == pytest.approx(1.0, abs=1e-6)


def test_offset_too_large_is_refused():
    spec = catalog.BUILTIN_OBJECTS["red_square"]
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


@pytest.mark.parametrize("name", sorted(catalog.BUILTIN_OBJECTS))
def test_numpy_distance_matches_the_jax_sdf(name):
    """Placement's NumPy distance is :func:`contact.sdf`'s to float32 rounding (XLA's codegen order), on points
    inside, near and far from every built-in object."""
    ps = contact.prism_set(catalog.BUILTIN_OBJECTS[name].parts)
    pts = np.random.default_rng(0).normal(0.0, 60.0, (4000, 3)).astype(np.float32)
    d_jax = np.asarray(contact.sdf(ps, jnp.asarray(pts))[0])
    np.testing.assert_allclose(contact.distance_np(ps, pts), d_jax, rtol=0, atol=5e-5)
    assert contact.distance_np(ps, pts[:6].reshape(2, 3, 3)).shape == (2, 3)


def test_numpy_quaternion_matches_geometry():
    from mjx_push import geometry

    rng = np.random.default_rng(1)
    for k in range(300):
        Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        Q = Q * np.sign(np.linalg.det(Q))
        if k % 2:
            Q = np.diag([1.0, -1.0, -1.0]) @ Q  # turns near 180 deg: the other branches
        ref = np.asarray(geometry.matrix_to_quat(jnp.asarray(Q)))
        np.testing.assert_allclose(placement.matrix_to_quat_f32(Q), ref, rtol=0, atol=2.5e-7)


def _bisect_one_by_one(within, lo, width, steps=placement.BISECT_STEPS):
    hi = lo + width
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if within(np.array([mid]))[0] else (lo, mid)
    return hi


@pytest.mark.parametrize("levels", [1, 4, 6, 7])
def test_vectorised_bisection_visits_the_points_of_one_step_at_a_time(levels):
    """The same result as one predicate call a step, bit for bit, also for a predicate that is not monotone (float
    noise at a boundary) and for a step count that ``levels`` does not divide."""
    rng = np.random.default_rng(2)
    for _ in range(50):
        lo, edge = float(rng.integers(0, 1600)) * 0.25, rng.uniform(0.0, 0.25)
        noise = rng.uniform(0.0, 0.25, 5)

        def within(s, lo=lo, edge=edge, noise=noise):
            x = np.asarray(s) - lo
            return (x <= edge) | np.any(np.abs(x[..., None] - noise) < 1e-4, -1)

        assert placement.bisect_last(within, lo, 0.25, levels=levels) == _bisect_one_by_one(within, lo, 0.25)


# --- the set-up's placements against the algorithm before the NumPy placement (commit 4df5c0a) -------------------

_sdf_jit = None


def _old_surface_point(surface, xy):
    from mjx_push import frames
    from mjx_push.scenes import surfaces

    w = frames.base_point_to_work_np(np.array([float(xy[0]), float(xy[1]), 0.0]))
    h = lambda yy, zz: float(surfaces.surface_x_w_mm(surface, yy, zz))  # noqa: E731
    dh_dy = (h(w[1] + 0.5, w[2]) - h(w[1] - 0.5, w[2])) / 1.0
    dh_dz = (h(w[1], w[2] + 0.5) - h(w[1], w[2] - 0.5)) / 1.0
    top = frames.work_point_to_base_np(np.array([h(w[1], w[2]), w[1], w[2]]))
    n_w = np.array([1.0, -dh_dy, -dh_dz])
    return top, frames.work_frame_np()[:3, :3] @ (n_w / np.linalg.norm(n_w))


def _old_tilt_to(n):
    axis = np.cross([0.0, 0.0, 1.0], n)
    s, c = np.linalg.norm(axis), float(n[2])
    if s < 1e-12:
        return np.eye(3)
    k = axis / s
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + s * K + (1 - c) * K @ K


def _old_place_object(T_BS, spec, surface, pl, prisms):
    """The placement as it was: a jitted SDF on the 0.25 mm grid, then 30 one-point bisection steps, the
    quaternion in eager JAX."""
    import jax

    from mjx_push import geometry

    global _sdf_jit
    _sdf_jit = _sdf_jit or jax.jit(contact.sdf)
    a = T_BS[:3, 2].copy()
    a[2] = 0.0
    a /= np.linalg.norm(a)
    lat = np.array([-a[1], a[0]])
    ref, facing = placement._reference(spec, pl.mode)
    if pl.mode == "yaw":
        yaw = placement._angle(a[:2]) + np.deg2rad(pl.angle_deg)
    else:
        yaw = placement._angle(-a[:2]) - placement._angle(facing) + np.deg2rad(pl.angle_deg)
    R2 = placement._rot2(yaw)
    tip = T_BS[:3, 3]
    sensor_y = T_BS[:2, 1] / max(np.linalg.norm(T_BS[:2, 1]), 1e-9)
    base_xy = tip[:2] - R2 @ ref - pl.offset_mm * (sensor_y if abs(sensor_y @ lat) > 0.5 else lat)
    s_grid = np.arange(0.0, 400.0, 0.25)
    target = 20.0 + pl.gap_mm

    def frame_at(s):
        top, n = _old_surface_point(surface, base_xy + s * a[:2])
        T = np.eye(4)
        T[:3, :3] = _old_tilt_to(n) @ np.array([[R2[0, 0], R2[0, 1], 0], [R2[1, 0], R2[1, 1], 0], [0, 0, 1.0]])
        T[:3, 3] = top
        return T

    def dist(R, h, s):
        return np.asarray(
            _sdf_jit(prisms, jnp.asarray(R.T @ (tip - np.array([*(base_xy + s * a[:2]), h])), jnp.float32)[None])[0]
        )[0]

    def slide(T):
        R, h = T[:3, :3], T[2, 3]
        pts = np.array([R.T @ (tip - np.array([*(base_xy + s * a[:2]), h])) for s in s_grid])
        d = np.asarray(_sdf_jit(prisms, jnp.asarray(pts, jnp.float32))[0])
        lo = s_grid[np.nonzero(d <= target)[0][-1]]
        hi = lo + 0.25
        for _ in range(30):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if dist(R, h, mid) <= target else (lo, mid)
        return hi

    reach = float(np.max(np.linalg.norm(np.asarray(objects.object_outline_mm(spec)), axis=1)))
    T = frame_at(reach + 20.0)
    for _ in range(2):
        T = frame_at(slide(T))
    T[:3, 3] += T[:3, 2] * 0.5
    q = np.asarray(geometry.matrix_to_quat(jnp.asarray(T[:3, :3])), np.float64)
    return np.concatenate([T[:3, 3] / 1000.0, q]), T


#: How far a start pose may move from the old algorithm's (m): far below what a trial resolves.
SETUP_TOL_M = 1e-6


def test_set_up_places_like_the_old_algorithm():
    """A sample of the 710 trials of Experiments 1-3 (the first and last trials of every experiment and object,
    with their drawn jitters) starts where the old placement put them: the positions within float32 rounding of
    the bisection's boundary (at most 7.5e-9 m over all 710 trials), the quaternions to float32 rounding."""
    import dataclasses

    from mjx_push.scenes import surfaces

    cfg = rconfig.make_config(out="/tmp/unused", experiments=("exp1", "exp2", "exp3"))
    worst = 0.0
    for plan in rplan.plan_units(cfg):
        obj = catalog.BUILTIN_OBJECTS[plan.object]
        prisms = contact.prism_set(obj.parts)
        scene = type("S", (), {"object": obj, "prisms": prisms})
        task = rplan.setup_tasks(plan, cfg.seed, cfg)[0]
        specs, rand, seed = task[1], task[3], task[4]
        got = np.asarray(randomize.draw_params(scene, specs, None, rand, seed).object_qpos, np.float64)
        rng = np.random.default_rng(seed)
        for k, s in enumerate(specs):
            pl = dataclasses.replace(
                s.placement,
                offset_mm=s.placement.offset_mm + rng.normal(0, rand.offset_jitter_mm),
                angle_deg=s.placement.angle_deg + rng.normal(0, rand.angle_jitter_deg),
            )
            if k not in (0, 1, len(specs) - 1):
                continue
            surface = surfaces.resolve(s.surface, None)
            q_old, _ = _old_place_object(randomize.start_matrix(s.start_w, surface), obj, surface, pl, prisms)
            q_old = q_old.astype(np.float32).astype(np.float64)
            worst = max(worst, float(np.max(np.abs(got[k, :3] - q_old[:3]))))
            np.testing.assert_allclose(got[k, 3:], q_old[3:], rtol=0, atol=2.5e-7)
    assert worst < SETUP_TOL_M, worst


def test_trial_keys_are_jax_random_split():
    import jax

    for n in (1, 10, 26, 64, 65):
        np.testing.assert_array_equal(randomize.trial_keys(7 + n, n), jax.random.split(jax.random.PRNGKey(7 + n), n))


def test_shard_placement_equals_one_trial_at_a_time():
    """The trials of a shard placed together start where each one alone does (the same NumPy values)."""
    spec = catalog.BUILTIN_OBJECTS["mustard_bottle"]
    poses = [(0, 0, 0, 0, 0, 0), (0, -30, 40, 0, 0, 0), (0, 20, -30, 0, 0, 0)]
    surfaces = ["planar", "convex", "concave"]
    pls = [
        placement.Placement("yaw", 0.0, 30.0),
        placement.Placement("corner", 5.0, -10.0),
        placement.Placement("face", -5.0, 12.0),
    ]
    T = np.stack([_start(s, p) for s, p in zip(surfaces, poses, strict=True)])
    q_all, T_all = placement.place_objects(T, spec, surfaces, pls)
    for k in range(3):
        q, T_BO = placement.place_object(T[k], spec, surfaces[k], pls[k])
        np.testing.assert_array_equal(q, q_all[k])
        np.testing.assert_array_equal(T_BO, T_all[k])
