"""Software safety layer: every command is checked before it reaches the robot.

:func:`check_command` tests one move (workspace box in the work frame, step
size, rotation per step); :class:`SafeRobot` wraps any :class:`Robot` and
refuses (stop, then raise :class:`SafetyViolation`) before the inner robot
sees a bad command. :class:`LostContactMonitor` and :func:`check_frame_age`
watch the tactile loop (depth out of range, stale camera frames).

This layer does not replace the controller's own safety configuration
(safety planes, reduced mode, protective stops): set those up on the pendant too.
"""

from __future__ import annotations

import math
import time
from typing import Callable

import numpy as np

from mjx_push.hardware.config import RobotConfig, SafetyLimits
from mjx_push.hardware.robot import (
    Robot,
    as_transform,
    matrix_to_rotvec_np,
    rotation_angle_deg,
    rotvec_to_matrix_np,
    tap_poses,
)

#: :meth:`SafeRobot.approach` plans its steps at this fraction of the per-move
#: limits, so that tracking error in the measured pose between steps cannot
#: push a step over a limit.
APPROACH_MARGIN = 0.9

#: Slack (mm) on "never further from the workspace" for approach steps (pose noise).
APPROACH_TOL_MM = 0.5


class SafetyViolation(Exception):
    """A command broke a safety limit. ``limit`` names it; ``value``, ``bound`` and ``excess`` quantify it."""

    def __init__(self, message: str, *, limit: str, value: float = math.nan, bound: float = math.nan, excess: float = math.nan):
        super().__init__(message)
        self.limit = limit
        self.value = value
        self.bound = bound
        self.excess = excess


class LostContact(RuntimeError):
    """The perceived contact depth stayed out of range for too many consecutive moves."""


class FrameTimeout(TimeoutError):
    """No new (or no fresh enough) tactile frame within the allowed time."""


def _exceeds(limit: str, what: str, value: float, bound: float, unit: str) -> SafetyViolation:
    excess = value - bound
    return SafetyViolation(
        f"{limit}: {what} {value:.3f} {unit} exceeds the limit {bound:.3f} {unit} by {excess:.3f} {unit}",
        limit=limit,
        value=value,
        bound=bound,
        excess=excess,
    )


def _in_work_frame(T, work_frame) -> np.ndarray:
    W = np.asarray(work_frame, dtype=np.float64)
    return W[:3, :3].T @ (np.asarray(T, dtype=np.float64)[:3, 3] - W[:3, 3])


def workspace_distance(T, limits: SafetyLimits, work_frame) -> float:
    """Distance (mm) of the tip centre of ``T`` from the work-frame box (0 inside)."""
    p = _in_work_frame(T, work_frame)
    gap = np.maximum(np.asarray(limits.workspace_min_mm) - p, 0.0) + np.maximum(p - np.asarray(limits.workspace_max_mm), 0.0)
    return float(np.linalg.norm(gap))


def check_workspace(T_command, limits: SafetyLimits, work_frame) -> None:
    """Raise :class:`SafetyViolation` if the commanded tip centre leaves the work-frame box."""
    p_w = _in_work_frame(T_command, work_frame)
    problems = []
    worst = None
    for i, axis in enumerate("xyz"):
        lo, hi = limits.workspace_min_mm[i], limits.workspace_max_mm[i]
        if p_w[i] < lo:
            problems.append(f"{axis} = {p_w[i]:.3f} mm is below the min {lo:.3f} mm by {lo - p_w[i]:.3f} mm")
            cand = (lo - p_w[i], p_w[i], lo)
        elif p_w[i] > hi:
            problems.append(f"{axis} = {p_w[i]:.3f} mm is above the max {hi:.3f} mm by {p_w[i] - hi:.3f} mm")
            cand = (p_w[i] - hi, p_w[i], hi)
        else:
            continue
        if worst is None or cand[0] > worst[0]:
            worst = cand
    if problems:
        raise SafetyViolation(
            "workspace (work frame): " + "; ".join(problems),
            limit="workspace",
            value=float(worst[1]),
            bound=float(worst[2]),
            excess=float(worst[0]),
        )


def _valid_command(T_command) -> np.ndarray:
    """``T_command`` as a checked float64 transform; a malformed one is a :class:`SafetyViolation`."""
    try:
        return as_transform(T_command, "T_command")
    except ValueError as e:
        raise SafetyViolation(f"transform: {e}", limit="transform") from None


def check_command(T_current, T_command, limits: SafetyLimits, work_frame) -> None:
    """Check one move of the sensor frame from ``T_current`` to ``T_command`` (4x4, mm, base frame).

    Raises :class:`SafetyViolation` for a malformed command matrix, a target
    outside the work-frame box, a translation above
    ``max_translation_per_move_mm`` or a rotation (angle of
    ``R_cur^T R_cmd``) above ``max_rotation_per_move_deg``.
    """
    T_cmd = _valid_command(T_command)
    check_workspace(T_cmd, limits, work_frame)
    check_step(T_current, T_cmd, limits)


