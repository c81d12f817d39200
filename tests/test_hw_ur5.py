"""UR5 driver against a recording fake of the two ur_rtde interfaces."""

import subprocess
import sys

import numpy as np
import pytest
import transforms3d.axangles as ax

from mjx_push.hardware.config import RobotConfig, robot_config_from_dict
from mjx_push.hardware.robot import ProtectiveStop, RobotDisconnected, RobotError
from mjx_push.hardware.safety import SafetyViolation
from mjx_push.hardware.ur5 import UR5, matrix_to_ur_pose, safety_stop_reasons

PROTECTIVE_STOP_BIT = 1 << 2


class FakeRTDE:
    """Recording fake of RTDEControlInterface + RTDEReceiveInterface sharing one call log.

    ``moveL`` teleports the TCP to the target; set ``fail_moves`` to make the
    next move end in a protective stop.
    """

    def __init__(self, tcp_pose):
        self.calls = []
        self.tcp_pose = list(tcp_pose)
        self.tcp_offset = [0.0] * 6
        self.connected = True
        self.protective = False
        self.fail_moves = False
        self.reachable = True
        self.control = _Iface(self, "control")
        self.receive = _Iface(self, "receive")

    def moves(self):
        return [c for c in self.calls if c[0] == "moveL"]

    def names(self):
        return [c[0] for c in self.calls]


class _Iface:
    def __init__(self, fake, side):
        self._f = fake
        self._side = side

    def _rec(self, name, *args):
        self._f.calls.append((name, *args))

    # RTDEControlInterface
    def setTcp(self, pose):
        self._rec("setTcp", list(pose))
        self._f.tcp_offset = list(pose)
        return True

    def getTCPOffset(self):
        return list(self._f.tcp_offset)

    def isPoseWithinSafetyLimits(self, pose):
        self._rec("isPoseWithinSafetyLimits", list(pose))
        return self._f.reachable

    def moveL(self, pose, speed, accel):
        self._rec("moveL", list(pose), speed, accel)
        if self._f.fail_moves:
            self._f.protective = True
            return False
        self._f.tcp_pose = list(pose)
        return True

    def stopL(self, a):
        self._rec("stopL", a)

    def stopScript(self):
        self._rec("stopScript")

    def disconnect(self):
        self._rec(f"disconnect_{self._side}")

    def isConnected(self):
        return self._f.connected

    # RTDEReceiveInterface
    def getActualTCPPose(self):
        pose = self._f.tcp_pose
        return list(pose) if isinstance(pose, list) else pose  # tests may plant a corrupt state

    def isProtectiveStopped(self):
        return self._f.protective

    def isEmergencyStopped(self):
        return False

    def getSafetyStatusBits(self):
        return 1 | (PROTECTIVE_STOP_BIT if self._f.protective else 0)


def start_matrix(config=None):
    """Sensor at the work-frame origin (start 1 of the paper)."""
    return (config or RobotConfig()).work_frame


def make_ur5(config=None, T0=None):
    config = config or RobotConfig()
    fake = FakeRTDE(matrix_to_ur_pose(start_matrix(config) if T0 is None else T0))
    robot = UR5(config, control=fake.control, receive=fake.receive)
    return robot, fake


def independent_ur_pose(T):
    axis, angle = ax.mat2axangle(T[:3, :3])
    return np.r_[T[:3, 3] / 1000.0, np.asarray(axis) * angle]


def test_connect_sets_tcp_to_sensor_frame():
    robot, fake = make_ur5()
    assert fake.names()[0] == "setTcp"
    np.testing.assert_allclose(fake.calls[0][1], independent_ur_pose(RobotConfig().tcp_offset), atol=1e-6)
    np.testing.assert_allclose(robot.sensor_pose(), start_matrix(), atol=1e-3)


def test_move_units_and_sequence():
    robot, fake = make_ur5()
    T = start_matrix().copy()
    T[:3, 3] += [5.0, 10.0, -3.0]
    robot.move_to(T)
    assert fake.names()[-2:] == ["isPoseWithinSafetyLimits", "moveL"]
    _, pose, v, a = fake.calls[-1]
    np.testing.assert_allclose(pose[:3], T[:3, 3] / 1000.0, atol=1e-9)
    np.testing.assert_allclose(
        ax.axangle2mat(pose[3:] / np.linalg.norm(pose[3:]), np.linalg.norm(pose[3:])), T[:3, :3], atol=1e-5
    )
    assert v == pytest.approx(0.020) and a == pytest.approx(0.100)
    assert all(isinstance(x, float) for x in pose)
    np.testing.assert_allclose(robot.sensor_pose(), T, atol=1e-3)


def test_speed_and_accel_caps():
    robot, fake = make_ur5(
        robot_config_from_dict({"safety": {"max_linear_speed_mm_s": 50, "max_linear_accel_mm_s2": 200}})
    )
    robot.move_to(start_matrix(), speed_mm_s=500.0, accel_mm_s2=5000.0)
    _, _, v, a = fake.moves()[-1]
    assert v == pytest.approx(0.050) and a == pytest.approx(0.200)
    robot.move_to(start_matrix(), speed_mm_s=10.0)
    assert fake.moves()[-1][2] == pytest.approx(0.010)
    n = len(fake.moves())
    for bad in (
        {"speed_mm_s": 0.0},
        {"speed_mm_s": -5.0},
        {"speed_mm_s": True},
        {"speed_mm_s": np.array([10.0])},
        {"accel_mm_s2": 0.0},
        {"accel_mm_s2": -1.0},
        {"accel_mm_s2": float("nan")},
    ):
        with pytest.raises(SafetyViolation):
            robot.move_to(start_matrix(), **bad)
        assert fake.names()[-1] == "stopL", bad
    assert len(fake.moves()) == n


