"""The MuJoCo push twin as the simulated controller's arm: the TacTip pushes a real (simulated) object.

``TwinArm`` is the :class:`~.arm.KinematicArm` (exact moveL paths with the
commanded speed and acceleration, IK-tracked joints, envelope protective
stops) whose tool carries the TacTip of :class:`mjx_push.twin.PushTwin`: every
control cycle it advances the C MuJoCo push scene by the same simulated time,
with the tip (a mocap body) at the sensor pose. The sensor pose comes from the
*physical* mount ``^F T_S`` (``mount_pose``), not from whatever TCP a client
set with ``setTcp``: as on a real rig, a wrong TCP in the robot config moves
the tip somewhere else than the client thinks.

Protective stops, besides the envelope: the tip pressed more than
``max_surface_indent_mm`` into the foam (checked on every candidate pose, so
the arm halts before), and the tip-object contact force above
``max_tip_force_n`` (checked after every physics step). Both latch like a
real protective stop (ur_rtde commands fail until ``unlock protective stop``).

Built by :func:`build_twin_arm`; :func:`build_twin` builds it for ``mjx-push
ur-sim --twin OBJECT`` with the server of the TacTip's frames (:mod:`.tactip`).
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import mujoco
import numpy as np

from mjx_push import frames
from mjx_push import twin as twin_mod
from mjx_push.hardware.config import DEFAULT_TCP_OFFSET_POSE, parse_pose
from mjx_push.hardware.robot import pose_to_matrix_np
from mjx_push.hardware.sim_robot import TacTipRenderer, build_push_twin
from mjx_push.motion import quat_from_matrix
from mjx_push.placement import Placement
from mjx_push.scenes import surfaces

from . import kinematics as kin
from .arm import BoxEnvelope, KinematicArm
from .tactip import TACTIP_PORT, TacTipServer


def _mm_matrix(ur_pose) -> np.ndarray:
    T = kin.pose_to_matrix(ur_pose)
    T[:3, 3] *= 1000.0
    return T


def _ur_pose_m(T_mm) -> list[float]:
    T = np.asarray(T_mm, np.float64).copy()
    T[:3, 3] /= 1000.0
    return kin.matrix_to_pose(T).tolist()


@dataclass(frozen=True)
class TwinLimits:
    """The twin's own safety system (what makes a real UR5 protective-stop in contact).

    ``max_tip_force_n``: tip-object normal force (sum over contacts, N).
    ``max_surface_indent_mm``: how far the (undeformed) tip sphere may dip
    into the foam before the arm stops; the scene has no tip-foam contact, so
    this is checked geometrically (``scenes.surfaces.tip_clearance_mm``).
    """

    max_tip_force_n: float = 40.0
    max_surface_indent_mm: float = 3.0

    def __post_init__(self):
        for name in ("max_tip_force_n", "max_surface_indent_mm"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and v > 0):
                raise ValueError(f"TwinLimits.{name}: expected a number > 0, got {v!r}")


class TwinArm(KinematicArm):
    """A kinematic UR5 whose tool is the TacTip of a C MuJoCo push twin (``tw``, already ``reset``)."""

    def __init__(
        self,
        tw: twin_mod.PushTwin,
        mount: np.ndarray,
        initial_q,
        envelope: BoxEnvelope | None = None,
        limits: TwinLimits = TwinLimits(),
        surface: str = "planar",
    ):
        self.tw = tw
        self.mount = np.asarray(mount, np.float64)  # ^F T_S (mm)
        self.limits = limits
        self.surface = surface
        self.physics_time = 0.0
        self._acc = 0.0
        self._tip_geom = mujoco.mj_name2id(tw.model, mujoco.mjtObj.mjOBJ_GEOM, "tip")
        self._force = np.zeros(6)
        #: Guards the twin's MuJoCo data against readers outside the controller thread.
        self.state_lock = threading.RLock()
        super().__init__(initial_q=initial_q, envelope=envelope, safety_check=self._check_candidate)

    # ----- the sensor ---------------------------------------------------------
    def sensor_matrix(self) -> np.ndarray:
        """^B T_S (4x4, mm) of the physical sensor: flange pose times the mount."""
        return _mm_matrix(self.flange_pose()) @ self.mount

    def snapshot(self) -> tuple[np.ndarray, np.ndarray, float]:
        """``(^B T_S, ^B T_O, physics time s)`` as of the last physics step (thread-safe)."""
        with self.state_lock:
            return self.tw.T.copy(), self.tw.object_matrix(), self.physics_time

    def tip_force_n(self) -> float:
        """Tip-object normal force (N) summed over the current contacts."""
        m, d = self.tw.model, self.tw.data
        total = 0.0
        for i in range(d.ncon):
            c = d.contact[i]
            if self._tip_geom in (c.geom1, c.geom2):
                mujoco.mj_contactForce(m, d, i, self._force)
                total += abs(float(self._force[0]))
        return total

    # ----- safety ---------------------------------------------------------------
    def _check_candidate(self, tcp_pose) -> str | None:
        """Refuse a candidate TCP pose whose tip would dip into the foam."""
        flange = kin.pose_to_matrix(tcp_pose) @ np.linalg.inv(kin.pose_to_matrix(self._offset))
        flange[:3, 3] *= 1000.0
        p_w = frames.base_point_to_work_np((flange @ self.mount)[:3, 3])
        gap = float(surfaces.tip_clearance_mm(self.surface, p_w[0], p_w[1], p_w[2], self.tw.static.tip_radius_mm))
        if gap < -self.limits.max_surface_indent_mm:
            return (
                f"TacTip pressed {-gap:.1f} mm into the foam (limit {self.limits.max_surface_indent_mm:g} mm): "
                "tool collision"
            )
        return None

    # ----- time -------------------------------------------------------------------
    def update(self, dt: float) -> None:
        """Advance the arm by ``dt`` (kinematics), then the push scene by the same simulated time."""
        super().update(dt)
        h = float(self.tw.model.opt.timestep)
        self._acc += dt
        if self._acc < h - 1e-12:
            return
        T = self.sensor_matrix()
        q = quat_from_matrix(T[:3, :3])
        with self.state_lock:
            m = self.tw.static.mocap_id
            while self._acc >= h - 1e-12:
                self._acc -= h
                self.tw.data.mocap_pos[m] = T[:3, 3] / 1000.0
                self.tw.data.mocap_quat[m] = q
                mujoco.mj_step(self.tw.model, self.tw.data)
                self.physics_time += h
            self.tw.T = T
            force = self.tip_force_n()
        if force > self.limits.max_tip_force_n and not self.protective_stop:
            self.trigger_protective_stop(
                f"TacTip contact force {force:.1f} N above the limit {self.limits.max_tip_force_n:g} N"
            )


def build_twin_arm(
    object_name: str = "blue_square",
    start_w=(0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    placement=None,
    home_lift_mm: float = 40.0,
    mount_pose=None,
    envelope: BoxEnvelope | None = None,
    limits: TwinLimits = TwinLimits(),
):
    """``(arm, scene)``: the push twin with ``object_name`` in front of ``start_w`` (work frame, mm / deg).

    The arm starts with the sensor ``home_lift_mm`` above the start pose (joints
    by UR5 inverse kinematics of the flange for ``mount_pose``, default the
    robot config's assumed right-angle mount ``^F p_S``).
    """
    tw, scene, T_start, T_home = build_push_twin(object_name, start_w, placement, home_lift_mm)
    mount = pose_to_matrix_np(DEFAULT_TCP_OFFSET_POSE if mount_pose is None else mount_pose)
    flange = T_home @ np.linalg.inv(mount)
    flange[:3, 3] /= 1000.0
    q0, ok = kin.inverse_kinematics(flange, kin.UR5_HOME_Q)
    if not ok:
        raise ValueError(
            f"twin: the UR5 cannot reach the home pose above start {list(start_w)} with mount {mount_pose}"
        )
    arm = TwinArm(tw, mount, q0, envelope=envelope, limits=limits)
    tw.T = arm.sensor_matrix()
    return arm, scene


def build_twin(args):
    """``(arm, tactip_server)`` for ``--twin``: the push twin as the arm and its TacTip frame server (not started)."""
    arm, scene = build_twin_arm(
        args.twin,
        parse_pose(args.twin_start, "--twin-start"),
        Placement(args.twin_placement, args.twin_offset_mm, args.twin_angle_deg),
        args.twin_lift_mm,
        None if args.twin_mount_pose is None else parse_pose(args.twin_mount_pose, "--twin-mount-pose"),
        envelope=args.envelope,
        limits=TwinLimits(args.twin_max_force_n, args.twin_max_indent_mm),
    )
    server = TacTipServer(
        arm,
        TacTipRenderer(scene.prisms, seed=args.seed),
        args.host,
        TACTIP_PORT if args.tactip_port is None else args.tactip_port,
    )
    server.warm_up()
    return arm, server
