"""Software safety layer: every command is checked before it reaches the robot.

:func:`check_command` tests one move (workspace box in the work frame, step
size, rotation per step), :func:`check_motion` its speed and acceleration
(finite numbers in ``(0, cap]``, no bools or arrays) and
:func:`check_measured_pose` the pose the robot reports (a finite rigid
transform, not inside the robot's base). :class:`SafeRobot` wraps any
:class:`Robot` and refuses (stop, then raise :class:`SafetyViolation`) before
the inner robot sees a bad command or acts on a corrupt measured pose.
:class:`LostContactMonitor` and :func:`check_frame_age` (from ``watchdogs``,
re-exported here) watch the tactile loop (depth out of range, stale frames).

This layer does not replace the controller's own safety configuration
(safety planes, reduced mode, protective stops): set those up on the pendant too.
"""

from __future__ import annotations

import math
from collections.abc import Callable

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
from mjx_push.hardware.watchdogs import (  # noqa: F401  (re-exported: part of the safety layer's API)
    FrameTimeout,
    LostContact,
    LostContactMonitor,
    check_frame_age,
)

#: :meth:`SafeRobot.approach` plans its steps at this fraction of the per-move
#: limits, so that tracking error in the measured pose between steps cannot
#: push a step over a limit.
APPROACH_MARGIN = 0.9

#: Slack (mm) on "never further from the workspace" for approach steps (pose noise).
APPROACH_TOL_MM = 0.5

#: A measured tip centre this close to the base origin (mm) would be inside the robot's base: the
#: state is corrupt, e.g. the all-zero pose a driver reports before its first robot state.
BASE_CLEARANCE_MM = 50.0
#: ... and one this far from it (mm) is beyond the reach of any arm this layer drives (a UR5 reaches 850 mm).
MAX_MEASURED_DISTANCE_MM = 10_000.0
#: Most steps :meth:`SafeRobot.approach` plans (1000 x 22.5 mm = 22.5 m): more means a corrupt target or frame.
MAX_APPROACH_STEPS = 1000


class SafetyViolation(Exception):
    """A command broke a safety limit. ``limit`` names it; ``value``, ``bound`` and ``excess`` quantify it."""

    def __init__(
        self, message: str, *, limit: str, value: float = math.nan, bound: float = math.nan, excess: float = math.nan
    ):
        super().__init__(message)
        self.limit = limit
        self.value = value
        self.bound = bound
        self.excess = excess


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
    gap = np.maximum(np.asarray(limits.workspace_min_mm) - p, 0.0) + np.maximum(
        p - np.asarray(limits.workspace_max_mm), 0.0
    )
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
    """``T_command`` as a checked float64 transform (a copy); a malformed one is a :class:`SafetyViolation`."""
    try:
        return np.array(as_transform(T_command, "T_command"))
    except (ValueError, TypeError) as e:
        raise SafetyViolation(f"transform: {e}", limit="transform") from None


def check_measured_pose(T_measured) -> np.ndarray:
    """The robot's reported sensor pose as a checked float64 transform (a copy).

    Raises :class:`SafetyViolation` (``limit="measured_pose"``) for no pose,
    a malformed or non-finite transform, or a tip centre within
    :data:`BASE_CLEARANCE_MM` of the base origin or farther than
    :data:`MAX_MEASURED_DISTANCE_MM` from it.
    """
    if T_measured is None:
        raise SafetyViolation("measured_pose: the robot reported no pose (None)", limit="measured_pose")
    try:
        T = np.array(as_transform(T_measured, "measured pose"))
    except (ValueError, TypeError) as e:
        raise SafetyViolation(f"measured_pose: {e}", limit="measured_pose") from None
    distance = math.hypot(*T[:3, 3])
    if distance > MAX_MEASURED_DISTANCE_MM:
        raise SafetyViolation(
            f"measured_pose: the tip centre is {distance:.6g} mm from the base origin, beyond any arm's reach "
            f"(allowed: <= {MAX_MEASURED_DISTANCE_MM:g} mm)",
            limit="measured_pose",
            value=distance,
            bound=MAX_MEASURED_DISTANCE_MM,
        )
    if distance < BASE_CLEARANCE_MM:
        raise SafetyViolation(
            f"measured_pose: the tip centre is {distance:.3f} mm from the base origin, inside the robot's base "
            f"(allowed: >= {BASE_CLEARANCE_MM:g} mm; an all-zero pose means no robot state was received)",
            limit="measured_pose",
            value=distance,
            bound=BASE_CLEARANCE_MM,
        )
    return T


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


