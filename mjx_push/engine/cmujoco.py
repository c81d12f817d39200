"""One push trial in C MuJoCo (float64) with the NumPy controller: the ``mujoco`` backend's trial.

:class:`CTrial` plays exactly :func:`mjx_push.trial.move`'s abstraction on one ``mujoco.MjData``: the same
substeps and cosine profiles (:mod:`mjx_push.motion`), the observation at the deepest point of the tap, the
controller (:mod:`.np_ports`: ``control.step`` or a gain schedule), the surface-following hold, and the same
termination tests in the same order. Its records carry every ``trial.MoveRecord`` field, so the backend returns
what the MJX engine returns. It imports neither JAX nor ``mjx_push.trial`` (worker processes stay light): the
status codes below are checked against the trial's by a test.
"""

from __future__ import annotations

import math
import time

import mujoco
import numpy as np

from mjx_push import surface_follow
from mjx_push.engine import np_ports
from mjx_push.motion import free_body_matrix_mm, waypoints

#: Same order as ``mjx_push.trial.STATUS_NAMES``.
STATUS_NAMES = ("running", "reached", "max_moves", "lost_contact", "left_surface", "diverged")
RUNNING, REACHED, MAX_MOVES, LOST_CONTACT, LEFT_SURFACE, DIVERGED = range(6)
#: ``trial.MoveRecord``'s fields, in its order, with each one's trailing shape.
RECORD_SHAPES = {
    "sensor_pos_w": (3,),
    "sensor_axis_w": (3,),
    "object_pos_w": (3,),
    "object_heading_deg": (),
    "contact_true": (3,),
    "contact_perceived": (3,),
    "distance_mm": (),
    "y_targ_mm": (),
    "active": (),
    "sensor_quat_w": (4,),
    "object_quat_w": (4,),
}
#: The model fields a trial's randomisation writes (restored from the scene's own values before each trial).
RANDOMISED_FIELDS = ("pair_friction", "body_mass", "body_inertia", "body_ipos", "hfield_data")
#: Environment of a worker process: one core each (BLAS, and XLA for the CNN), JAX on the CPU (a worker must not
#: take the host's accelerator).
WORKER_ENV = {
    "JAX_PLATFORMS": "cpu",
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "XLA_FLAGS": "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1",
}


