"""The push trial as a user without MJX would write it: C MuJoCo physics and a NumPy controller.

NumPy ports (float64) of :func:`mjx_push.control.step`,
:func:`mjx_push.control.target_offset`, :func:`mjx_push.contact.contact_pose`
(the oracle's true contact pose) and the oracle's noise, and a closed-loop
trial on one ``mujoco.MjData`` that plays exactly :func:`mjx_push.trial.run_trial`'s
move (same substeps and cosine profiles, same observation point, same
termination tests in the same order). ``tests/test_benchmarks.py`` checks the
ports against the JAX functions on random inputs.

This module imports neither jax nor ``mjx_push.trial`` so that the worker
processes of ``benchmarks/c_mujoco_baseline.py`` stay light: status codes and
the scene constants arrive as plain values.
"""

from __future__ import annotations

import math
import time

import mujoco
import np_cnn
import numpy as np

from mjx_push import surface_follow
from mjx_push.motion import free_body_matrix_mm, waypoints

#: Same order as ``mjx_push.trial.STATUS_NAMES`` (checked by a test).
STATUS_NAMES = ("running", "reached", "max_moves", "lost_contact", "left_surface", "diverged")
RUNNING, REACHED, MAX_MOVES, LOST_CONTACT, LEFT_SURFACE, DIVERGED = range(6)

_TINY = np.finfo(np.float64).tiny


# --- geometry (mm, deg, extrinsic xyz), as mjx_push.geometry -------------------------------------


def _rot_x(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def _rot_y(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1.0, 0], [-s, 0, c]])


