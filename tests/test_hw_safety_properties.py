"""Property tests of the safety layer: random commands, count the unsafe ones that reach the robot (must be zero).

Hypothesis draws a true sensor pose in the workspace, a command (move, tap or
approach) whose target, speed, acceleration and tap distances range over valid
values, values beyond the limits and malformed ones (NaN, inf, bools, arrays,
strings, None, wrong shapes, non-rigid matrices), and a measured pose the robot
may corrupt (NaN, inf, zeros, None, wrong shape, the all-zero UR pose) from its
k-th report on. Every command the inner robot receives is judged by an
independent NumPy oracle written here (work frame by matrix inverse, rotation
angle by arccos of the trace); each refusal must be a ``SafetyViolation`` that
stopped the robot, and commands that are clearly safe must pass.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from test_hw_ur5 import make_ur5

from mjx_push.hardware.config import RobotConfig
from mjx_push.hardware.robot import Robot
from mjx_push.hardware.safety import APPROACH_TOL_MM, SafeRobot, SafetyViolation

CFG = RobotConfig()
W = CFG.work_frame
W_INV = np.linalg.inv(W)
LIM = CFG.safety
LO, HI = np.array(LIM.workspace_min_mm), np.array(LIM.workspace_max_mm)
#: Numerical slack of the oracle at a limit (mm, deg, rigid-transform entries).
ORACLE_TOL = 1e-6
RIGID_TOL = 1e-4
#: How far inside every limit a command must be to count as clearly safe (mm, deg, mm/s).
SAFE_MARGIN = 0.5
#: Each property test stays under ~20 s on one CPU core.
SETTINGS = settings(
    max_examples=1500,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)


# ----- the independent oracle ----------------------------------------------------
def rigid(T) -> bool:
    """A float64 (4, 4) finite proper rigid transform."""
    if not isinstance(T, np.ndarray) or T.dtype != np.float64 or T.shape != (4, 4) or not np.all(np.isfinite(T)):
        return False
    R = T[:3, :3]
    return bool(
        np.allclose(T[3], [0, 0, 0, 1], atol=RIGID_TOL)
        and np.allclose(R.T @ R, np.eye(3), atol=RIGID_TOL)
        and abs(np.linalg.det(R) - 1.0) < RIGID_TOL
    )


def work_position(T) -> np.ndarray:
    return (W_INV @ np.append(T[:3, 3], 1.0))[:3]


def box_distance(T) -> float:
    p = work_position(T)
    return float(np.linalg.norm(np.maximum(LO - p, 0) + np.maximum(p - HI, 0)))


def turn_deg(A, B) -> float:
    c = (np.trace(A[:3, :3].T @ B[:3, :3]) - 1.0) / 2.0
    return math.degrees(math.acos(min(1.0, max(-1.0, c))))


def step_within(A, B, margin: float) -> bool:
    return (
        np.linalg.norm(B[:3, 3] - A[:3, 3]) <= LIM.max_translation_per_move_mm - margin
        and turn_deg(A, B) <= LIM.max_rotation_per_move_deg - margin
    )


def motion_within(value, cap: float, margin: float = -ORACLE_TOL) -> bool:
    return value is None or (type(value) is float and math.isfinite(value) and margin < value <= cap - margin)


def unsafe(move) -> list[str]:
    """Why a move the inner robot received was unsafe (empty: it was safe)."""
    mode, T_true, T, v, a, report_ok = move
    why = []
    if not report_ok:
        why.append("sent after a corrupt measured pose")
    if not rigid(T):
        return why + ["not a float64 rigid transform"]
    if mode == "approach":
        if box_distance(T) > box_distance(T_true) + APPROACH_TOL_MM + ORACLE_TOL and box_distance(T) > 0:
            why.append("approach step moves away from the workspace")
    elif box_distance(T) > ORACLE_TOL:
        why.append("outside the workspace")
    if not step_within(T_true, T, -ORACLE_TOL):
        why.append("step too large from the true pose")
    if not motion_within(v, LIM.max_linear_speed_mm_s):
        why.append(f"speed {v!r}")
    if not motion_within(a, LIM.max_linear_accel_mm_s2):
        why.append(f"acceleration {a!r}")
    return why


# ----- the robot under the safety layer ------------------------------------------
def corrupted(kind: str, T: np.ndarray):
    if kind == "nan":
        bad = T.copy()
        bad[1, 3] = np.nan
        return bad
    if kind == "inf":
        bad = T.copy()
        bad[0, 0] = np.inf
        return bad
    if kind in ("far", "very_far"):
        bad = T.copy()
        bad[:3, 3] += 1e6 if kind == "far" else 1e300
        return bad
    return {
        "zeros": np.zeros((4, 4)),
        "none": None,
        "identity": np.eye(4),
        "shape": T[:3, :3].copy(),
        "flat": T.ravel(),
        "near_base": np.eye(4) + np.pad([[1.0], [2.0], [3.0]], ((0, 1), (3, 0))),
    }[kind]


class RecordingRobot(Robot):
    """A perfect robot that records every command; ``sensor_pose`` turns corrupt from call ``corrupt_from`` on."""

    def __init__(self, T0, corrupt: str, corrupt_from: int):
        self.T = T0.copy()
        self.corrupt, self.corrupt_from = corrupt, corrupt_from
        self.reads = 0
        self.report_ok = True
        self.mode = ""
        self.received: list[tuple] = []
        self.taps: list[tuple] = []
        self.stops = 0

    def sensor_pose(self):
        self.reads += 1
        self.report_ok = self.corrupt == "ok" or self.reads <= self.corrupt_from
        return self.T.copy() if self.report_ok else corrupted(self.corrupt, self.T)

    def move_to(self, T, *, speed_mm_s=None, accel_mm_s2=None):
        self.received.append((self.mode, self.T.copy(), T, speed_mm_s, accel_mm_s2, self.report_ok))
        if rigid(T):
            self.T = T.copy()

    def tap(self, forward_mm=10.0, back_mm=5.0, on_contact=None):
        self.taps.append((forward_mm, back_mm))
        T_fwd = self.T @ _along_z(forward_mm)
        self.move_to(T_fwd)
        self.move_to(T_fwd @ _along_z(-back_mm))
        return T_fwd

    def stop(self):
        self.stops += 1

    def close(self):
        pass


def _along_z(d) -> np.ndarray:
    D = np.eye(4)
    D[2, 3] = d
    return D


# ----- strategies ----------------------------------------------------------------
def _rotation(axis, deg) -> np.ndarray:
    axis = np.asarray(axis, float)
    n = np.linalg.norm(axis)
    k = axis / n if n > 1e-9 else np.array([0.0, 0.0, 1.0])
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    t = math.radians(deg)
    return np.eye(3) + math.sin(t) * K + (1 - math.cos(t)) * K @ K


def _at(p_w, R_rel) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = W[:3, :3] @ R_rel
    T[:3, 3] = (W @ np.append(p_w, 1.0))[:3]
    return T


vectors = st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3)
inside = st.tuples(*(st.floats(lo + SAFE_MARGIN + 1.0, hi - SAFE_MARGIN - 1.0) for lo, hi in zip(LO, HI, strict=True)))
true_poses = st.builds(lambda p, ax, deg: _at(np.array(p), _rotation(ax, deg)), inside, vectors, st.floats(0, 30))

#: A target relative to the true pose: (kind, translation mm, axis, angle deg, malformation).
targets = st.tuples(
    st.sampled_from(["small", "small", "step", "inside", "far"]),
    st.lists(st.floats(-40.0, 40.0), min_size=3, max_size=3),
    vectors,
    st.floats(0.0, 30.0),
    st.sampled_from(["none"] * 20 + ["nan", "inf", "shape", "None", "string", "scaled", "bool", "complex", "list"]),
)


def build_target(T0, spec):
    kind, offset, axis, deg, malformed = spec
    T = T0.copy()
    if kind in ("small", "step"):  # small: mostly within the per-move limits; step: often beyond them
        scale = 0.4 if kind == "small" else 1.0
        T[:3, :3] = T0[:3, :3] @ _rotation(axis, 0.6 * deg if kind == "small" else deg)
        T[:3, 3] = T0[:3, 3] + scale * np.array(offset)
    elif kind == "inside":  # anywhere in the box: an approach target
        T = _at(LO + (np.array(offset) + 40.0) / 80.0 * (HI - LO), _rotation(axis, deg))
    else:
        T = _at(np.array(offset) * np.array([10.0, 20.0, 20.0]), _rotation(axis, deg))  # anywhere near the box
    if malformed == "nan":
        T[2, 1] = np.nan
    elif malformed == "inf":
        T[0, 3] = -np.inf
    elif malformed == "shape":
        return T[:3]
    elif malformed == "None":
        return None
    elif malformed == "string":
        return "T"
    elif malformed == "scaled":
        T[:3, :3] *= 1.01
    elif malformed == "bool":
        return np.eye(4, dtype=bool)
    elif malformed == "complex":
        return T.astype(complex)
    elif malformed == "list":
        return T.tolist()
    return T


#: Speeds/accelerations: about three in four within the caps (or None), the rest anything at all.
good_motions = st.one_of(st.none(), st.floats(1.0, 99.0), st.integers(1, 99), st.floats(1.0, 99.0).map(np.float32))
bad_motions = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(-600.0, 600.0),
    st.integers(-(10**400), 10**400),
    st.integers(-5, 600),
    st.booleans(),
    st.floats(0.0, 600.0).map(lambda x: np.array([x])),
    st.floats(0.0, 600.0).map(np.array),
    st.text(max_size=3),
)
motions = st.sampled_from([good_motions] * 3 + [bad_motions]).flatmap(lambda strategy: strategy)
bad_distances = st.one_of(
    st.floats(-5.0, 40.0),
    st.floats(allow_nan=True, allow_infinity=True),
    st.booleans(),
    st.integers(-3, 30),
    st.just(np.array([10.0])),
    st.none(),
)
distances = st.sampled_from([st.floats(0.0, 12.0)] * 3 + [bad_distances]).flatmap(lambda strategy: strategy)
corruptions = st.tuples(
    st.sampled_from(
        ["ok"] * 10 + ["nan", "inf", "zeros", "none", "identity", "shape", "flat", "near_base", "far", "very_far"]
    ),
    st.integers(0, 3),
)


def clearly_safe_motion(value, cap) -> bool:
    if value is None:
        return True
    return (
        not isinstance(value, (bool, np.bool_))
        and isinstance(value, (int, float, np.floating))
        and SAFE_MARGIN < value < cap - SAFE_MARGIN
    )


# ----- properties ------------------------------------------------------------------
@SETTINGS
@given(
    T0=true_poses,
    op=st.sampled_from(["move_to", "move_to", "tap", "approach"]),
    target=targets,
    speed=motions,
    accel=motions,
    forward=distances,
    back=distances,
    corruption=corruptions,
)
def test_no_unsafe_command_reaches_the_robot(T0, op, target, speed, accel, forward, back, corruption):
    robot = RecordingRobot(T0, *corruption)
    robot.mode = op
    safe = SafeRobot(robot, LIM, W)
    T_cmd = build_target(T0, target)
    refused = None
    try:
        if op == "move_to":
            safe.move_to(T_cmd, speed_mm_s=speed, accel_mm_s2=accel)
        elif op == "tap":
            safe.tap(forward, back)
        else:
            safe.approach(T_cmd, speed_mm_s=speed, accel_mm_s2=accel)
    except SafetyViolation as e:  # anything else is a traceback the layer let through
        refused = e
    event(f"{op}: {'refused (' + refused.limit + ')' if refused else 'sent'}, {len(robot.received)} moves")
    reached_unsafe = [(move[2], why) for move in robot.received if (why := unsafe(move))]
    assert reached_unsafe == [], reached_unsafe
    for forward_sent, back_sent in robot.taps:
        assert type(forward_sent) is float and type(back_sent) is float
        assert math.isfinite(forward_sent) and forward_sent >= 0 and math.isfinite(back_sent) and back_sent >= 0
    if refused is not None:
        assert robot.stops == 1, "a refusal must stop the robot exactly once"
    else:
        assert robot.stops == 0
    clear = (
        op == "move_to"
        and target[4] == "none"
        and target[0] in ("small", "step")
        and corruption[0] == "ok"
        and np.all(work_position(T_cmd) > LO + SAFE_MARGIN)
        and np.all(work_position(T_cmd) < HI - SAFE_MARGIN)
        and step_within(T0, T_cmd, SAFE_MARGIN)
        and clearly_safe_motion(speed, LIM.max_linear_speed_mm_s)
        and clearly_safe_motion(accel, LIM.max_linear_accel_mm_s2)
    )
    if clear:
        assert refused is None and len(robot.received) == 1, refused


ur_poses = st.one_of(
    st.none(),
    st.just([float("nan")] * 6),
    st.just([0.0] * 6),
    st.just([0.1] * 5),
    st.just("pose"),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=6, max_size=6),
)


@SETTINGS
@given(
    T0=true_poses,
    target=targets,
    speed=motions,
    accel=motions,
    corrupt=st.sampled_from([st.none()] * 3 + [ur_poses]).flatmap(lambda strategy: strategy),
)
def test_the_ur5_driver_under_the_safety_layer_sends_only_safe_movel(T0, target, speed, accel, corrupt):
    """End to end through the real UR5 driver: every ``moveL`` it sends has a finite pose in the box and
    0 < v, a <= the caps (m/s, m/s^2); every refusal sent ``stopL``."""
    inner, fake = make_ur5(T0=T0)
    safe = SafeRobot.from_config(inner, CFG)
    if corrupt is not None:
        fake.tcp_pose = corrupt
    n_calls = len(fake.calls)
    try:
        safe.move_to(build_target(T0, target), speed_mm_s=speed, accel_mm_s2=accel)
        refused = False
    except SafetyViolation:
        refused = True
    new = fake.calls[n_calls:]
    event("refused" if refused else "sent")
    for name, *args in new:
        if name == "moveL":
            pose, v, a = args
            assert len(pose) == 6 and all(type(x) is float and math.isfinite(x) for x in pose)
            assert 0 < v <= LIM.max_linear_speed_mm_s / 1000 and 0 < a <= LIM.max_linear_accel_mm_s2 / 1000
            T = np.eye(4)
            T[:3, :3] = _rotation(pose[3:], math.degrees(np.linalg.norm(pose[3:])))
            T[:3, 3] = np.array(pose[:3]) * 1000.0
            assert box_distance(T) <= 1e-3 and step_within(T0, T, -1e-3)
    if refused:
        assert [c[0] for c in new] == ["stopL"]


def test_the_reported_cases_are_refused_with_a_stop():
    """The seven commands and three measured poses that once got past the layer or raised without stop()."""
    T0 = _at(np.zeros(3), np.eye(3))
    for kwargs in (
        {"accel_mm_s2": -100.0},
        {"accel_mm_s2": 0.0},
        {"accel_mm_s2": -1},
        {"speed_mm_s": -20.0},
        {"speed_mm_s": 0},
        {"speed_mm_s": True},
        {"speed_mm_s": np.array([20.0])},
    ):
        robot = RecordingRobot(T0, "ok", 0)
        with pytest.raises(SafetyViolation, match="expected a finite number > 0"):
            SafeRobot(robot, LIM, W).move_to(T0, **kwargs)
        assert robot.received == [] and robot.stops == 1, kwargs
    for kind in ("nan", "zeros", "none", "identity", "shape"):
        robot = RecordingRobot(T0, kind, 0)
        with pytest.raises(SafetyViolation, match="measured_pose"):
            SafeRobot(robot, LIM, W).move_to(T0)
        assert robot.received == [] and robot.stops == 1, kind


def test_unsafe_counts_are_judged_by_the_oracle():
    """The oracle itself flags each kind of unsafe move (so a zero count above means something)."""
    T0 = _at(np.zeros(3), np.eye(3))
    far = T0.copy()
    far[:3, 3] += 30.0 * W[:3, 2]
    out = _at(np.array([70.0, 0.0, 0.0]), np.eye(3))
    assert unsafe(("move_to", T0, T0, None, None, True)) == []
    assert unsafe(("move_to", T0, far, None, None, True)) == ["step too large from the true pose"]
    assert "outside the workspace" in unsafe(("move_to", T0, out, None, None, True))
    assert unsafe(("move_to", T0, T0, True, None, True)) == ["speed True"]
    assert unsafe(("move_to", T0, T0, None, -1.0, True)) == ["acceleration -1.0"]
    assert unsafe(("move_to", T0, T0.tolist(), None, None, True)) == ["not a float64 rigid transform"]
    assert unsafe(("move_to", T0, T0, None, None, False)) == ["sent after a corrupt measured pose"]