class CTrial:
    """One scene in C MuJoCo playing ``trial.run_trial`` with the NumPy controller.

    ``static``: a dict of ``trial.SceneStatic``'s fields; ``cfg``: a dict of ``trial.TrialConfig``'s fields;
    ``T_BW``: the work frame (4, 4) in base coordinates; ``prisms``: :func:`np_ports.prism_arrays` of the
    object's ``contact.PrismSet``; ``perceive``: ``(T_BS_fwd, T_BO, key, move) -> (6,)`` in place of the
    oracle (the CNN), or None for the oracle with the noise draws :meth:`run` is given.
    """

    def __init__(self, mj_model: mujoco.MjModel, static: dict, cfg: dict, T_BW, prisms: dict, perceive=None):
        self.m = mj_model
        self.d = mujoco.MjData(mj_model)
        self.st = static
        self.cfg = cfg
        self.T_BW = np.asarray(T_BW, np.float64)
        self.T_WB = np_ports.inverse(self.T_BW)
        self.prisms = {k: np.asarray(v) for k, v in prisms.items()}
        self._orig = {k: getattr(mj_model, k).copy() for k in RANDOMISED_FIELDS}
        self.perceive = perceive
        self.steps = 0
        self.physics_s = 0.0

    def apply(self, p: dict) -> None:
        """Set the C model to trial ``p``'s randomised physics (from the scene's own values: trials don't stack)."""
        m, st = self.m, self.st
        for k, v in self._orig.items():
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
        """One closed-loop trial; ``p``: one trial's TrialParams as NumPy (``gains`` as
        :func:`np_ports.gains_from`; ``key`` where ``perceive`` is set); ``noise``: (max_moves, 3) oracle draws
        (unused with ``perceive``). Returns ``trial.TrialResult``'s fields (work-frame poses), the physics steps
        and seconds, and with ``record`` the played moves' ``trial.MoveRecord`` fields."""
        cfg = self.cfg
        self.apply(p)
        mujoco.mj_resetData(self.m, self.d)
        a = self.st["object_qpos_adr"]
        self.d.qpos[a : a + 7] = np.asarray(p["object_qpos"], np.float64)
        T_start = np.asarray(p["T_start"], np.float64)
        self.steps, self.physics_s, self.perceive_s = 0, 0.0, 0.0
        self.follow(T_start, T_start, cfg["initial_settle_substeps"])
        s = {
            "g": np_ports.gains_from(p["gains"]),
            "ctrl": np_ports.init_state(),
            "T_robot": T_start,
            "T_cmd": T_start,
            "T_target": np.asarray(p["T_target"], np.float64),
            "status": RUNNING,
            "moves": 0,
            "lost": 0,
            "y_targ": math.inf,
            "distance": math.inf,
            "hold": surface_follow.holder(np, np.asarray(p["hfield_data"], np.float64), self.st, T_start),
        }
        recs = []
        while s["status"] == RUNNING:
            rec = self.move(s, p, noise)
            if record:
                recs.append(rec)
        r = {
            "status": s["status"],
            "moves": s["moves"],
            "y_targ_mm": s["y_targ"],
            "distance_mm": s["distance"],
            "T_sensor_w": self.T_WB @ s["T_robot"],
            "T_object_w": self.T_WB @ self.object_matrix(),
            "physics_steps": self.steps,
            "physics_s": self.physics_s,
            "perceive_s": self.perceive_s,
        }
        if record:
            r["records"] = {k: np.array([x[k] for x in recs]) for k in RECORD_SHAPES}
        return r

    def move(self, s: dict, p: dict, noise) -> dict:
        """One push move (tap, observe, back off, control, test for the end), updating the trial state ``s``;
        returns the move's record."""
        cfg, k = self.cfg, s["moves"]
        T_fwd = np_ports.translate_z(s["T_cmd"], cfg["tap_forward_mm"])
        T_back = np_ports.translate_z(T_fwd, -cfg["tap_back_mm"])
        self.follow(s["T_robot"], s["T_cmd"], cfg["move_substeps"])
        self.follow(s["T_cmd"], T_fwd, cfg["tap_substeps"])
        self.follow(T_fwd, T_fwd, cfg["settle_substeps"])
        T_BO_fwd = self.object_matrix()
        c_true = np_ports.contact_pose(T_fwd, T_BO_fwd, self.prisms, self.st["tip_radius_mm"])
        if self.perceive is None:
            c_seen = np_ports.oracle(c_true, noise[k])
        else:
            t = time.perf_counter()
            c_seen = self.perceive(T_fwd, T_BO_fwd, p["key"], k)
            self.perceive_s += time.perf_counter() - t
        self.follow(T_fwd, T_back, cfg["back_substeps"])
        T_BO = self.object_matrix()
        distance, y_targ = np_ports.target_offset(T_back, s["T_target"])
        ctrl, out = np_ports.controller_step(s["g"], s["ctrl"], T_back, c_seen, s["T_target"])
        T_next = s["hold"](out["matrix"]) if cfg["follow_surface"] else out["matrix"]
        lost = s["lost"] + 1 if c_true[2] < cfg["lost_contact_depth_mm"] else 0
        reached = distance < np_ports.stop_radius(s["g"])
        status = self.status(T_BO, T_back, T_next, c_seen, lost, reached, k + 1)
        s.update(
            ctrl=ctrl,
            T_robot=T_back,
            T_cmd=T_next,
            status=status,
            moves=k + 1,
            lost=lost,
            y_targ=y_targ,
            distance=distance,
        )
        return self.record(T_back, T_BO, c_true, c_seen, distance, y_targ)

    def status(self, T_BO, T_back, T_next, c_seen, lost: int, reached: bool, moves: int) -> int:
        """The trial's status after a move: ``trial.move``'s termination tests, in its order of precedence."""
        cfg, st = self.cfg, self.st
        qa = st["object_qvel_adr"]
        speed = float(np.linalg.norm(self.d.qvel[qa : qa + 3]))
        finite = bool(np.all(np.isfinite(self.d.qpos)) and np.all(np.isfinite(T_next)) and np.all(np.isfinite(c_seen)))
        step_mm = float(np.linalg.norm(T_next[:3, 3] - T_back[:3, 3]))
        bx0, bx1, by0, by1 = st["surface_bounds_mm"]
        margin = cfg["left_surface_margin_mm"]
        o = T_BO[:3, 3]
        outside = o[0] < bx0 - margin or o[0] > bx1 + margin or o[1] < by0 - margin or o[1] > by1 + margin
        too_high = o[2] > st["surface_level_mm"] + st["surface_relief_mm"] + margin
        fell = o[2] < st["surface_level_mm"] - margin
        toppled = float(T_BO[:3, 2] @ self.T_BW[:3, 0]) < math.cos(math.radians(cfg["max_tilt_deg"]))
        if (not finite) or speed > cfg["diverged_speed_m_s"] or step_mm > cfg["diverged_step_mm"]:
            return DIVERGED
        if reached:
            return REACHED
        if outside or too_high or fell or toppled:
            return LEFT_SURFACE
        if lost >= cfg["lost_contact_moves"]:
            return LOST_CONTACT
        return MAX_MOVES if moves >= cfg["max_moves"] else RUNNING

    def record(self, T_back, T_BO, c_true, c_seen, distance, y_targ) -> dict:
        """A move's ``trial.MoveRecord`` fields (work frame, mm / deg)."""
        T_Sw, T_Ow = self.T_WB @ T_back, self.T_WB @ T_BO
        return {
            "sensor_pos_w": T_Sw[:3, 3],
            "sensor_axis_w": T_Sw[:3, 2],
            "object_pos_w": T_Ow[:3, 3],
            "object_heading_deg": math.degrees(np_ports.atan2(T_Ow[2, 0], T_Ow[1, 0])),
            "contact_true": c_true[2:5],
            "contact_perceived": c_seen[2:5],
            "distance_mm": distance,
            "y_targ_mm": y_targ,
            "active": True,
            "sensor_quat_w": np_ports.matrix_to_quat(T_Sw[:3, :3]),
            "object_quat_w": np_ports.matrix_to_quat(T_Ow[:3, :3]),
        }