def test_corrupt_measured_pose_is_a_value_error():
    robot, fake = make_ur5()
    for bad in ([float("nan")] * 6, [0.1] * 5, None, "pose", [[0.0] * 6]):
        fake.tcp_pose = bad
        with pytest.raises(ValueError, match="getActualTCPPose: expected 6 finite numbers"):
            robot.sensor_pose()


def test_tap_along_central_axis():
    robot, fake = make_ur5()
    T0 = robot.sensor_pose()
    seen = []
    T_contact = robot.tap(on_contact=lambda T: seen.append((len(fake.moves()), T)))
    (_, p1, *_), (_, p2, *_) = fake.moves()
    z = T0[:3, 2]
    np.testing.assert_allclose(np.array(p1[:3]) * 1000.0, T0[:3, 3] + 10.0 * z, atol=1e-3)
    np.testing.assert_allclose(np.array(p2[:3]) * 1000.0, T0[:3, 3] + 5.0 * z, atol=1e-3)
    np.testing.assert_allclose(T_contact[:3, 3], T0[:3, 3] + 10.0 * z, atol=1e-3)
    assert seen[0][0] == 1  # on_contact runs between the forward and the back move
    np.testing.assert_allclose(seen[0][1], T_contact)


def test_stop_calls_stopL():
    robot, fake = make_ur5()
    robot.stop()
    assert fake.calls[-1] == ("stopL", pytest.approx(2.0))


def test_protective_stop_during_move():
    robot, fake = make_ur5()
    fake.fail_moves = True
    with pytest.raises(ProtectiveStop, match="protective stop"):
        robot.move_to(start_matrix())
    n = len(fake.moves())
    with pytest.raises(ProtectiveStop):
        robot.move_to(start_matrix())
    assert len(fake.moves()) == n  # refused before moveL


def test_disconnected_refuses_before_moving():
    robot, fake = make_ur5()
    fake.connected = False
    with pytest.raises(RobotDisconnected):
        robot.move_to(start_matrix())
    with pytest.raises(RobotDisconnected):
        robot.sensor_pose()
    assert fake.moves() == []


def test_unreachable_and_malformed_refused():
    robot, fake = make_ur5()
    fake.reachable = False
    with pytest.raises(RobotError, match="unreachable"):
        robot.move_to(start_matrix())
    fake.reachable = True
    bad = start_matrix().copy()
    bad[0, 3] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        robot.move_to(bad)
    skew = start_matrix().copy()
    skew[:3, :3] *= 1.01
    with pytest.raises(ValueError, match="proper rotation"):
        robot.move_to(skew)
    assert fake.moves() == []


def test_close_and_context_manager():
    robot, fake = make_ur5()
    with pytest.raises(KeyError):
        with robot:
            raise KeyError("boom")
    names = fake.names()
    assert names[-4:] == ["stopL", "stopScript", "disconnect_control", "disconnect_receive"]
    robot.close()
    assert fake.names() == names
    with pytest.raises(RobotError, match="closed"):
        robot.move_to(start_matrix())


def test_tcp_not_taken_by_controller():
    fake = FakeRTDE(matrix_to_ur_pose(start_matrix()))
    fake.control.setTcp = lambda pose: True  # accepts but keeps the flange TCP
    with pytest.raises(RobotError, match="controller TCP"):
        UR5(RobotConfig(), control=fake.control, receive=fake.receive)
    assert fake.names()[-3:] == ["stopScript", "disconnect_control", "disconnect_receive"]


def test_safeguard_stop_bit_and_lost_connection_mid_move():
    robot, fake = make_ur5()
    fake.receive.getSafetyStatusBits = lambda: 1 | 1 << 4
    with pytest.raises(ProtectiveStop, match="safeguard stop"):
        robot.move_to(start_matrix())
    assert fake.moves() == []
    robot, fake = make_ur5()

    def drop(*args):
        fake.connected = False
        raise RuntimeError("RTDE connection lost")

    fake.control.moveL = drop
    with pytest.raises(RobotDisconnected, match="moveL raised: RTDE connection lost"):
        robot.move_to(start_matrix())


def test_safety_bits():
    assert safety_stop_reasons(1) == []
    assert safety_stop_reasons(1 | PROTECTIVE_STOP_BIT | 1 << 7) == ["protective stop", "emergency stop"]


def test_module_imports_without_ur_rtde():
    code = (
        "import sys; sys.modules['rtde_control'] = None; sys.modules['rtde_receive'] = None\n"
        "from mjx_push.hardware.ur5 import UR5\n"
        "from mjx_push.hardware.robot import RobotError\n"
        "try:\n    UR5()\nexcept RobotError as e:\n    print('OK', e)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith("OK") and "ur_rtde" in out.stdout