def check_step(T_current, T_command, limits: SafetyLimits) -> None:
    """Raise :class:`SafetyViolation` if one move translates or rotates more than the per-move limits."""
    T_cur = as_transform(T_current, "T_current")
    T_cmd = _valid_command(T_command)
    step = float(np.linalg.norm(T_cmd[:3, 3] - T_cur[:3, 3]))
    if step > limits.max_translation_per_move_mm:
        raise _exceeds("max_translation_per_move_mm", "translation", step, limits.max_translation_per_move_mm, "mm")
    turn = rotation_angle_deg(T_cur[:3, :3], T_cmd[:3, :3])
    if turn > limits.max_rotation_per_move_deg:
        raise _exceeds("max_rotation_per_move_deg", "rotation", turn, limits.max_rotation_per_move_deg, "deg")


def check_motion(speed_mm_s: float | None, accel_mm_s2: float | None, limits: SafetyLimits) -> None:
    """Raise :class:`SafetyViolation` if a requested speed or acceleration is above its cap (``None`` = default)."""
    if speed_mm_s is not None and not speed_mm_s <= limits.max_linear_speed_mm_s:
        raise _exceeds("max_linear_speed_mm_s", "speed", float(speed_mm_s), limits.max_linear_speed_mm_s, "mm/s")
    if accel_mm_s2 is not None and not accel_mm_s2 <= limits.max_linear_accel_mm_s2:
        raise _exceeds("max_linear_accel_mm_s2", "acceleration", float(accel_mm_s2), limits.max_linear_accel_mm_s2, "mm/s^2")


def interpolate_steps(T_from, T_to, max_translation_mm: float, max_rotation_deg: float) -> list[np.ndarray]:
    """Split the move ``T_from -> T_to`` into equal steps within the per-move limits.

    Translation is interpolated linearly and rotation along the geodesic
    (``R_from exp(s log(R_from^T R_to))``). Returns the targets (4x4, mm),
    excluding ``T_from`` and ending exactly at ``T_to``.
    """
    A = as_transform(T_from, "T_from")
    B = as_transform(T_to, "T_to")
    dist = float(np.linalg.norm(B[:3, 3] - A[:3, 3]))
    turn = rotation_angle_deg(A[:3, :3], B[:3, :3])
    margin = 1.0 - 1e-6
    n = max(1, math.ceil(dist / (max_translation_mm * margin)), math.ceil(turn / (max_rotation_deg * margin)))
    rv = matrix_to_rotvec_np(A[:3, :3].T @ B[:3, :3])
    steps = []
    for k in range(1, n):
        s = k / n
        T = np.eye(4)
        T[:3, :3] = A[:3, :3] @ rotvec_to_matrix_np(s * rv)
        T[:3, 3] = (1 - s) * A[:3, 3] + s * B[:3, 3]
        steps.append(T)
    steps.append(B)
    return steps


