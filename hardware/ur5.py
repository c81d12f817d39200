"""UR5 driver over ``ur_rtde`` (SDU Robotics), and the UR pose conversions.

UR poses are ``[x, y, z (m), rx, ry, rz]`` with the orientation a rotation
vector (axis * angle, rad); the controller reports angles in ``[0, pi]``, and
:func:`matrix_to_ur_pose` returns the same. Our side is 4x4 transforms in mm.

TCP choice: the driver sets the controller's TCP to the sensor frame with
``setTcp(tcp_offset)`` when it connects. The controller then interpolates
``moveL`` as a straight line *of the tip centre* (a flange TCP would swing the
tip on an arc whenever a move rotates), applies its speed limit and safety
planes to the tip, and ``getActualTCPPose`` reports the sensor pose directly.
:func:`sensor_matrix_to_ur_pose` / :func:`ur_pose_to_sensor_matrix` give the
flange-frame equivalents (``T_flange = T_sensor @ inv(^F T_S)``) for logs,
hand-eye calibration and checks.

ur_rtde calls used: ``RTDEControlInterface``: ``setTcp``, ``getTCPOffset``,
``isPoseWithinSafetyLimits``, ``moveL(pose, speed, accel)``, ``stopL(accel)``,
``isConnected``, ``stopScript``, ``disconnect``; ``RTDEReceiveInterface``:
``getActualTCPPose``, ``isConnected``, ``isProtectiveStopped``,
``isEmergencyStopped``, ``getSafetyStatusBits``, ``disconnect``.
"""

from __future__ import annotations

import time

import numpy as np

from mjx_push import geometry
from mjx_push.hardware.config import RobotConfig
from mjx_push.hardware.robot import (
    ProtectiveStop,
    Robot,
    RobotDisconnected,
    RobotError,
    as_transform,
    inverse_np,
    matrix_to_rotvec_np,
    rotvec_to_matrix_np,
)
from mjx_push.hardware.safety import SafetyViolation, motion_scalar

#: Bits of ``getSafetyStatusBits`` that mean the arm is stopped by its safety system.
SAFETY_STOP_BITS = {
    2: "protective stop",
    3: "recovery mode",
    4: "safeguard stop",
    5: "system emergency stop",
    6: "robot emergency stop",
    7: "emergency stop",
    8: "safety violation",
    9: "safety fault",
    10: "stopped due to safety",
}

#: How long a failed command waits for the robot state to explain it (s; RTDE streams at 125-500 Hz).
FAILURE_SETTLE_S = 0.25

#: Tolerance when checking the controller's TCP after ``setTcp`` (m, rad).
TCP_CHECK_TOL = 1e-5


def _np(x) -> np.ndarray:
    return np.asarray(x, dtype=np.float64)


def matrix_to_ur_pose(T_mm) -> np.ndarray:
    """4x4 transform(s) ``(..., 4, 4)`` in mm to UR poses ``(..., 6)``.

    A UR pose is metres and a rotation vector (rad, angle in [0, pi])."""
    T = _np(T_mm)
    return np.concatenate([T[..., :3, 3] / geometry.MM_PER_M, matrix_to_rotvec_np(T[..., :3, :3])], -1)


def ur_pose_to_matrix(pose) -> np.ndarray:
    """UR poses ``(..., 6)`` ``[x, y, z (m), rx, ry, rz (rad)]`` to 4x4 transforms in mm."""
    p = _np(pose)
    if p.shape[-1] != 6:
        raise ValueError(f"a UR pose has 6 entries [x, y, z, rx, ry, rz], got shape {p.shape}")
    R = rotvec_to_matrix_np(p[..., 3:])
    T = np.zeros(p.shape[:-1] + (4, 4))
    T[..., :3, :3] = R
    T[..., :3, 3] = p[..., :3] * geometry.MM_PER_M
    T[..., 3, 3] = 1.0
    return T


def sensor_matrix_to_ur_pose(T_base_sensor, tcp_offset) -> np.ndarray:
    """Sensor pose ``^B T_S`` (4x4, mm) to the UR pose of the tool flange: ``^B T_F = ^B T_S (^F T_S)^-1``."""
    return matrix_to_ur_pose(_np(T_base_sensor) @ inverse_np(tcp_offset))


def ur_pose_to_sensor_matrix(flange_pose, tcp_offset) -> np.ndarray:
    """UR pose of the tool flange to the sensor pose ``^B T_S = ^B T_F ^F T_S`` (4x4, mm)."""
    return ur_pose_to_matrix(flange_pose) @ _np(tcp_offset)


def safety_stop_reasons(bits: int) -> list[str]:
    """Names of the set safety-stop bits of ``getSafetyStatusBits``."""
    return [name for bit, name in SAFETY_STOP_BITS.items() if int(bits) >> bit & 1]


