"""The simulated arm behind the UR controller stand-in.

``SimArm`` is the small interface the controller drives; ``KinematicArm`` is the
default implementation: the TCP follows commanded linear paths exactly (position
interpolated linearly, orientation by slerp) under a trapezoidal speed profile
that honours the commanded speed and acceleration, and the joints track the TCP
through UR5 inverse kinematics so ``actual_q`` is plausible.  Joint moves
interpolate in joint space and the TCP follows by forward kinematics.

Hooks for a physics twin: ``on_tcp_moved(pose)`` is called after every committed
TCP change, ``safety_check(pose) -> reason | None`` (together with the default
``BoxEnvelope``) vets every candidate pose and a reason raises a protective stop
with the arm held at its last safe pose, and ``force_fn(pose) -> 6 floats`` feeds
``actual_TCP_force``.  The hooks run on the controller thread while it holds the
controller lock, so they must be quick and must not call back into the server.

Motion commands refuse (``ValueError``) non-finite targets and speeds,
accelerations or decelerations that are not finite and positive: the
controller turns that into a runtime error of the program that sent them,
instead of a move that never ends.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from . import kinematics as kin
from .motion_profiles import PathMotion, step_towards

Pose = Sequence[float]
SafetyCheck = Callable[[list], str | None]


@runtime_checkable
class SimArm(Protocol):
    """What the controller needs from an arm: state, motion commands, safety, time."""

    protective_stop: bool
    protective_stop_reason: str | None

    def tcp_pose(self) -> list[float]: ...
    def flange_pose(self) -> list[float]: ...
    def q(self) -> list[float]: ...
    def qd(self) -> list[float]: ...
    def tcp_speed(self) -> list[float]: ...
    def tcp_force(self) -> list[float]: ...
    def elbow_position(self) -> list[float]: ...
    def tcp_offset(self) -> list[float]: ...
    def set_tcp(self, offset: Pose) -> None: ...
    def move_linear(self, target_pose: Pose, speed: float, accel: float) -> None: ...
    def move_joint(self, target_q: Sequence[float], speed: float, accel: float) -> None: ...
    def speed_linear(self, xd: Sequence[float], accel: float) -> None: ...
    def speed_joint(self, qd: Sequence[float], accel: float) -> None: ...
    def servo_pose(self, pose: Pose, time: float) -> None: ...
    def servo_joint(self, q: Sequence[float], time: float) -> None: ...
    def stop(self, decel: float) -> None: ...
    def is_moving(self) -> bool: ...
    def trigger_protective_stop(self, reason: str) -> None: ...
    def clear_protective_stop(self) -> None: ...
    def within_limits(self, pose: Pose) -> bool: ...
    def forward_kinematics(self, q: Sequence[float] | None = None, tcp_offset: Pose | None = None) -> list[float]: ...
    def inverse_kinematics(self, pose: Pose, q_near: Sequence[float] | None = None) -> list[float] | None: ...
    def update(self, dt: float) -> None: ...


@dataclass
class BoxEnvelope:
    """Axis-aligned workspace box for the TCP position (base frame, metres)."""

    lower: tuple[float, float, float] = (-0.9, -0.9, -0.05)
    upper: tuple[float, float, float] = (0.9, 0.9, 1.0)

    def __call__(self, pose: Pose) -> str | None:
        for axis, value, lo, hi in zip("xyz", pose[:3], self.lower, self.upper, strict=True):
            if not lo <= value <= hi:
                return f"TCP {axis}={value:.4f} m outside workspace [{lo:.4f}, {hi:.4f}]"
        return None

    @classmethod
    def parse(cls, text: str) -> BoxEnvelope:
        """From ``"xmin,ymin,zmin,xmax,ymax,zmax"`` (the CLI's --envelope)."""
        values = [float(v) for v in text.split(",")]
        if len(values) != 6:
            raise ValueError("an envelope needs six numbers: xmin,ymin,zmin,xmax,ymax,zmax")
        lower, upper = tuple(values[:3]), tuple(values[3:])
        if any(lo >= hi for lo, hi in zip(lower, upper, strict=True)):
            raise ValueError("each envelope minimum must be below its maximum")
        return cls(lower, upper)


def _finite(what: str, values, n: int = 6) -> np.ndarray:
    """``values`` as a float array of ``n`` finite numbers, else ``ValueError`` naming ``what``."""
    array = np.asarray(values, dtype=float)
    if array.shape != (n,) or not np.all(np.isfinite(array)):
        raise ValueError(f"{what} must be {n} finite numbers, got {np.array2string(array, threshold=12)}")
    return array


def _positive(what: str, value: float) -> float:
    """``value`` as a finite float > 0, else ``ValueError`` naming ``what``."""
    value = float(value)
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{what} must be a finite number > 0, got {value!r}")
    return value


class KinematicArm:
    """Kinematic UR5: exact commanded TCP paths, IK-tracked joints, envelope protective stops."""

    def __init__(
        self,
        initial_q: Sequence[float] = kin.UR5_HOME_Q,
        tcp_offset: Pose = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        envelope: SafetyCheck | None = None,
        safety_check: SafetyCheck | None = None,
        on_tcp_moved: Callable[[list], None] | None = None,
        force_fn: Callable[[list], Sequence[float]] | None = None,
    ):
        self.envelope = BoxEnvelope() if envelope is None else envelope
        self.safety_check = safety_check
        self.on_tcp_moved = on_tcp_moved
        self.force_fn = force_fn
        self.protective_stop = False
        self.protective_stop_reason: str | None = None
        self._offset = np.array(tcp_offset, dtype=float)
        self._q = np.array(initial_q, dtype=float)
        self._tcp = kin.matrix_to_pose(kin.forward_kinematics(self._q, self._offset))
        self._qd = np.zeros(6)
        self._speed = np.zeros(6)
        self._motion: tuple | None = None

    # ----- state -------------------------------------------------------------
    def tcp_pose(self) -> list[float]:
        return self._tcp.tolist()

    def flange_pose(self) -> list[float]:
        flange = kin.matrix_to_pose(kin.pose_to_matrix(self._tcp) @ np.linalg.inv(kin.pose_to_matrix(self._offset)))
        flange[3:] = kin.closest_rotvec(flange[3:], self._tcp[3:])
        return flange.tolist()

    def q(self) -> list[float]:
        return self._q.tolist()

    def qd(self) -> list[float]:
        return self._qd.tolist()

    def tcp_speed(self) -> list[float]:
        return self._speed.tolist()

    def tcp_force(self) -> list[float]:
        if self.force_fn is None:
            return [0.0] * 6
        return [float(v) for v in self.force_fn(self.tcp_pose())]

    def elbow_position(self) -> list[float]:
        return kin.elbow_position(self._q).tolist()

    def tcp_offset(self) -> list[float]:
        return self._offset.tolist()

    def set_tcp(self, offset: Pose) -> None:
        """Change the TCP offset; the flange stays put so the reported TCP pose moves."""
        offset = _finite("set_tcp: TCP offset", offset)
        flange = kin.pose_to_matrix(self._tcp) @ np.linalg.inv(kin.pose_to_matrix(self._offset))
        self._offset = offset
        pose = kin.matrix_to_pose(flange @ kin.pose_to_matrix(self._offset))
        pose[3:] = kin.closest_rotvec(pose[3:], self._tcp[3:])
        self._tcp = pose

    def is_moving(self) -> bool:
        return self._motion is not None

    def within_limits(self, pose: Pose) -> bool:
        return self.envelope(list(pose)) is None

    def forward_kinematics(self, q: Sequence[float] | None = None, tcp_offset: Pose | None = None) -> list[float]:
        """TCP pose for joints ``q`` (default: current), rotation vector chosen near the current one."""
        if q is None and tcp_offset is None:
            return self.tcp_pose()
        q = self._q if q is None else q
        offset = self._offset if tcp_offset is None else tcp_offset
        pose = kin.matrix_to_pose(kin.forward_kinematics(q, offset))
        pose[3:] = kin.closest_rotvec(pose[3:], self._tcp[3:])
        return pose.tolist()

    def inverse_kinematics(self, pose: Pose, q_near: Sequence[float] | None = None) -> list[float] | None:
        q0 = self._q if q_near is None else q_near
        q, ok = kin.inverse_kinematics(kin.pose_to_matrix(pose), q0, self._offset)
        return q.tolist() if ok else None

    # ----- commands ----------------------------------------------------------
    def move_linear(self, target_pose: Pose, speed: float, accel: float) -> None:
        """Straight TCP line to ``target_pose`` at ``speed`` m/s and ``accel`` m/s^2.

        A pure reorientation is timed with speed/accel read as rad/s and rad/s^2.
        """
        target = _finite("move_linear: target pose", target_pose)
        speed, accel = _positive("move_linear: speed", speed), _positive("move_linear: acceleration", accel)
        if self.protective_stop:
            return
        start = self._tcp.copy()
        r0 = kin.rotvec_to_matrix(start[3:])
        r1 = kin.rotvec_to_matrix(target[3:])
        rel = kin.matrix_to_rotvec(r0.T @ r1)
        dist = float(np.linalg.norm(target[:3] - start[:3]))
        length = dist if dist > 1e-9 else float(np.linalg.norm(rel))
        if length <= 1e-12:
            self._motion = None
            self._tcp = target
            return
        self._motion = ("linear", PathMotion(length, speed, accel), start, r0, rel, target)

    def move_joint(self, target_q: Sequence[float], speed: float, accel: float) -> None:
        """Joint-space move; ``speed``/``accel`` apply to the leading axis."""
        q1 = _finite("move_joint: target joints", target_q)
        speed, accel = _positive("move_joint: speed", speed), _positive("move_joint: acceleration", accel)
        if self.protective_stop:
            return
        q0 = self._q.copy()
        length = float(np.max(np.abs(q1 - q0)))
        if length <= 1e-12:
            self._motion = None
            return
        self._motion = ("joint", PathMotion(length, speed, accel), q0, q1)

    def speed_linear(self, xd: Sequence[float], accel: float) -> None:
        """Accelerate the TCP twist (base frame, m/s and rad/s) towards ``xd``."""
        xd, accel = _finite("speed_linear: speed", xd), _positive("speed_linear: acceleration", accel)
        if self.protective_stop:
            return
        current = self._speed.copy() if self._motion and self._motion[0] == "speedl" else np.zeros(6)
        self._motion = ("speedl", current, xd, accel)

    def speed_joint(self, qd: Sequence[float], accel: float) -> None:
        """Accelerate the joint speeds towards ``qd``."""
        qd, accel = _finite("speed_joint: speed", qd), _positive("speed_joint: acceleration", accel)
        if self.protective_stop:
            return
        current = self._qd.copy() if self._motion and self._motion[0] == "speedj" else np.zeros(6)
        self._motion = ("speedj", current, qd, accel)

    def servo_pose(self, pose: Pose, time: float) -> None:
        """Reach ``pose`` in ``time`` seconds at constant velocity (servoL)."""
        pose, time = _finite("servo_pose: pose", pose), _finite("servo_pose: time", [time], 1)[0]
        if self.protective_stop:
            return
        self._motion = ("servol", self._tcp.copy(), pose, max(time, 1e-4), 0.0)

    def servo_joint(self, q: Sequence[float], time: float) -> None:
        """Reach joints ``q`` in ``time`` seconds at constant velocity (servoJ)."""
        q, time = _finite("servo_joint: joints", q), _finite("servo_joint: time", [time], 1)[0]
        if self.protective_stop:
            return
        self._motion = ("servoj", self._q.copy(), q, max(time, 1e-4), 0.0)

    def stop(self, decel: float) -> None:
        """Decelerate to rest at ``decel`` (m/s^2 for tool moves, rad/s^2 for joint moves)."""
        decel = _positive("stop: deceleration", decel)
        motion = self._motion
        if motion is None:
            return
        kind = motion[0]
        if kind in ("linear", "joint"):
            motion[1].decelerate(decel)
        elif kind in ("speedl", "speedj"):
            self._motion = (kind, motion[1], np.zeros(6), decel)
        else:
            self._motion = None

    def trigger_protective_stop(self, reason: str) -> None:
        """Halt at once and latch the protective stop until it is cleared."""
        self._motion = None
        self._qd = np.zeros(6)
        self._speed = np.zeros(6)
        self.protective_stop = True
        self.protective_stop_reason = reason

    def clear_protective_stop(self) -> None:
        self.protective_stop = False
        self.protective_stop_reason = None

    # ----- time --------------------------------------------------------------
    def update(self, dt: float) -> None:
        """Advance the active motion by ``dt`` seconds of simulated time."""
        motion = self._motion
        if motion is None or dt <= 0.0:
            self._qd = np.zeros(6)
            self._speed = np.zeros(6)
            return
        kind = motion[0]
        if kind in ("linear", "joint"):
            new_q, new_tcp, finished, exact = self._step_path(motion, dt)
        elif kind in ("speedl", "speedj"):
            new_q, new_tcp, finished, exact = self._step_speed(motion, dt)
        else:
            new_q, new_tcp, finished, exact = self._step_servo(motion, dt)
        self._commit(new_q, new_tcp, dt, exact)
        if finished and self._motion is not None and self._motion[0] == kind:
            self._motion = None

    # Each step returns the candidate (joints or None, TCP pose or None, finished, exact) of its motion kind.
    def _step_path(self, motion: tuple, dt: float):
        """moveL / moveJ: along the path by its speed profile."""
        path = motion[1]
        path.advance(dt)
        if motion[0] == "joint":
            q0, q1 = motion[2:]
            return q0 + (path.s / path.length) * (q1 - q0), None, path.done, False
        start, r0, rel, target = motion[2:]
        if path.done and path.s >= path.length - 1e-12:
            return None, target.copy(), True, True
        return None, _interpolated_pose(start, target, r0, rel, path.s / path.length), path.done, False

    def _step_speed(self, motion: tuple, dt: float):
        """speedL / speedJ: the speed towards its target by the acceleration, the pose by the speed."""
        kind, current, target, accel = motion
        current = step_towards(current, target, accel * dt)
        self._motion = (kind, current, target, accel)
        finished = not np.any(target) and not np.any(current)
        if kind == "speedj":
            return self._q + current * dt, None, finished, False
        pose = self._tcp.copy()
        pose[:3] += current[:3] * dt
        exact = False
        if np.any(current[3:]):
            rot = kin.rotvec_to_matrix(current[3:] * dt) @ kin.rotvec_to_matrix(pose[3:])
            pose[3:] = kin.matrix_to_rotvec(rot)
        else:
            exact = True
        return None, pose, finished, exact

    def _step_servo(self, motion: tuple, dt: float):
        """servoL / servoJ: constant velocity to the target in the commanded time."""
        kind, start, target, duration, elapsed = motion
        elapsed = min(elapsed + dt, duration)
        self._motion = (kind, start, target, duration, elapsed)
        f = elapsed / duration
        finished = elapsed >= duration
        if kind == "servoj":
            return start + f * (target - start), None, finished, False
        if finished:
            return None, target.copy(), True, True
        r0 = kin.rotvec_to_matrix(start[3:])
        rel = kin.matrix_to_rotvec(r0.T @ kin.rotvec_to_matrix(target[3:]))
        return None, _interpolated_pose(start, target, r0, rel, f), False, False

    def _commit(self, new_q: np.ndarray | None, new_tcp: np.ndarray | None, dt: float, exact: bool) -> None:
        """Vet a candidate state against the envelope and safety hook, then adopt it.

        ``exact`` keeps a commanded target pose as given instead of re-choosing its
        rotation vector, so a finished moveL reports exactly the commanded pose.
        """
        if new_tcp is None:
            new_tcp = kin.matrix_to_pose(kin.forward_kinematics(new_q, self._offset))
        if new_q is None:
            new_q, _ = kin.inverse_kinematics(
                kin.pose_to_matrix(new_tcp), self._q, self._offset, max_iterations=5, tolerance=1e-16
            )
        if not exact:
            new_tcp[3:] = kin.closest_rotvec(new_tcp[3:], self._tcp[3:])
        candidate = new_tcp.tolist()
        reason = self.envelope(candidate)
        if reason is None and self.safety_check is not None:
            reason = self.safety_check(candidate)
        if reason is not None:
            self.trigger_protective_stop(reason)
            return
        old_r = kin.rotvec_to_matrix(self._tcp[3:])
        self._speed = np.concatenate(
            [
                (new_tcp[:3] - self._tcp[:3]) / dt,
                kin.matrix_to_rotvec(kin.rotvec_to_matrix(new_tcp[3:]) @ old_r.T) / dt,
            ]
        )
        self._qd = (new_q - self._q) / dt
        self._q = new_q
        self._tcp = new_tcp
        if self.on_tcp_moved is not None:
            self.on_tcp_moved(candidate)


def _interpolated_pose(start: np.ndarray, target: np.ndarray, r0: np.ndarray, rel: np.ndarray, f: float):
    """The pose a fraction ``f`` of the way from ``start`` to ``target``: position linear, rotation ``r0`` then
    ``f`` of the relative rotation vector ``rel``."""
    pose = np.empty(6)
    pose[:3] = start[:3] + f * (target[:3] - start[:3])
    pose[3:] = kin.matrix_to_rotvec(r0 @ kin.rotvec_to_matrix(f * rel))
    return pose
