"""Safety layer: every refusal happens before the (fake) controller sees a move, and stops the arm."""

import numpy as np
import pytest
import transforms3d.axangles as ax
from test_hw_ur5 import make_ur5

from mjx_push.hardware.config import RobotConfig, SafetyLimits
from mjx_push.hardware.robot import translate_along_z
from mjx_push.hardware.safety import (
    FrameTimeout,
    LostContact,
    LostContactMonitor,
    SafeRobot,
    SafetyViolation,
    check_command,
    check_frame_age,
    interpolate_steps,
    workspace_distance,
)

CFG = RobotConfig()
W = CFG.work_frame
LIM = CFG.safety


def at_work(p_w, R=None):
    """Base-frame sensor pose at work-frame position ``p_w`` (mm), work-frame orientation by default."""
    T = np.eye(4)
    T[:3, :3] = W[:3, :3] if R is None else R
    T[:3, 3] = W[:3, :3] @ np.asarray(p_w, float) + W[:3, 3]
    return T


def rotated(T, axis, deg):
    out = T.copy()
    out[:3, :3] = T[:3, :3] @ ax.axangle2mat(axis, np.radians(deg))
    return out


def test_check_command_accepts_small_move():
    check_command(at_work([0, 0, 0]), at_work([0, 5, 10]), LIM, W)


def test_workspace_violation_names_axis_and_excess():
    with pytest.raises(SafetyViolation) as e:
        check_command(at_work([55, 0, 0]), at_work([70, 0, 0]), LIM, W)
    assert e.value.limit == "workspace"
    assert e.value.excess == pytest.approx(10.0, abs=1e-4)
    assert "x = 70.000 mm is above the max 60.000 mm by 10.000 mm" in str(e.value)
    with pytest.raises(SafetyViolation, match="z = -110.000 mm is below the min -100.000 mm by 10.000 mm"):
        check_command(at_work([0, 0, -95]), at_work([0, 0, -110]), LIM, W)


def test_step_and_rotation_violations():
    with pytest.raises(SafetyViolation) as e:
        check_command(at_work([0, 0, 0]), at_work([0, 0, 30]), LIM, W)
    assert e.value.limit == "max_translation_per_move_mm"
    assert e.value.excess == pytest.approx(5.0, abs=1e-4)
    assert "by 5.000 mm" in str(e.value)
    with pytest.raises(SafetyViolation) as e:
        check_command(at_work([0, 0, 0]), rotated(at_work([0, 0, 0]), [1, 1, 0], 25.0), LIM, W)
    assert e.value.limit == "max_rotation_per_move_deg"
    assert e.value.value == pytest.approx(25.0, abs=1e-6)
    assert "by 5.000 deg" in str(e.value)
    check_command(at_work([0, 0, 0]), rotated(at_work([0, 0, 0]), [0, 0, 1], 19.9), LIM, W)


def test_malformed_command_is_a_violation():
    bad = at_work([0, 0, 0])
    bad[1, 1] = np.inf
    with pytest.raises(SafetyViolation, match="transform"):
        check_command(at_work([0, 0, 0]), bad, LIM, W)


def make_safe():
    inner, fake = make_ur5()
    return SafeRobot.from_config(inner, CFG), fake


@pytest.mark.parametrize(
    "target, limit",
    [
        (lambda T: at_work([0, 0, -120]), "workspace"),
        (lambda T: at_work([0, 26, 0]), "max_translation_per_move_mm"),
        (lambda T: rotated(T, [0, 1, 0], 30.0), "max_rotation_per_move_deg"),
    ],
)
def test_saferobot_refuses_before_the_controller(target, limit):
    robot, fake = make_safe()
    T_cmd = target(robot.sensor_pose())
    n_calls = len(fake.calls)
    with pytest.raises(SafetyViolation) as e:
        robot.move_to(T_cmd)
    assert e.value.limit == limit
    new = fake.names()[n_calls:]
    assert "moveL" not in new and "isPoseWithinSafetyLimits" not in new
    assert new == ["stopL"]


def test_saferobot_refuses_fast_moves_and_bad_taps():
    robot, fake = make_safe()
    with pytest.raises(SafetyViolation, match="max_linear_speed_mm_s"):
        robot.move_to(robot.sensor_pose(), speed_mm_s=150.0)
    with pytest.raises(SafetyViolation, match="max_linear_accel_mm_s2"):
        robot.move_to(robot.sensor_pose(), accel_mm_s2=1e4)
    with pytest.raises(SafetyViolation, match="max_translation_per_move_mm"):
        robot.tap(forward_mm=30.0)
    with pytest.raises(SafetyViolation, match="tap"):
        robot.tap(forward_mm=-1.0)
    assert fake.moves() == []
    assert fake.names().count("stopL") == 4


def test_saferobot_tap_leaving_workspace_is_refused():
    inner, fake = make_ur5(T0=at_work([0, 0, 495]))
    robot = SafeRobot.from_config(inner, CFG)
    with pytest.raises(SafetyViolation, match="z = 505.000 mm is above the max 500.000 mm by 5.000 mm"):
        robot.tap()
    assert fake.moves() == []