class UR5(Robot):
    """A UR5 moving the TacTip sensor frame with ``moveL`` (blocking).

    ``control``/``receive`` default to ``rtde_control.RTDEControlInterface(ip)``
    and ``rtde_receive.RTDEReceiveInterface(ip)`` (imported only then); pass
    objects with the same methods to test without a robot. On construction
    the controller TCP is set to ``config.tcp_offset`` (see the module
    docstring). Speeds and accelerations are in mm/s and mm/s^2 here and are
    clamped to ``config.safety``'s caps before they are sent in m/s, m/s^2;
    one that is not a finite number > 0 (a bool, an array, zero, NaN, ...)
    stops the arm and raises :class:`~mjx_push.hardware.safety.SafetyViolation`
    before anything is sent. A measured pose that is not 6 finite numbers
    raises ``ValueError``.
    """

    def __init__(self, config: RobotConfig | None = None, *, control=None, receive=None):
        self.config = config or RobotConfig()
        if control is None or receive is None:
            try:
                import rtde_control  # noqa: PLC0415 - optional dependency, absent on machines without a robot
                import rtde_receive  # noqa: PLC0415 - optional dependency, absent on machines without a robot
            except ImportError as e:
                raise RobotError("UR5 needs the ur_rtde package (pip install ur_rtde)") from e
            try:
                if control is None:
                    control = rtde_control.RTDEControlInterface(self.config.ip)
                if receive is None:
                    receive = rtde_receive.RTDEReceiveInterface(self.config.ip)
            except RuntimeError as e:
                raise RobotDisconnected(f"cannot connect to the UR controller at {self.config.ip}: {e}") from e
        self._control = control
        self._receive = receive
        self._closed = False
        try:
            self._check_ready()
            self._set_tcp()
        except BaseException:
            self.close()
            raise

    def _set_tcp(self) -> None:
        tcp = matrix_to_ur_pose(self.config.tcp_offset)
        if not self._control.setTcp([float(v) for v in tcp]):
            raise RobotError(f"setTcp({tcp.tolist()}) was refused by the controller")
        active = _np(self._control.getTCPOffset())
        A, B = ur_pose_to_matrix(active), ur_pose_to_matrix(tcp)
        same = np.allclose(A[:3, 3], B[:3, 3], atol=TCP_CHECK_TOL * geometry.MM_PER_M) and np.allclose(
            A[:3, :3], B[:3, :3], atol=TCP_CHECK_TOL
        )
        if not same:
            raise RobotError(f"controller TCP is {active.tolist()} after setTcp({tcp.tolist()})")

    def _check_ready(self) -> None:
        if self._closed:
            raise RobotError("UR5 is closed")
        if not (self._control.isConnected() and self._receive.isConnected()):
            raise RobotDisconnected(f"lost the RTDE connection to {self.config.ip}")
        reasons = safety_stop_reasons(self._receive.getSafetyStatusBits())
        if self._receive.isProtectiveStopped() or self._receive.isEmergencyStopped() or reasons:
            raise ProtectiveStop(
                f"UR5 is stopped by its safety system: {', '.join(reasons) or 'protective/emergency stop'}"
            )

    def _motion(self, speed_mm_s: float | None, accel_mm_s2: float | None) -> tuple[float, float]:
        """Tool speed (m/s) and acceleration (m/s^2) for a move, clamped to the safety caps."""
        s, lim = self.config, self.config.safety
        try:
            v = s.linear_speed_mm_s if speed_mm_s is None else motion_scalar("speed_mm_s", speed_mm_s, "mm/s")
            a = s.linear_accel_mm_s2 if accel_mm_s2 is None else motion_scalar("accel_mm_s2", accel_mm_s2, "mm/s^2")
        except SafetyViolation:
            self.stop()
            raise
        v = min(v, lim.max_linear_speed_mm_s)
        a = min(a, lim.max_linear_accel_mm_s2)
        return v / geometry.MM_PER_M, a / geometry.MM_PER_M

    def move_to(self, T_base_sensor_mm, *, speed_mm_s=None, accel_mm_s2=None) -> None:
        T = as_transform(T_base_sensor_mm, "T_base_sensor_mm")
        v, a = self._motion(speed_mm_s, accel_mm_s2)
        pose = [float(x) for x in matrix_to_ur_pose(T)]
        self._check_ready()
        if not self._control.isPoseWithinSafetyLimits(pose):
            raise RobotError(f"pose {pose} is unreachable or outside the controller's safety limits")
        try:
            ok = self._control.moveL(pose, v, a)
        except RuntimeError as e:
            self._raise_failure(f"moveL raised: {e}", e)
        if not ok:
            self._raise_failure("moveL failed")

    def _raise_failure(self, what: str, cause: BaseException | None = None):
        """Raise the most specific error for a failed command.

        The RTDE state that explains a failure (a protective stop's safety bits)
        can arrive a few cycles after the failed command returned, so the state
        is polled for :data:`FAILURE_SETTLE_S` before the failure is called plain.
        """
        deadline = time.monotonic() + FAILURE_SETTLE_S
        while True:
            try:
                self._check_ready()
            except RobotError as e:
                raise type(e)(f"{what}: {e}") from cause
            if time.monotonic() >= deadline:
                break
            time.sleep(0.01)
        raise RobotError(what) from cause

    def sensor_pose(self) -> np.ndarray:
        if self._closed:
            raise RobotError("UR5 is closed")
        if not self._receive.isConnected():
            raise RobotDisconnected(f"lost the RTDE receive connection to {self.config.ip}")
        reported = self._receive.getActualTCPPose()
        try:
            pose = np.asarray(reported, dtype=np.float64)
        except (ValueError, TypeError):
            pose = np.full(0, np.nan)
        if pose.shape != (6,) or not np.all(np.isfinite(pose)):
            raise ValueError(
                f"getActualTCPPose: expected 6 finite numbers [x, y, z, rx, ry, rz], got {reported!r:.120}"
            )
        with np.errstate(over="ignore"):  # an absurd rotation vector overflows float32: refused just below
            return as_transform(ur_pose_to_matrix(pose), "getActualTCPPose")

    def flange_pose(self) -> np.ndarray:
        """Measured tool-flange pose ``^B T_F`` (4x4, mm)."""
        return self.sensor_pose() @ inverse_np(self.config.tcp_offset)

    def stop(self) -> None:
        if self._closed:
            return
        try:
            self._control.stopL(self.config.stop_accel_mm_s2 / geometry.MM_PER_M)
        except RuntimeError as e:
            raise RobotDisconnected(f"stopL failed: {e}") from e

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        try:
            self._control.stopScript()
        finally:
            self._control.disconnect()
            self._receive.disconnect()
