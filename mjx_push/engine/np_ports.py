"""NumPy (float64) ports of what the MJX trial computes besides physics, for the C MuJoCo backend.

Ports of :func:`mjx_push.control.step` (and :func:`mjx_push.schedule.scheduled_step`),
:func:`mjx_push.control.target_offset`, :func:`mjx_push.contact.contact_pose` (the oracle's true contact pose)
and the pose helpers they use, in plain NumPy so that the backend's worker processes need no JAX.
``tests/test_cmujoco.py`` checks every port against the JAX function on random inputs.
"""

from __future__ import annotations

import math

import numpy as np

from mjx_push.motion import quat_from_matrix

_TINY = np.finfo(np.float64).tiny
GAIN_FIELDS = (
    "kp",
    "ki",
    "kd",
    "int_clip",
    "align_kp",
    "align_ki",
    "align_kd",
    "align_clip",
    "approach_radius",
    "stop_radius",
    "reference_contact",
    "align_int_band",
)
SCHEDULE_FIELDS = ("near", "far", "blend_radius", "blend_width")


# --- poses (mm, deg, extrinsic xyz), as mjx_push.geometry ------------------------------------------------------


def _rot_x(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def _rot_y(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1.0, 0], [-s, 0, c]])


def _rot_z(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def atan2(y, x) -> float:
    """``atan2`` that is 0 at ``y = x = 0``, as ``geometry.safe_atan2``."""
    return 0.0 if x == 0 and y == 0 else math.atan2(y, x)


def pose_to_matrix(p) -> np.ndarray:
    p = np.asarray(p, np.float64)
    a, b, g = np.deg2rad(p[3:6])
    T = np.eye(4)
    T[:3, :3] = _rot_z(g) @ _rot_y(b) @ _rot_x(a)
    T[:3, 3] = p[:3]
    return T


def matrix_to_pose(T, lock_threshold: float = 16 * np.finfo(np.float64).eps) -> np.ndarray:
    R = T[:3, :3]
    cy = math.sqrt(R[0, 0] ** 2 + R[1, 0] ** 2)
    beta = atan2(-R[2, 0], cy)
    alpha = atan2(-R[1, 2], R[1, 1]) if cy <= lock_threshold else atan2(R[2, 1], R[2, 2])
    resid = R @ _rot_x(alpha).T @ _rot_y(beta).T
    gamma = atan2(resid[1, 0], resid[0, 0])
    return np.concatenate([T[:3, 3], np.rad2deg([alpha, beta, gamma])])


def inverse(T) -> np.ndarray:
    out = np.eye(4)
    Rt = T[:3, :3].T
    out[:3, :3] = Rt
    out[:3, 3] = -Rt @ T[:3, 3]
    return out


def translate_z(T, dz) -> np.ndarray:
    """``T`` moved by ``dz`` mm along its own z axis (the sensor's central axis)."""
    out = T.copy()
    out[:3, 3] += dz * T[:3, 2]
    return out


def matrix_to_quat(R) -> np.ndarray:
    """Rotation (3, 3) -> unit quaternion (w, x, y, z) with ``w >= 0``, as ``geometry.matrix_to_quat``."""
    q = quat_from_matrix(R)
    return -q if q[0] < 0 else q


# --- the controller, as mjx_push.control and mjx_push.schedule -------------------------------------------------


def gains_from(g) -> dict:
    """A ``control.Gains`` or ``schedule.ScheduledGains`` (or the mapping :func:`gains_from` gives) as NumPy: a
    dict of float64 arrays of every gains field, or of ``near``, ``far`` (such dicts) and the blend."""
    get = (lambda f: g[f]) if isinstance(g, dict) else (lambda f: getattr(g, f))
    if hasattr(g, "near") or (isinstance(g, dict) and "near" in g):
        return {
            "near": gains_from(get("near")),
            "far": gains_from(get("far")),
            "blend_radius": float(get("blend_radius")),
            "blend_width": float(get("blend_width")),
        }
    return {f: np.asarray(get(f), np.float64) for f in GAIN_FIELDS}


def stop_radius(g: dict) -> float:
    """The radius that ends a trial (a schedule's ``near`` set's, as ``ScheduledGains.stop_radius``)."""
    return float(g["near"]["stop_radius"] if "near" in g else g["stop_radius"])


def init_state() -> dict:
    return {"integral": np.zeros(6), "e_prev": np.zeros(6), "align_integral": 0.0, "eps_prev": 0.0, "started": False}


def target_offset(T_BS, T_BT):
    """``(distance, y_targ)`` (mm), as ``control.target_offset``."""
    d = T_BT[:3, 3] - T_BS[:3, 3]
    dy, dz = float(d @ T_BS[:3, 1]), float(d @ T_BS[:3, 2])
    return math.sqrt(dy * dy + dz * dz + _TINY), abs(dy)


def blended_gains(g: dict, distance: float) -> dict:
    """A schedule's gains at ``distance`` mm from the target, as ``schedule.blended_gains``."""
    lam = 1.0 / (1.0 + math.exp(-(distance - g["blend_radius"]) / g["blend_width"]))
    return {f: g["near"][f] + lam * (g["far"][f] - g["near"][f]) for f in GAIN_FIELDS}


def controller_step(g: dict, state: dict, T_BS, contact_pose, T_BT):
    """:func:`control_step` for a gain set, the scheduled step for a schedule (as ``schedule.step_fn_for``)."""
    if "near" in g:
        g = blended_gains(g, target_offset(T_BS, T_BT)[0])
    return control_step(g, state, T_BS, contact_pose, T_BT)


def control_step(g: dict, state: dict, T_BS, contact_pose, T_BT):
    """``control.step`` with (4, 4) sensor/target transforms and a (6,) contact pose: ``(new_state, out)``;
    ``out`` has ``matrix``, ``bearing``, ``distance``, ``aligning``, ``error``, ``servo``, ``align``."""
    T_FS = pose_to_matrix(contact_pose)
    E = inverse(T_FS) @ pose_to_matrix(g["reference_contact"])
    e = matrix_to_pose(E)
    integral = np.clip(state["integral"] + e, -g["int_clip"], g["int_clip"])
    de = e - state["e_prev"] if state["started"] else np.zeros(6)
    u = g["kp"] * e + g["ki"] * integral + g["kd"] * de
    U1 = pose_to_matrix(u)
    p_T = (inverse(U1) @ inverse(T_BS) @ T_BT)[:3, 3]
    bearing = math.degrees(atan2(p_T[1], p_T[2]))
    distance = math.sqrt(float(p_T[1] ** 2 + p_T[2] ** 2) + _TINY)
    eps = 0.0 - bearing
    in_band = abs(eps) <= float(g["align_int_band"])
    align_integral = state["align_integral"] + eps if in_band else state["align_integral"]
    deps = eps - state["eps_prev"] if state["started"] else 0.0
    v_raw = float(g["align_kp"]) * eps + float(g["align_ki"]) * align_integral + float(g["align_kd"]) * deps
    v_clipped = min(max(v_raw, -float(g["align_clip"])), float(g["align_clip"]))
    aligning = distance >= float(g["approach_radius"])
    v = v_clipped if aligning else 0.0
    T_cmd = T_BS @ U1 @ pose_to_matrix([0.0, v, 0.0, 0.0, 0.0, 0.0])
    new = {"integral": integral, "e_prev": e, "align_integral": align_integral, "eps_prev": eps, "started": True}
    out = {
        "matrix": T_cmd,
        "bearing": bearing,
        "distance": distance,
        "aligning": aligning,
        "error": e,
        "servo": u,
        "align": v,
    }
    return new, out


# --- contact geometry, as mjx_push.contact ----------------------------------------------------------------------


def _normalize(v):
    n = math.sqrt(float(v @ v))
    return v / n if n > 0 else v


def _cross(a, b):
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _polygon_sdf(verts, nv, p2):
    a = verts[:nv]
    b = np.roll(a, -1, axis=0)
    e = b - a
    elen2 = np.sum(e * e, -1)
    ok = elen2 > 0
    t = np.clip(np.sum((p2 - a) * e, -1) / np.where(ok, elen2, 1.0), 0.0, 1.0)
    c = a + t[:, None] * e
    dist = np.where(ok, np.linalg.norm(p2 - c, axis=-1), np.inf)
    i = int(np.argmin(dist))
    n_edge = np.stack([e[:, 1], -e[:, 0]], -1)
    n_edge = n_edge / np.where(ok, np.sqrt(np.where(ok, elen2, 1.0)), 1.0)[:, None]
    side = np.where(ok, np.sum(n_edge * (p2 - a), -1), -np.inf)
    inside = side.max() <= 0
    d = -dist[i] if inside else dist[i]
    n_out = n_edge[i] if inside else _normalize(p2 - c[i])
    return d, n_out


def _prism_sdf(verts, nv, zr, circle, p):
    if circle[2] > 0:  # a cylinder part: (cx, cy, radius)
        v = p[:2] - circle[:2]
        d2, n2 = math.hypot(v[0], v[1]) - circle[2], _normalize(v)
    else:
        d2, n2 = _polygon_sdf(verts, nv, p[:2])
    z0, z1 = zr
    above = p[2] > 0.5 * (z0 + z1)
    dz = p[2] - z1 if above else z0 - p[2]
    sz = 1.0 if above else -1.0
    if d2 > 0 and dz > 0:
        return math.hypot(d2, dz), _normalize(np.array([n2[0] * d2, n2[1] * d2, sz * dz]))
    if d2 >= dz:
        return max(d2, dz), np.array([n2[0], n2[1], 0.0])
    return max(d2, dz), np.array([0.0, 0.0, sz])


def prism_arrays(prisms) -> dict:
    """A ``contact.PrismSet`` as the plain NumPy dict :func:`contact_pose` takes."""
    return {k: np.asarray(getattr(prisms, k)) for k in ("verts_mm", "nverts", "z_range_mm", "circle_mm")}


def contact_pose(T_BS, T_BO, prisms: dict, tip_radius_mm: float = 20.0) -> np.ndarray:
    """True ``^F p_S`` (6,) = ``(0, 0, depth, alpha, beta, 0)``; ``prisms``: :func:`prism_arrays`."""
    c_obj = (inverse(T_BO) @ np.append(T_BS[:3, 3], 1.0))[:3]
    best = None
    for verts, nv, zr, circ in zip(
        prisms["verts_mm"], prisms["nverts"], prisms["z_range_mm"], prisms["circle_mm"], strict=True
    ):
        d, n = _prism_sdf(
            np.asarray(verts, np.float64), int(nv), np.asarray(zr, np.float64), np.asarray(circ, np.float64), c_obj
        )
        if best is None or d < best[0]:
            best = (d, n)
    dist, n_obj = best
    n_B = T_BO[:3, :3] @ n_obj
    depth = tip_radius_mm - dist
    z_F = -n_B
    s_x, s_z = T_BS[:3, 0], T_BS[:3, 2]
    y_F = _normalize(_cross(z_F, s_x))
    x_F = _cross(y_F, z_F)
    a = np.array([x_F @ s_z, y_F @ s_z, z_F @ s_z])
    alpha = math.atan2(-a[1], math.hypot(a[0], a[2]))
    beta = math.atan2(a[0], a[2])
    return np.array([0.0, 0.0, depth, math.degrees(alpha), math.degrees(beta), 0.0])


def oracle(contact_true, eps3) -> np.ndarray:
    """Perceived contact: the true pose plus the given noise draw (z mm, alpha, beta deg)."""
    out = np.zeros(6)
    out[2:5] = contact_true[2:5] + eps3
    return out