class SafeRobot(Robot):
    """Wrap ``inner`` so that every move and tap is checked before it is sent.

    On a violation the wrapper calls ``inner.stop()`` and raises
    :class:`SafetyViolation`; the inner robot never receives the command.
    ``work_frame`` is ^B T_W (4x4, mm).
    """

    def __init__(self, inner: Robot, limits: SafetyLimits, work_frame):
        self.inner = inner
        self.limits = limits
        self.work_frame = np.asarray(work_frame, dtype=np.float64)

    @classmethod
    def from_config(cls, inner: Robot, config: RobotConfig) -> "SafeRobot":
        """Wrap ``inner`` with ``config.safety`` and ``config.work_frame``."""
        return cls(inner, config.safety, config.work_frame)

    def _guard(self, check: Callable[[], None]) -> None:
        try:
            check()
        except SafetyViolation:
            self.inner.stop()
            raise

    def move_to(self, T_base_sensor_mm, *, speed_mm_s=None, accel_mm_s2=None) -> None:
        T_cur = self.inner.sensor_pose()

        def check():
            check_motion(speed_mm_s, accel_mm_s2, self.limits)
            check_command(T_cur, T_base_sensor_mm, self.limits, self.work_frame)

        self._guard(check)
        self.inner.move_to(T_base_sensor_mm, speed_mm_s=speed_mm_s, accel_mm_s2=accel_mm_s2)

    def tap(self, forward_mm: float = 10.0, back_mm: float = 5.0, on_contact=None) -> np.ndarray:
        T_cur = self.inner.sensor_pose()

        def check():
            if forward_mm < 0 or back_mm < 0:
                raise SafetyViolation(
                    f"tap: distances must be >= 0 mm, got forward={forward_mm}, back={back_mm}", limit="tap"
                )
            T_fwd, T_back = tap_poses(T_cur, forward_mm, back_mm)
            check_command(T_cur, T_fwd, self.limits, self.work_frame)
            check_command(T_fwd, T_back, self.limits, self.work_frame)

        self._guard(check)
        return self.inner.tap(forward_mm, back_mm, on_contact)

    def approach(self, T_base_sensor_mm, *, speed_mm_s=None, accel_mm_s2=None) -> None:
        """Move to a distant pose (e.g. from home to a start pose) in checked steps.

        The steps are at most :data:`APPROACH_MARGIN` times the per-move
        limits. The target must lie in the workspace; the steps before it may
        lie outside only while closing in on it (their distance to the box
        never grows), so the arm can enter from a pose outside the box. All
        steps are planned and checked before the first is sent, and each is
        checked again against the measured pose as it is sent.
        """
        T_cur = self.inner.sensor_pose()
        steps: list[np.ndarray] = []

        def check():
            check_motion(speed_mm_s, accel_mm_s2, self.limits)
            steps.extend(self.plan_approach(T_base_sensor_mm, T_from=T_cur))

        self._guard(check)
        for T in steps:
            T_now = self.inner.sensor_pose()
            self._guard(lambda: self._check_approach_step(T_now, T))
            self.inner.move_to(T, speed_mm_s=speed_mm_s, accel_mm_s2=accel_mm_s2)

    def plan_approach(self, T_base_sensor_mm, T_from=None) -> list[np.ndarray]:
        """The checked steps :meth:`approach` would send from ``T_from`` (default: the measured pose).

        Moves nothing and stops nothing: raises :class:`SafetyViolation` for a
        target outside the workspace or a step :meth:`approach` would refuse
        (e.g. for a dry run).
        """
        T_cur = self.inner.sensor_pose() if T_from is None else T_from
        T_goal = _valid_command(T_base_sensor_mm)
        check_workspace(T_goal, self.limits, self.work_frame)
        steps = interpolate_steps(
            T_cur,
            T_goal,
            APPROACH_MARGIN * self.limits.max_translation_per_move_mm,
            APPROACH_MARGIN * self.limits.max_rotation_per_move_deg,
        )
        prev = T_cur
        for T in steps:
            self._check_approach_step(prev, T)
            prev = T
        return steps

    def _check_approach_step(self, T_from, T_to) -> None:
        check_step(T_from, T_to, self.limits)
        d_from = workspace_distance(T_from, self.limits, self.work_frame)
        d_to = workspace_distance(T_to, self.limits, self.work_frame)
        if d_to > 0 and d_to > d_from + APPROACH_TOL_MM:
            raise _exceeds("workspace", "approach step distance outside the box", d_to, d_from, "mm")

    def sensor_pose(self) -> np.ndarray:
        return self.inner.sensor_pose()

    def stop(self) -> None:
        self.inner.stop()

    def close(self) -> None:
        self.inner.close()


class LostContactMonitor:
    """Raise :class:`LostContact` when the perceived depth is outside ``[min_depth_mm, max_depth_mm]``
    (or not finite) for ``max_consecutive`` consecutive moves."""

    def __init__(self, min_depth_mm: float = 0.5, max_depth_mm: float = 6.0, max_consecutive: int = 3):
        if not min_depth_mm < max_depth_mm:
            raise ValueError(f"min_depth_mm ({min_depth_mm}) must be < max_depth_mm ({max_depth_mm})")
        if int(max_consecutive) < 1:
            raise ValueError(f"max_consecutive must be >= 1, got {max_consecutive}")
        self.min_depth_mm = float(min_depth_mm)
        self.max_depth_mm = float(max_depth_mm)
        self.max_consecutive = int(max_consecutive)
        self.count = 0
        self.recent: list[float] = []

    def update(self, depth_mm: float) -> None:
        """Record one move's perceived depth (mm); raises :class:`LostContact` at the limit."""
        d = float(depth_mm)
        if math.isfinite(d) and self.min_depth_mm <= d <= self.max_depth_mm:
            self.count = 0
            self.recent = []
            return
        self.count += 1
        self.recent.append(d)
        if self.count >= self.max_consecutive:
            raise LostContact(
                f"perceived depth outside [{self.min_depth_mm:g}, {self.max_depth_mm:g}] mm for "
                f"{self.count} consecutive moves: {[round(x, 3) for x in self.recent]} mm"
            )

    def reset(self) -> None:
        """Forget the run of out-of-range depths."""
        self.count = 0
        self.recent = []


def check_frame_age(t_frame: float, max_age_s: float, now: float | None = None) -> None:
    """Raise :class:`FrameTimeout` if a frame stamped ``t_frame`` (``time.monotonic`` s) is older than ``max_age_s``."""
    now = time.monotonic() if now is None else now
    age = now - t_frame
    if age > max_age_s:
        raise FrameTimeout(f"tactile frame is {age:.3f} s old, above the limit {max_age_s:.3f} s by {age - max_age_s:.3f} s")