def test_saferobot_passes_good_commands():
    robot, fake = make_safe()
    T = at_work([2, 10, 15])
    robot.move_to(T)
    np.testing.assert_allclose(robot.sensor_pose(), T, atol=1e-3)
    T_contact = robot.tap()
    np.testing.assert_allclose(T_contact, translate_along_z(T, 10.0), atol=1e-3)
    assert len(fake.moves()) == 3 and "stopL" not in fake.names()


def test_interpolate_steps_within_limits():
    A = at_work([0, 0, 0])
    B = rotated(at_work([0, 100, 50]), [1, 0, 0], 70.0)
    steps = interpolate_steps(A, B, 25.0, 20.0)
    assert len(steps) == 5  # 111.8 mm / 25 -> 5 steps; 70 deg / 20 -> 4
    np.testing.assert_allclose(steps[-1], B)
    prev = A
    for T in steps:
        check_command(prev, T, SafetyLimits(workspace_min_mm=(-1e4,) * 3, workspace_max_mm=(1e4,) * 3), W)
        prev = T


def test_approach_moves_in_checked_steps_and_checks_the_whole_path_first():
    robot, fake = make_safe()
    goal = at_work([0, 200, 150])
    robot.approach(goal)
    assert len(fake.moves()) == 12  # 250 mm in steps of at most 0.9 * 25 mm
    np.testing.assert_allclose(robot.sensor_pose(), goal, atol=1e-3)
    n = len(fake.moves())
    with pytest.raises(SafetyViolation, match="workspace"):
        robot.approach(at_work([0, 200, 600]))
    assert len(fake.moves()) == n and fake.names()[-1] == "stopL"


def test_approach_enters_the_workspace_from_outside_but_never_leaves_it():
    inner, fake = make_ur5(T0=rotated(at_work([150, -50, 0]), [0, 1, 0], 40.0))  # 90 mm above the box
    robot = SafeRobot.from_config(inner, CFG)
    with pytest.raises(SafetyViolation, match="max_translation_per_move_mm"):
        robot.move_to(at_work([0, 0, 0]))
    robot.approach(at_work([0, 0, 0]))
    np.testing.assert_allclose(robot.sensor_pose(), at_work([0, 0, 0]), atol=1e-3)
    n = len(fake.moves())
    assert n == 8  # 158 mm and 40 deg in steps of at most 22.5 mm and 18 deg
    with pytest.raises(SafetyViolation, match="approach step distance outside the box"):
        robot._check_approach_step(at_work([70, 0, 0]), at_work([80, 0, 0]))  # moving away from the box
    assert workspace_distance(at_work([70, 0, 0]), LIM, W) == pytest.approx(10.0, abs=1e-4)
    assert workspace_distance(at_work([0, 0, 0]), LIM, W) == 0.0
    inner3, fake3 = make_ur5(T0=at_work([0, 0, 0]))
    robot3 = SafeRobot.from_config(inner3, CFG)
    with pytest.raises(SafetyViolation, match="workspace"):
        robot3.approach(at_work([100, 0, 0]))
    assert fake3.moves() == []


def test_lost_contact_monitor():
    m = LostContactMonitor(min_depth_mm=0.5, max_depth_mm=6.0, max_consecutive=3)
    for d in [2.0, 0.1, 0.2, 3.0, 7.0, float("nan")]:
        m.update(d)
    with pytest.raises(LostContact, match=r"3 consecutive moves: \[7.0, nan, 0.0\]"):
        m.update(0.0)
    m.reset()
    m.update(0.0)
    with pytest.raises(ValueError):
        LostContactMonitor(5.0, 1.0)


def test_check_frame_age():
    check_frame_age(10.0, 0.1, now=10.05)
    with pytest.raises(FrameTimeout, match="0.200 s old"):
        check_frame_age(10.0, 0.1, now=10.2)


def test_implausible_measured_poses_and_endless_approaches_are_refused_with_a_stop():
    huge = SafetyLimits(workspace_min_mm=(-1e5,) * 3, workspace_max_mm=(1e5,) * 3)
    far = at_work([0, 0, 0])
    far[:3, 3] += [20_000.0, 0.0, 0.0]  # 20 m from the base: a corrupt state
    inner, fake = make_ur5(T0=far)
    with pytest.raises(SafetyViolation, match="beyond any arm's reach") as e:
        SafeRobot(inner, huge, W).move_to(far)
    assert e.value.limit == "measured_pose" and fake.moves() == [] and fake.names()[-1] == "stopL"
    inner, fake = make_ur5()
    goal = at_work([0, 0, 0])
    goal[:3, 3] += [30_000.0, 0.0, 0.0]  # in the huge box, but 1300+ approach steps away
    with pytest.raises(SafetyViolation, match="more than the allowed 1000") as e:
        SafeRobot(inner, huge, W).approach(goal)
    assert e.value.limit == "approach" and fake.moves() == [] and fake.names()[-1] == "stopL"