def motion_scalar(name: str, value, unit: str) -> float:
    """``value`` as a finite float > 0, else :class:`SafetyViolation` (``limit=name``).

    Only real scalars count: ``int``, ``float`` and NumPy scalar numbers; bools,
    arrays (even one-element or 0-d ones), strings and ``None`` are refused.
    """
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise SafetyViolation(
            f"{name}: expected a finite number > 0 {unit}, got {type(value).__name__} {_short(value)}", limit=name
        )
    try:
        v = float(value)
    except OverflowError:
        v = math.inf
    if not (math.isfinite(v) and v > 0):
        raise SafetyViolation(f"{name}: expected a finite number > 0 {unit}, got {v!r}", limit=name, value=v)
    return v


def _short(value) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def check_motion(speed_mm_s, accel_mm_s2, limits: SafetyLimits) -> tuple[float | None, float | None]:
    """Check a move's speed and acceleration (``None`` = the robot's default); return them as floats.

    Raises :class:`SafetyViolation` unless each is ``None`` or a finite real
    number in ``(0, cap]`` (see :func:`motion_scalar`).
    """
    v = a = None
    if speed_mm_s is not None:
        v = motion_scalar("speed_mm_s", speed_mm_s, "mm/s")
        if v > limits.max_linear_speed_mm_s:
            raise _exceeds("max_linear_speed_mm_s", "speed", v, limits.max_linear_speed_mm_s, "mm/s")
    if accel_mm_s2 is not None:
        a = motion_scalar("accel_mm_s2", accel_mm_s2, "mm/s^2")
        if a > limits.max_linear_accel_mm_s2:
            raise _exceeds("max_linear_accel_mm_s2", "acceleration", a, limits.max_linear_accel_mm_s2, "mm/s^2")
    return v, a


def check_tap(forward_mm, back_mm) -> tuple[float, float]:
    """A tap's distances as floats, refused (:class:`SafetyViolation`) unless finite real numbers >= 0."""
    out = []
    for name, d in (("forward_mm", forward_mm), ("back_mm", back_mm)):
        ok = not isinstance(d, (bool, np.bool_)) and isinstance(d, (int, float, np.integer, np.floating))
        try:
            ok = ok and math.isfinite(float(d)) and float(d) >= 0
        except OverflowError:
            ok = False
        if not ok:
            raise SafetyViolation(f"tap: {name} must be a finite number >= 0 mm, got {_short(d)}", limit="tap")
        out.append(float(d))
    return out[0], out[1]