def _rot_z(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def _atan2(y, x):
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
    beta = _atan2(-R[2, 0], cy)
    alpha = _atan2(-R[1, 2], R[1, 1]) if cy <= lock_threshold else _atan2(R[2, 1], R[2, 2])
    resid = R @ _rot_x(alpha).T @ _rot_y(beta).T
    gamma = _atan2(resid[1, 0], resid[0, 0])
    return np.concatenate([T[:3, 3], np.rad2deg([alpha, beta, gamma])])


def inverse(T) -> np.ndarray:
    out = np.eye(4)
    Rt = T[:3, :3].T
    out[:3, :3] = Rt
    out[:3, 3] = -Rt @ T[:3, 3]
    return out


def translate_z(T, dz) -> np.ndarray:
    out = T.copy()
    out[:3, 3] += dz * T[:3, 2]
    return out


# --- controller, as mjx_push.control ------------------------------------------------------------

GAIN_FIELDS = ("kp", "ki", "kd", "int_clip", "align_kp", "align_ki", "align_kd", "align_clip",
               "approach_radius", "stop_radius", "reference_contact", "align_int_band")


def gains_from(g) -> dict:
    """A ``control.Gains`` (or a mapping of every field) as a dict of float64 NumPy arrays."""
    get = (lambda f: g[f]) if isinstance(g, dict) else (lambda f: getattr(g, f))
    return {f: np.asarray(get(f), np.float64) for f in GAIN_FIELDS}


def init_state() -> dict:
    return {"integral": np.zeros(6), "e_prev": np.zeros(6), "align_integral": 0.0, "eps_prev": 0.0, "started": False}


def control_step(g: dict, state: dict, T_BS, contact_pose, T_BT):
    """NumPy port of ``control.step`` with (4, 4) sensor/target transforms and a (6,) contact pose.

    Returns ``(new_state, out)``; ``out`` has ``matrix``, ``bearing``,
    ``distance``, ``aligning``, ``error``, ``servo``, ``align``.
    """
    T_FS = pose_to_matrix(contact_pose)
    E = inverse(T_FS) @ pose_to_matrix(g["reference_contact"])
    e = matrix_to_pose(E)
    integral = np.clip(state["integral"] + e, -g["int_clip"], g["int_clip"])
    de = e - state["e_prev"] if state["started"] else np.zeros(6)
    u = g["kp"] * e + g["ki"] * integral + g["kd"] * de
    U1 = pose_to_matrix(u)
    p_T = (inverse(U1) @ inverse(T_BS) @ T_BT)[:3, 3]
    bearing = math.degrees(_atan2(p_T[1], p_T[2]))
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
    out = {"matrix": T_cmd, "bearing": bearing, "distance": distance, "aligning": aligning, "error": e,
           "servo": u, "align": v}
    return new, out


def target_offset(T_BS, T_BT):
    """``(distance, y_targ)`` (mm), as ``control.target_offset``."""
    d = T_BT[:3, 3] - T_BS[:3, 3]
    dy, dz = float(d @ T_BS[:3, 1]), float(d @ T_BS[:3, 2])
    return math.sqrt(dy * dy + dz * dz + _TINY), abs(dy)


# --- contact geometry, as mjx_push.contact -------------------------------------------------------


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


def contact_pose(T_BS, T_BO, prisms: dict, tip_radius_mm: float = 20.0) -> np.ndarray:
    """True ``^F p_S`` (6,) = ``(0, 0, depth, alpha, beta, 0)``; ``prisms``: ``verts_mm``, ``nverts``, ``z_range_mm``,
    ``circle_mm``."""
    c_obj = (inverse(T_BO) @ np.append(T_BS[:3, 3], 1.0))[:3]
    best = None
    for verts, nv, zr, circ in zip(prisms["verts_mm"], prisms["nverts"], prisms["z_range_mm"], prisms["circle_mm"],
                                  strict=True):
        d, n = _prism_sdf(np.asarray(verts, np.float64), int(nv), np.asarray(zr, np.float64),
                          np.asarray(circ, np.float64), c_obj)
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


# --- the C MuJoCo closed loop --------------------------------------------------------------------


def prism_arrays(prisms) -> dict:
    """``contact.PrismSet`` as the plain NumPy dict :class:`CTrial` and :func:`contact_pose` take."""
    return {k: np.asarray(getattr(prisms, k)) for k in ("verts_mm", "nverts", "z_range_mm", "circle_mm")}


class CTrial:
    """One scene in C MuJoCo playing ``trial.run_trial`` with the NumPy controller.

    ``static``: a dict of ``trial.SceneStatic``'s fields; ``cfg``: a dict of
    ``trial.TrialConfig``'s fields; ``T_BW``: the work frame (4, 4) in base
    coordinates; ``prisms``: NumPy arrays of the object's ``contact.PrismSet``;
    ``perceive``: ``(T_BS_fwd, T_BO, key, move) -> (6,)`` in place of the oracle
    (``np_cnn.CNNPerceiver``), or None for the oracle with the given noise draws.
    """

    def __init__(self, mj_model: mujoco.MjModel, static: dict, cfg: dict, T_BW, prisms: dict, perceive=None):
        self.m = mj_model
        self.d = mujoco.MjData(mj_model)
        self.st = static
        self.cfg = cfg
        self.T_BW = np.asarray(T_BW, np.float64)
        self.T_WB = inverse(self.T_BW)
        self.prisms = {k: np.asarray(v) for k, v in prisms.items()}
        fields = ("pair_friction", "body_mass", "body_inertia", "body_ipos", "hfield_data")
        self._orig = {k: getattr(mj_model, k).copy() for k in fields}
        self.perceive = perceive
        self.steps = 0
        self.physics_s = 0.0

    def apply(self, p: dict) -> None:
        """Set the C model to trial ``p``'s randomised physics (from the scene's own values, so trials don't stack)."""
        m, st, o = self.m, self.st, self._orig
        for k, v in o.items():
            getattr(m, k)[:] = v
        b = st["object_body_id"]
        m.pair_friction[list(st["tip_object_pair_ids"]), :2] = float(p["tip_friction"])
        m.pair_friction[list(st["object_surface_pair_ids"]), :2] = float(p["surface_friction"])
        m.body_mass[b] *= float(p["mass_scale"])
        m.body_inertia[b] *= float(p["mass_scale"])
        m.body_ipos[b] += np.asarray(p["com_offset_mm"], np.float64) / 1000.0
        m.hfield_data[:] = np.asarray(p["hfield_data"], np.float32)

    def follow(self, T0, T1, n) -> None:
        """Step the physics ``n`` times, the tip's mocap body on the trial's smooth move from T0 to T1 (mm)."""
        t = time.perf_counter()
        pos, quat = waypoints(T0, T1, n)
        mid = self.st["mocap_id"]
        for q_p, q_q in zip(pos, quat, strict=True):
            self.d.mocap_pos[mid] = q_p
            self.d.mocap_quat[mid] = q_q
            mujoco.mj_step(self.m, self.d)
        self.steps += n
        self.physics_s += time.perf_counter() - t

    def object_matrix(self):
        """^B T_O (mm) of the object now."""
        return free_body_matrix_mm(self.d.qpos, self.st["object_qpos_adr"])

    def run(self, p: dict, noise, record: bool = False) -> dict:
        """One closed-loop trial; ``p``: one trial's TrialParams as NumPy (with ``key`` when ``perceive`` is set);
        ``noise``: (max_moves, 3) oracle draws (unused with ``perceive``).

        With ``record``, the result also has per-move ``contact_true`` (depth, alpha, beta) and
        ``sensor_pos_w`` / ``object_pos_w`` (work frame, mm), like ``trial.MoveRecord``.
        """
        recs = {"contact_true": [], "sensor_pos_w": [], "object_pos_w": []} if record else None
        cfg, st = self.cfg, self.st
        self.apply(p)
        g = gains_from(p["gains"])
        mujoco.mj_resetData(self.m, self.d)
        a = st["object_qpos_adr"]
        self.d.qpos[a : a + 7] = np.asarray(p["object_qpos"], np.float64)
        T_start = np.asarray(p["T_start"], np.float64)
        T_target = np.asarray(p["T_target"], np.float64)
        self.steps = 0
        self.physics_s = 0.0
        self.follow(T_start, T_start, cfg["initial_settle_substeps"])
        ctrl = init_state()
        perceive_s = 0.0
        T_robot, T_cmd = T_start, T_start
        hold = surface_follow.holder(np, np.asarray(p["hfield_data"], np.float64), st, T_start)
        status, moves, lost = RUNNING, 0, 0
        y_targ = distance = math.inf
        x_w = self.T_BW[:3, 0]
        bx0, bx1, by0, by1 = st["surface_bounds_mm"]
        margin = cfg["left_surface_margin_mm"]
        cos_tilt = math.cos(math.radians(cfg["max_tilt_deg"]))
        qa = st["object_qvel_adr"]
        while status == RUNNING:
            k = moves
            T_fwd = translate_z(T_cmd, cfg["tap_forward_mm"])
            T_back = translate_z(T_fwd, -cfg["tap_back_mm"])
            self.follow(T_robot, T_cmd, cfg["move_substeps"])
            self.follow(T_cmd, T_fwd, cfg["tap_substeps"])
            self.follow(T_fwd, T_fwd, cfg["settle_substeps"])
            T_BO_fwd = self.object_matrix()
            c_true = contact_pose(T_fwd, T_BO_fwd, self.prisms, st["tip_radius_mm"])
            if self.perceive is None:
                c_seen = oracle(c_true, noise[k])
            else:
                t_p = time.perf_counter()
                c_seen = self.perceive(T_fwd, T_BO_fwd, p["key"], k)
                perceive_s += time.perf_counter() - t_p
            self.follow(T_fwd, T_back, cfg["back_substeps"])
            T_BO = self.object_matrix()
            distance, y_targ = target_offset(T_back, T_target)
            ctrl, out = control_step(g, ctrl, T_back, c_seen, T_target)
            if cfg["follow_surface"]:
                out["matrix"] = hold(out["matrix"])
            speed = float(np.linalg.norm(self.d.qvel[qa : qa + 3]))
            finite = bool(np.all(np.isfinite(self.d.qpos)) and np.all(np.isfinite(out["matrix"]))
                          and np.all(np.isfinite(c_seen)))
            step_mm = float(np.linalg.norm(out["matrix"][:3, 3] - T_back[:3, 3]))
            diverged = (not finite) or speed > cfg["diverged_speed_m_s"] or step_mm > cfg["diverged_step_mm"]
            o = T_BO[:3, 3]
            outside = o[0] < bx0 - margin or o[0] > bx1 + margin or o[1] < by0 - margin or o[1] > by1 + margin
            too_high = o[2] > st["surface_level_mm"] + st["surface_relief_mm"] + margin
            fell = o[2] < st["surface_level_mm"] - margin
            toppled = float(T_BO[:3, 2] @ x_w) < cos_tilt
            left = outside or too_high or fell or toppled
            lost = lost + 1 if c_true[2] < cfg["lost_contact_depth_mm"] else 0
            reached = distance < float(g["stop_radius"])
            moves += 1
            if diverged:
                status = DIVERGED
            elif reached:
                status = REACHED
            elif left:
                status = LEFT_SURFACE
            elif lost >= cfg["lost_contact_moves"]:
                status = LOST_CONTACT
            elif moves >= cfg["max_moves"]:
                status = MAX_MOVES
            T_robot, T_cmd = T_back, out["matrix"]
            if record:
                recs["contact_true"].append(c_true[2:5])
                recs["sensor_pos_w"].append((self.T_WB @ T_back)[:3, 3])
                recs["object_pos_w"].append((self.T_WB @ T_BO)[:3, 3])
        T_Ow = self.T_WB @ self.object_matrix()
        r = {"status": status, "moves": moves, "y_targ_mm": y_targ, "distance_mm": distance,
             "T_object_w": T_Ow, "T_sensor_w": self.T_WB @ T_robot, "physics_steps": self.steps,
             "physics_s": self.physics_s, "perceive_s": perceive_s}
        if record:
            r.update({k: np.array(v) for k, v in recs.items()})
        return r


# --- worker-process plumbing (multiprocessing, spawn) ----------------------------------------------

_WORKER: CTrial | None = None
_BARRIER = None
_CNN = None  # (prisms, checkpoint) of a CNN worker, built by its warm-up


def worker_init(mj_model, static, cfg, T_BW, prisms, cnn: bool = False, cnn_checkpoint=None, barrier=None):
    """Build this process's trial; with ``cnn``, :func:`worker_warm` adds the tactile CNN on this process's core.

    ``barrier`` (``multiprocessing.Barrier`` of the pool's size): :func:`worker_warm` waits on it, so
    that a pool's ``map`` of one warm-up job a worker reaches every worker. Nothing here can fail
    slowly: a pool restarts a worker whose initializer raises, forever.
    """
    global _WORKER, _BARRIER, _CNN
    _BARRIER = barrier
    _CNN = (prisms, cnn_checkpoint) if cnn else None
    _WORKER = CTrial(mj_model, static, cfg, T_BW, prisms)


def worker_warm(job) -> float:
    """Warm this worker up (the oracle: play ``job``; the CNN: build it and jit it with one call), then wait
    for the rest; returns the seconds the warm-up took. A failure breaks the barrier, so every worker's
    warm-up raises instead of waiting for it.
    """
    t = time.perf_counter()
    try:
        if _CNN is None:
            _WORKER.run(*job)
        else:
            if _WORKER.perceive is None:
                np_cnn.configure_cpu()
                _WORKER.perceive = np_cnn.CNNPerceiver(*_CNN)
            _WORKER.perceive(np.eye(4), np.eye(4), job[0]["key"], 0)
    except BaseException:
        if _BARRIER is not None:
            _BARRIER.abort()
        raise
    s = time.perf_counter() - t
    if _BARRIER is not None:
        _BARRIER.wait(timeout=900)
    return s


def worker_run(job):
    p, noise = job
    return _WORKER.run(p, noise)
