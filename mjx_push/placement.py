"""Placing an object in front of the TacTip at a trial's start (set-up code, NumPy).

The paper places each object directly in front of the sensor tip: in
Experiment 1 with its nearest side facing the sensor at a contact offset along
that side and a contact angle; in Experiment 2 "in the least favourable
(unstable) configuration such that an external corner of the object was
centred on the sensor tip"; in Experiment 3 at a random orientation. All three
are one procedure here: choose the object's yaw and which of its points faces
the tip, put that point on the sensor axis (shifted sideways by the contact
offset), then slide the object along the axis until it just touches the
undeformed tip (``gap_mm`` short of contact), resting on the local surface and
tilted with its slope.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from mjx_push import contact, frames
from mjx_push.scenes import objects as scene_objects
from mjx_push.scenes import polygons as scene_polygons
from mjx_push.scenes import surfaces as scene_surfaces

PLACEMENT_MODES = ("face", "corner", "yaw")
#: Bisection steps of the contact distance along the axis (from the 0.25 mm grid: 0.25 / 2**30 mm) and how many
#: of them each vectorised distance call covers (2**6 - 1 points a call).
BISECT_STEPS = 30
BISECT_LEVELS = 6
#: Where along the sensor axis (mm, from the reference point's start) the object is tried before the bisection.
S_STEP_MM = 0.25
S_GRID_MM = np.arange(0.0, 400.0, S_STEP_MM)
#: The slide grid is evaluated at every this many points and where those could not rule a point out
#: (:func:`last_within`), with this margin (mm) for the distance's float32 rounding.
COARSE_EVERY = 16
LIPSCHITZ_MARGIN_MM = 0.01


@dataclasses.dataclass(frozen=True)
class Placement:
    """How the object faces the tip.

    ``mode``: ``face`` (the side whose outward normal is nearest the object's
    -x faces the tip, turned by ``angle_deg``; a side of the largest part, or of
    the footprint's true outline where several parts rest on the surface), ``corner`` (the outline vertex
    nearest the object's -x direction points at the tip, turned by
    ``angle_deg``), or ``yaw`` (the object's x axis at ``angle_deg`` from the
    sensor's heading; the footprint centroid on the axis). ``offset_mm`` moves
    the object to the sensor's -y side, i.e. the tip meets it ``offset_mm``
    along the sensor's +y from the reference point.
    """

    mode: str = "face"
    offset_mm: float = 0.0
    angle_deg: float = 0.0
    gap_mm: float = 0.5

    def __post_init__(self):
        if self.mode not in PLACEMENT_MODES:
            raise ValueError(f"placement.mode: {self.mode!r} is not one of {list(PLACEMENT_MODES)}")


def _rot2(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s], [s, c]])


def _angle(v):
    return float(np.arctan2(v[1], v[0]))


def _reference(spec, mode):
    """Object-frame (xy) reference point and the direction (object frame) that must face the tip."""
    if mode == "yaw":
        return np.zeros(2), np.array([-1.0, 0.0])
    if mode == "corner":
        hull = scene_objects.object_outline_mm(spec)
        k = int(np.argmax(hull @ np.array([-1.0, 0.0]) / np.linalg.norm(hull, axis=1)))
        v = hull[k]
        return v, v / np.linalg.norm(v)
    z0 = min(p.z_min_mm for p in spec.parts)
    if sum(p.z_min_mm == z0 for p in spec.parts) > 1:  # a footprint of several parts (a T, an L): its true outline
        v = scene_polygons.footprint_outline_mm(spec)
    else:
        v = np.asarray(max(spec.parts, key=lambda p: p.volume_mm3).vertices_mm, np.float64)
    e = np.roll(v, -1, axis=0) - v
    normals = np.stack([e[:, 1], -e[:, 0]], 1) / np.linalg.norm(e, axis=1, keepdims=True)
    k = int(np.argmax(normals @ np.array([-1.0, 0.0])))
    return 0.5 * (v[k] + v[(k + 1) % len(v)]), normals[k]


def _tilt_to(n):
    """Smallest rotations ``(..., 3, 3)`` taking world z to unit normals ``n (..., 3)``."""
    n = np.asarray(n, np.float64)
    axis = np.cross(np.array([0.0, 0.0, 1.0]), n)
    s, c = np.linalg.norm(axis, axis=-1), n[..., 2]
    k = axis / np.where(s < 1e-12, 1.0, s)[..., None]
    zero = np.zeros_like(s)
    K = np.stack(
        [
            np.stack([zero, -k[..., 2], k[..., 1]], -1),
            np.stack([k[..., 2], zero, -k[..., 0]], -1),
            np.stack([-k[..., 1], k[..., 0], zero], -1),
        ],
        -2,
    )
    R = np.eye(3) + s[..., None, None] * K + (1 - c)[..., None, None] * (K @ K)
    return np.where((s < 1e-12)[..., None, None], np.eye(3), R)


def surface_point_b_mm(surface, xy_b_mm):
    """Base-frame surface points (mm) and their upward unit normals ``(..., 3)`` below base ``(x, y) (..., 2)``."""
    xy = np.asarray(xy_b_mm, np.float64)[..., :2]
    w = frames.base_point_to_work_np(np.concatenate([xy, np.zeros(xy.shape[:-1] + (1,))], -1))
    y_w, z_w = w[..., 1], w[..., 2]
    h = lambda yy, zz: np.asarray(scene_surfaces.surface_x_w_mm(surface, yy, zz), np.float64)  # noqa: E731
    d = 0.5
    dh_dy = (h(y_w + d, z_w) - h(y_w - d, z_w)) / (2 * d)
    dh_dz = (h(y_w, z_w + d) - h(y_w, z_w - d)) / (2 * d)
    top = frames.work_point_to_base_np(np.stack([h(y_w, z_w), y_w, z_w], -1))
    n_w = np.stack([np.ones_like(dh_dy), -dh_dy, -dh_dz], -1)
    n_w /= np.linalg.norm(n_w, axis=-1, keepdims=True)
    return top, n_w @ frames.work_frame_np()[:3, :3].T


def bisect_last(within, lo, width: float, steps: int = BISECT_STEPS, levels: int = BISECT_LEVELS):
    """The upper ends of ``steps`` bisection steps on ``[lo, lo + width]`` (``lo``: a number or an array of them,
    one interval each) for the boundary of ``within(s (..., m)) -> (..., m) bool`` (True at ``lo``). Each call of
    ``within`` evaluates, at once, all the points that ``levels`` steps could visit (the dyadic points of each
    interval) and the steps then walk them: the same points and results as one call a step, in ``steps / levels``
    calls for every interval together."""
    lo = np.asarray(lo, np.float64)
    hi = lo + width
    while steps > 0:
        k = min(levels, steps)
        m = 1 << k
        grid = lo[..., None] + (hi - lo)[..., None] * np.arange(m + 1) / m  # the bisection midpoints, exactly
        ok = within(grid[..., 1:-1])
        i, j = np.zeros(lo.shape, int), np.full(lo.shape, m)
        for _ in range(k):
            mid = (i + j) // 2
            up = np.take_along_axis(ok, (mid - 1)[..., None], -1)[..., 0]
            i, j = np.where(up, mid, i), np.where(up, j, mid)
        lo, hi = (np.take_along_axis(grid, x[..., None], -1)[..., 0] for x in (i, j))
        steps -= k
    return hi


def matrix_to_quat_f32(R) -> np.ndarray:
    """:func:`geometry.matrix_to_quat` of one rotation matrix in NumPy float32, op for op as XLA evaluates it on the
    CPU (the same values, without JAX's per-op dispatch and per-shape compiles)."""
    R = np.asarray(R, np.float32)
    m00, m11, m22 = R[0, 0], R[1, 1], R[2, 2]
    tr = m00 + m11 + m22
    one = np.float32(1)
    cands = np.array(
        [
            [one + tr, R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]],
            [R[2, 1] - R[1, 2], one + m00 - m11 - m22, R[0, 1] + R[1, 0], R[0, 2] + R[2, 0]],
            [R[0, 2] - R[2, 0], R[0, 1] + R[1, 0], one - m00 + m11 - m22, R[1, 2] + R[2, 1]],
            [R[1, 0] - R[0, 1], R[0, 2] + R[2, 0], R[1, 2] + R[2, 1], one - m00 - m11 + m22],
        ],
        np.float32,
    )
    q = cands[int(np.argmax(np.array([tr, m00, m11, m22], np.float32)))]
    qq = q * q
    n2 = ((qq[0] + qq[1]) + qq[2]) + qq[3]
    q = q * (one / (np.sqrt(n2) if n2 > 0 else np.float32(0)))  # XLA divides by a broadcast norm so
    return -q if q[0] < 0 else q


def last_within(dist, n: int, grid, target, coarse: int = COARSE_EVERY, margin: float = LIPSCHITZ_MARGIN_MM):
    """Per row ``i < n``, the last index ``j`` of the ascending ``grid`` with ``dist(i, grid[j]) <= target[i]``:
    the answer of evaluating every grid point, from every ``coarse``-th point and the few others that could be
    within. ``dist(rows, s)`` is the distance of the points ``s`` (broadcast with ``rows``) along a unit-speed line,
    so it changes by at most ``|ds|`` between two (1-Lipschitz); ``margin`` covers its float32 rounding."""
    g = len(grid)
    ci = np.unique(np.r_[np.arange(0, g, coarse), g - 1])
    rows = np.arange(n)[:, None]
    dc = dist(rows, np.broadcast_to(grid[ci], (n, len(ci))))
    j = np.arange(g)
    kl = np.searchsorted(ci, j, side="right") - 1
    kr = np.minimum(kl + 1, len(ci) - 1)
    lower = np.maximum(dc[:, kl] - (grid[j] - grid[ci[kl]]), dc[:, kr] - (grid[ci[kr]] - grid[j])) - margin
    r, c = np.nonzero(lower <= target[:, None])
    d = np.full((n, g), np.inf, np.float32)
    d[r, c] = dist(r, grid[c])
    ok = d <= target[:, None]
    if not ok.any(1).all():
        raise ValueError("placement: the object does not cross the sensor axis; reduce |offset_mm|")
    return g - 1 - np.argmax(ok[:, ::-1], 1)


def _facing(T_BS, spec, placement: Placement):
    """``(axis a (3,), yaw rotation (2, 2), base xy (2,))``: the object's yaw and where its reference point starts
    (slide 0) for the sensor pose ``T_BS``."""
    a = T_BS[:3, 2].copy()
    a[2] = 0.0
    if np.linalg.norm(a) < 1e-6:
        raise ValueError("placement: the sensor axis is vertical; the object cannot be placed in front of it")
    a /= np.linalg.norm(a)
    lat = np.array([-a[1], a[0]])  # horizontal left of the axis
    ref, facing = _reference(spec, placement.mode)
    if placement.mode == "yaw":
        yaw = _angle(a[:2]) + np.deg2rad(placement.angle_deg)
    else:
        yaw = _angle(-a[:2]) - _angle(facing) + np.deg2rad(placement.angle_deg)
    R2 = _rot2(yaw)
    tip = T_BS[:3, 3]
    sensor_y = T_BS[:2, 1] / max(np.linalg.norm(T_BS[:2, 1]), 1e-9)
    lateral = -placement.offset_mm * (sensor_y if abs(sensor_y @ lat) > 0.5 else lat)
    return a, R2, tip[:2] - R2 @ ref + lateral


def place_objects(T_BS_mm, spec, surfaces, placements, prisms: contact.PrismSet | None = None):
    """``(qpos (n, 7) [m, quat wxyz], T_BO (n, 4, 4) mm)`` of ``spec`` in front of the tip at each sensor pose
    ``T_BS_mm (n, 4, 4)``, on ``surfaces[i]`` as ``placements[i]``: every trial of a shard in the same NumPy calls
    (what one trial costs is mostly per-call overhead)."""
    T_BS = np.asarray(T_BS_mm, np.float64).reshape(-1, 4, 4)
    n = len(T_BS)
    if not (len(surfaces) == len(placements) == n):
        raise ValueError(f"placement: {n} sensor poses, {len(surfaces)} surfaces and {len(placements)} placements")
    prisms = prisms if prisms is not None else contact.prism_set(spec.parts)
    a, R2, base_xy = (
        np.stack(x) for x in zip(*(_facing(T, spec, p) for T, p in zip(T_BS, placements, strict=True)), strict=True)
    )
    Rz = np.zeros((n, 3, 3))
    Rz[:, :2, :2], Rz[:, 2, 2] = R2, 1.0
    tip = T_BS[:, :3, 3]
    target = 20.0 + np.array([p.gap_mm for p in placements])
    by_surface = {}
    for i, surface in enumerate(surfaces):
        by_surface.setdefault(surface, []).append(i)

    def frame_at(s):
        xy = base_xy + s[:, None] * a[:, :2]
        top, nrm = np.zeros((n, 3)), np.zeros((n, 3))
        for surface, idx in by_surface.items():
            top[idx], nrm[idx] = surface_point_b_mm(surface, xy[idx])
        T = np.tile(np.eye(4), (n, 1, 1))
        T[:, :3, :3] = _tilt_to(nrm) @ Rz
        T[:, :3, 3] = top
        return T

    def slide(T_frame):
        """Distances along the axes at which the objects, tilted like ``T_frame``, just touch the tips."""
        R, h = T_frame[:, :3, :3], T_frame[:, 2, 3]

        def dist(rows, s):
            """Object distance of tip ``rows`` (broadcast with ``s``) at slides ``s``."""
            rows = np.broadcast_to(rows, np.shape(s))
            v = np.concatenate(
                [tip[rows, :2] - (base_xy[rows] + s[..., None] * a[rows, :2]), (tip[rows, 2] - h[rows])[..., None]], -1
            )
            Rr = R[rows]
            p = v[..., 0, None] * Rr[..., 0, :] + v[..., 1, None] * Rr[..., 1, :] + v[..., 2, None] * Rr[..., 2, :]
            return contact.distance_np(prisms, p)

        last = last_within(dist, n, S_GRID_MM, target)
        return bisect_last(lambda s: dist(np.arange(n)[:, None], s) <= target[:, None], S_GRID_MM[last], S_STEP_MM)

    # The surface is smooth on the scale of an object: slide with the tilt of a
    # first estimate of the resting place, then once more with the tilt there.
    reach = float(np.max(np.linalg.norm(np.asarray(scene_objects.object_outline_mm(spec)), axis=1)))
    T_BO = frame_at(np.full(n, reach + 20.0))
    for _ in range(2):
        T_BO = frame_at(slide(T_BO))
    T_BO[:, :3, 3] += T_BO[:, :3, 2] * 0.5  # drop onto the foam from 0.5 mm
    q = np.stack([matrix_to_quat_f32(R) for R in T_BO[:, :3, :3]]).astype(np.float64)
    return np.concatenate([T_BO[:, :3, 3] / 1000.0, q], 1), T_BO


def place_object(T_BS_mm, spec, surface, placement: Placement, prisms: contact.PrismSet | None = None):
    """``(qpos (7,) [m, quat wxyz], T_BO (4, 4) mm)`` of ``spec`` in front of the tip at ``T_BS_mm``
    (:func:`place_objects` of one trial)."""
    qpos, T_BO = place_objects(np.asarray(T_BS_mm, np.float64)[None], spec, [surface], [placement], prisms)
    return qpos[0], T_BO[0]