def interpolate_steps(
    T_from, T_to, max_translation_mm: float, max_rotation_deg: float, max_steps: int | None = None
) -> list[np.ndarray]:
    """Split the move ``T_from -> T_to`` into equal steps within the per-move limits.

    Translation is interpolated linearly and rotation along the geodesic
    (``R_from exp(s log(R_from^T R_to))``). Returns the targets (4x4, mm),
    excluding ``T_from`` and ending exactly at ``T_to``. More than
    ``max_steps`` steps (or an overflowing distance) is a ``ValueError``.
    """
    A = as_transform(T_from, "T_from")
    B = as_transform(T_to, "T_to")
    with np.errstate(over="ignore"):
        dist = math.hypot(*(B[:3, 3] - A[:3, 3]))
    turn = rotation_angle_deg(A[:3, :3], B[:3, :3])
    margin = 1.0 - 1e-6
    if not math.isfinite(dist):
        raise ValueError(f"interpolate_steps: the distance {dist} mm cannot be split into steps")
    n = max(1, math.ceil(dist / (max_translation_mm * margin)), math.ceil(turn / (max_rotation_deg * margin)))
    if max_steps is not None and n > max_steps:
        raise ValueError(
            f"interpolate_steps: {dist:.6g} mm and {turn:.3f} deg need {n} steps, more than the allowed {max_steps}"
        )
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
    :class:`SafetyViolation`; the inner robot never receives the command. A
    corrupt measured pose (:func:`check_measured_pose`) is a violation too.
    The inner robot receives the checked values: a float64 4x4 copy of the
    target and float (or ``None``) speed and acceleration. ``work_frame`` is
    ^B T_W (4x4, mm).
    """

    def __init__(self, inner: Robot, limits: SafetyLimits, work_frame):
        self.inner = inner
        self.limits = limits
        self.work_frame = np.array(as_transform(work_frame, "work_frame"))

    @classmethod
    def from_config(cls, inner: Robot, config: RobotConfig) -> SafeRobot:
        """Wrap ``inner`` with ``config.safety`` and ``config.work_frame``."""
        return cls(inner, config.safety, config.work_frame)

    def _guard(self, check: Callable[[], object]):
        """Run ``check``; on a :class:`SafetyViolation` stop the robot and re-raise. Returns its result."""
        try:
            return check()
        except SafetyViolation:
            self.inner.stop()
            raise

    def _measured(self) -> np.ndarray:
        """The inner robot's measured pose, checked; a corrupt one stops the robot."""

        def read():
            try:
                T = self.inner.sensor_pose()
            except (ValueError, TypeError) as e:
                raise SafetyViolation(f"measured_pose: {e}", limit="measured_pose") from None
            return check_measured_pose(T)

        return self._guard(read)

    def move_to(self, T_base_sensor_mm, *, speed_mm_s=None, accel_mm_s2=None) -> None:
        T_cur = self._measured()

        def check():
            v, a = check_motion(speed_mm_s, accel_mm_s2, self.limits)
            T_cmd = _valid_command(T_base_sensor_mm)
            check_command(T_cur, T_cmd, self.limits, self.work_frame)
            return T_cmd, v, a

        T_cmd, v, a = self._guard(check)
        self.inner.move_to(T_cmd, speed_mm_s=v, accel_mm_s2=a)

    def tap(self, forward_mm: float = 10.0, back_mm: float = 5.0, on_contact=None) -> np.ndarray:
        T_cur = self._measured()

        def check():
            forward, back = check_tap(forward_mm, back_mm)
            T_fwd, T_back = tap_poses(T_cur, forward, back)
            check_command(T_cur, T_fwd, self.limits, self.work_frame)
            check_command(T_fwd, T_back, self.limits, self.work_frame)
            return forward, back

        forward, back = self._guard(check)
        return self.inner.tap(forward, back, on_contact)

    def approach(self, T_base_sensor_mm, *, speed_mm_s=None, accel_mm_s2=None) -> None:
        """Move to a distant pose (e.g. from home to a start pose) in checked steps.

        The steps are at most :data:`APPROACH_MARGIN` times the per-move
        limits. The target must lie in the workspace; the steps before it may
        lie outside only while closing in on it (their distance to the box
        never grows), so the arm can enter from a pose outside the box. All
        steps are planned and checked before the first is sent, and each is
        checked again against the measured pose as it is sent.
        """
        T_cur = self._measured()

        def check():
            motion = check_motion(speed_mm_s, accel_mm_s2, self.limits)
            return motion, self.plan_approach(T_base_sensor_mm, T_from=T_cur)

        (v, a), steps = self._guard(check)
        for T in steps:
            T_now = self._measured()
            self._guard(lambda T_now=T_now, T=T: self._check_approach_step(T_now, T))
            self.inner.move_to(T, speed_mm_s=v, accel_mm_s2=a)

    def plan_approach(self, T_base_sensor_mm, T_from=None) -> list[np.ndarray]:
        """The checked steps :meth:`approach` would send from ``T_from`` (default: the measured pose).

        Moves nothing and stops nothing: raises :class:`SafetyViolation` for a
        target outside the workspace or a step :meth:`approach` would refuse
        (e.g. for a dry run).
        """
        T_cur = check_measured_pose(self.inner.sensor_pose() if T_from is None else T_from)
        T_goal = _valid_command(T_base_sensor_mm)
        check_workspace(T_goal, self.limits, self.work_frame)
        try:
            steps = interpolate_steps(
                T_cur,
                T_goal,
                APPROACH_MARGIN * self.limits.max_translation_per_move_mm,
                APPROACH_MARGIN * self.limits.max_rotation_per_move_deg,
                MAX_APPROACH_STEPS,
            )
        except ValueError as e:
            raise SafetyViolation(f"approach: {e}", limit="approach") from None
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
