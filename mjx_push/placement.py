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
from mjx_push.scenes import surfaces as scene_surfaces

PLACEMENT_MODES = ("face", "corner", "yaw")
#: Bisection steps of the contact distance along the axis (from the 0.25 mm grid: 0.25 / 2**30 mm) and how many
#: of them each vectorised distance call covers (2**6 - 1 points a call).
BISECT_STEPS = 30
BISECT_LEVELS = 6


@dataclasses.dataclass(frozen=True)
class Placement:
    """How the object faces the tip.

    ``mode``: ``face`` (the side whose outward normal is nearest the object's
    -x faces the tip, turned by ``angle_deg``), ``corner`` (the outline vertex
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
    part = max(spec.parts, key=lambda p: p.volume_mm3)
    v = np.asarray(part.vertices_mm, np.float64)
    e = np.roll(v, -1, axis=0) - v
    normals = np.stack([e[:, 1], -e[:, 0]], 1) / np.linalg.norm(e, axis=1, keepdims=True)
    k = int(np.argmax(normals @ np.array([-1.0, 0.0])))
    return 0.5 * (v[k] + v[(k + 1) % len(v)]), normals[k]


def _tilt_to(n):
    """Smallest rotation taking world z to unit normal ``n``."""
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(z, n)
    s, c = np.linalg.norm(axis), float(z @ n)
    if s < 1e-12:
        return np.eye(3)
    k = axis / s
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + s * K + (1 - c) * K @ K


def surface_point_b_mm(surface, xy_b_mm):
    """Base-frame surface point (mm) and its upward unit normal below base ``(x, y)``."""
    x, y = float(xy_b_mm[0]), float(xy_b_mm[1])
    w = frames.base_point_to_work_np(np.array([x, y, 0.0]))
    y_w, z_w = w[1], w[2]
    h = lambda yy, zz: float(scene_surfaces.surface_x_w_mm(surface, yy, zz))  # noqa: E731
    d = 0.5
    dh_dy = (h(y_w + d, z_w) - h(y_w - d, z_w)) / (2 * d)
    dh_dz = (h(y_w, z_w + d) - h(y_w, z_w - d)) / (2 * d)
    top = frames.work_point_to_base_np(np.array([h(y_w, z_w), y_w, z_w]))
    n_w = np.array([1.0, -dh_dy, -dh_dz])
    n_w /= np.linalg.norm(n_w)
    n_b = frames.work_frame_np()[:3, :3] @ n_w
    return top, n_b


def bisect_last(within, lo: float, width: float, steps: int = BISECT_STEPS, levels: int = BISECT_LEVELS) -> float:
    """The upper end of ``steps`` bisection steps on ``[lo, lo + width]`` for the boundary of the predicate
    ``within(s (n,)) -> (n,) bool`` (True at ``lo``). Each call of ``within`` evaluates, at once, all the points
    that ``levels`` steps could visit (the dyadic points of the interval) and the steps then walk them: the same
    points and result as one call per step, in ``steps / levels`` calls."""
    hi = lo + width
    while steps > 0:
        k = min(levels, steps)
        m = 1 << k
        grid = lo + (hi - lo) * np.arange(m + 1) / m  # the bisection midpoints, exactly (dyadic)
        ok = within(grid[1:-1])
        i, j = 0, m
        for _ in range(k):
            mid = (i + j) // 2
            i, j = (mid, j) if ok[mid - 1] else (i, mid)
        lo, hi = grid[i], grid[j]
        steps -= k
    return float(hi)


def matrix_to_quat_f32(R) -> np.ndarray:
    """:func:`geometry.matrix_to_quat` of one rotation matrix in NumPy float32, op for op as XLA evaluates it on the
    CPU (the same values, without JAX's per-op dispatch and per-shape compiles)."""
    R = np.asarray(R, np.float32)
    m00, m11, m22 = R[0, 0], R[1, 1], R[2, 2]
    tr = m00 + m11 + m22
    one = np.float32(1)
    cands = np.array([
        [one + tr, R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]],
        [R[2, 1] - R[1, 2], one + m00 - m11 - m22, R[0, 1] + R[1, 0], R[0, 2] + R[2, 0]],
        [R[0, 2] - R[2, 0], R[0, 1] + R[1, 0], one - m00 + m11 - m22, R[1, 2] + R[2, 1]],
        [R[1, 0] - R[0, 1], R[0, 2] + R[2, 0], R[1, 2] + R[2, 1], one - m00 - m11 + m22],
    ], np.float32)
    q = cands[int(np.argmax(np.array([tr, m00, m11, m22], np.float32)))]
    qq = q * q
    n2 = ((qq[0] + qq[1]) + qq[2]) + qq[3]
    q = q * (one / (np.sqrt(n2) if n2 > 0 else np.float32(0)))  # XLA divides by a broadcast norm so
    return -q if q[0] < 0 else q


def place_object(T_BS_mm, spec, surface, placement: Placement, prisms: contact.PrismSet | None = None):
    """``(qpos (7,) [m, quat wxyz], T_BO (4, 4) mm)`` of ``spec`` in front of the tip at ``T_BS_mm``."""
    T_BS = np.asarray(T_BS_mm, np.float64)
    prisms = prisms if prisms is not None else contact.prism_set(spec.parts)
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
    base_xy = tip[:2] - R2 @ ref + lateral
    s_grid = np.arange(0.0, 400.0, 0.25)
    target = 20.0 + placement.gap_mm

    def frame_at(s):
        xy = base_xy + s * a[:2]
        top, n = surface_point_b_mm(surface, xy)
        R = _tilt_to(n) @ np.array([[R2[0, 0], R2[0, 1], 0], [R2[1, 0], R2[1, 1], 0], [0, 0, 1.0]])
        T = np.eye(4)
        T[:3, :3] = R
        T[:3, 3] = top
        return T

    def slide(T_frame):
        """Distance along the axis at which the object, tilted like ``T_frame``, just touches the tip."""
        R, h = T_frame[:3, :3], T_frame[2, 3]

        def within(s):
            o = np.concatenate([base_xy + s[:, None] * a[:2], np.full((len(s), 1), h)], 1)
            return contact.distance_np(prisms, (tip - o) @ R) <= target

        inside = np.nonzero(within(s_grid))[0]
        if len(inside) == 0:
            raise ValueError("placement: the object does not cross the sensor axis; reduce |offset_mm|")
        return bisect_last(within, s_grid[inside[-1]], 0.25)

    # The surface is smooth on the scale of an object: slide with the tilt of a
    # first estimate of the resting place, then once more with the tilt there.
    reach = float(np.max(np.linalg.norm(np.asarray(scene_objects.object_outline_mm(spec)), axis=1)))
    T_est = frame_at(reach + 20.0)
    for _ in range(2):
        hi = slide(T_est)
        T_est = frame_at(hi)
    T_BO = T_est
    T_BO[:3, 3] += T_BO[:3, 2] * 0.5  # drop onto the foam from 0.5 mm
    q = matrix_to_quat_f32(T_BO[:3, :3]).astype(np.float64)
    qpos = np.concatenate([T_BO[:3, 3] / 1000.0, q])
    return qpos, T_BO