# --- worker processes (spawned by mjx_push.engine.cbackend) ------------------------------------------------------

_TRIALS: list[CTrial] = []


def worker_init(scenes, cfg: dict, T_BW, cnn: bool = False) -> None:
    """Build this process's trial of each scene (``(mj_model, static, prisms)``); with ``cnn``, each perceives
    through the shipped tactile CNN on this process's core. Nothing here may fail slowly: a process pool
    restarts a worker whose initializer raises."""
    perceivers = [None] * len(scenes)
    if cnn:
        # JAX loads only in a CNN worker (an oracle worker stays NumPy and MuJoCo), on the CPU (the spawner's env)
        from mjx_push.engine import cpu_cnn  # noqa: PLC0415 - see the comment above

        perceivers = [cpu_cnn.CNNPerceiver(prisms) for _, _, prisms in scenes]
    _TRIALS[:] = [CTrial(m, st, cfg, T_BW, pr, perceive=pc) for (m, st, pr), pc in zip(scenes, perceivers, strict=True)]


def worker_run(job) -> dict:
    """Play one trial: ``job`` = ``(scene index, params dict, noise, record)``; adds the seconds it took and the
    CPU seconds of this process in it (on a shared machine the two differ)."""
    t, c = time.perf_counter(), time.process_time()
    i, p, noise, record = job
    r = _TRIALS[i].run(p, noise, record)
    r["seconds"], r["cpu_s"] = time.perf_counter() - t, time.process_time() - c
    return r
