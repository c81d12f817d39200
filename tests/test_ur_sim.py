"""The real, unmodified ur_rtde client (1.6.5) against the simulated UR5 over loopback.

The simulator runs in a child process: ur_rtde's constructors hold the GIL
while they wait on the network, so an in-process server would deadlock.
"""

from __future__ import annotations

import math
import socket
import time

import numpy as np
import pytest

#: The real ur_rtde client has fixed network timeouts: these tests need the CPU to themselves.
pytestmark = pytest.mark.realtime

rtde_control = pytest.importorskip("rtde_control")
rtde_receive = pytest.importorskip("rtde_receive")
rtde_io = pytest.importorskip("rtde_io")
dashboard_client = pytest.importorskip("dashboard_client")

from test_ur_sim_protocol import wait_until  # noqa: E402

from mjx_push.hardware.ur_sim import SubprocessServer  # noqa: E402
from mjx_push.hardware.ur_sim import kinematics as kin  # noqa: E402

HOST = "127.0.0.11"
HOME_Q = list(kin.UR5_HOME_Q)
HOME_POSE = kin.matrix_to_pose(kin.forward_kinematics(HOME_Q)).tolist()
Z_MAX = HOME_POSE[2] + 0.1
ENVELOPE = f"--envelope=-0.9,-0.9,-0.05,0.9,0.9,{Z_MAX}"


def max_error(a, b) -> float:
    return max(abs(x - y) for x, y in zip(a, b, strict=True))


def position_error(a, b) -> float:
    return math.dist(a[:3], b[:3])


@pytest.fixture(scope="module")
def sim():
    with SubprocessServer(HOST, ["--unlock-delay", "0", ENVELOPE]) as server:
        yield server


@pytest.fixture(scope="module")
def receive(sim):
    r = rtde_receive.RTDEReceiveInterface(HOST)
    yield r
    r.disconnect()


@pytest.fixture(scope="module")
def control(sim, receive):
    c = rtde_control.RTDEControlInterface(HOST)
    yield c
    c.disconnect()


@pytest.fixture(scope="module")
def dashboard(sim):
    d = dashboard_client.DashboardClient(HOST)
    d.connect()
    yield d
    d.disconnect()


@pytest.fixture
def at_home(control, receive, dashboard):
    """Each test starts unlocked, with the control script running and the arm at home."""
    if receive.isProtectiveStopped():
        dashboard.unlockProtectiveStop()
    if not control.isProgramRunning():
        assert control.reuploadScript()
        assert wait_until(control.isProgramRunning)
    assert control.moveJ(HOME_Q, 3.0, 20.0)
    assert wait_until(lambda: position_error(receive.getActualTCPPose(), HOME_POSE) < 1e-9)


def test_connect_reports_a_running_e_series_robot(control, receive):
    assert control.isConnected() and receive.isConnected()
    assert control.isProgramRunning()
    assert wait_until(lambda: receive.getRuntimeState() == 2)  # PLAYING, once the stream catches up
    assert receive.getRobotMode() == 7  # RUNNING
    assert receive.getSafetyMode() == 1  # NORMAL
    assert receive.getRobotStatus() & 0b11 == 0b11  # powered on, program running
    assert receive.getSafetyStatusBits() == 1
    assert receive.getSpeedScaling() == 1.0
    np.testing.assert_allclose(receive.getActualQ(), HOME_Q, atol=1e-9)


def test_disconnect_and_reconnect_control_interface(control, at_home):
    control.disconnect()
    assert not control.isConnected()
    assert control.reconnect()
    assert control.isConnected() and control.isProgramRunning()


def test_second_control_interface_is_refused_while_registers_are_in_use(control):
    with pytest.raises(RuntimeError, match="in use"):
        rtde_control.RTDEControlInterface(HOST)
    assert control.isProgramRunning()


def test_movel_reaches_target(control, receive, at_home):
    target = list(HOME_POSE)
    target[0] += 0.05
    target[2] += 0.03
    started = time.monotonic()
    assert control.moveL(target, 0.25, 1.2)
    elapsed = time.monotonic() - started
    assert wait_until(lambda: max_error(receive.getActualTCPPose(), target) < 1e-4)
    assert max_error(receive.getActualTCPPose(), target) < 1e-4
    # 58 mm at 0.25 m/s and 1.2 m/s^2 is a 0.44 s triangular profile.
    assert 0.35 < elapsed < 1.5
    assert wait_until(lambda: max(abs(v) for v in receive.getActualTCPSpeed()) == 0.0)
    assert max_error(control.getForwardKinematics(), target) < 1e-6


def test_async_movel_then_stopl_stops_short_and_stays(control, receive, at_home):
    target = list(HOME_POSE)
    target[0] += 0.2
    assert control.moveL(target, 0.25, 1.2, True)
    assert wait_until(lambda: receive.getActualTCPPose()[0] > HOME_POSE[0] + 0.03)
    assert control.getAsyncOperationProgress() >= 0  # running
    control.stopL(2.0)
    # The receive stream may trail the control stream by a cycle or two.
    assert wait_until(lambda: max(abs(v) for v in receive.getActualTCPSpeed()) == 0.0)
    stopped = receive.getActualTCPPose()
    time.sleep(0.15)
    assert receive.getActualTCPPose() == stopped
    assert stopped[0] < target[0] - 0.05
    assert control.getAsyncOperationProgress() < 0  # finished


def test_envelope_protective_stop_fails_commands_until_unlocked(control, receive, dashboard, at_home):
    above = list(HOME_POSE)
    above[2] += 0.2
    assert not control.moveL(above, 0.25, 1.2)
    assert wait_until(receive.isProtectiveStopped)
    assert receive.getSafetyStatusBits() & (1 << 2)
    assert receive.getSafetyMode() == 3  # PROTECTIVE_STOP
    assert receive.getActualTCPPose()[2] <= Z_MAX
    assert dashboard.safetystatus() == "Safetystatus: PROTECTIVE_STOP"
    assert not control.moveL(HOME_POSE, 0.25, 1.2)
    dashboard.unlockProtectiveStop()
    assert dashboard.safetystatus() == "Safetystatus: NORMAL"
    assert wait_until(lambda: not receive.isProtectiveStopped())
    assert control.reuploadScript()
    assert wait_until(control.isProgramRunning)
    assert control.moveL(HOME_POSE, 0.25, 1.2)


def test_speedl_then_speed_stop(control, receive, at_home):
    assert control.speedL([0.05, 0, 0, 0, 0, 0], 0.5, 0.0)
    assert wait_until(lambda: abs(receive.getActualTCPSpeed()[0] - 0.05) < 1e-6)
    control.speedStop(1.0)
    assert wait_until(lambda: receive.getActualTCPSpeed()[0] == 0.0)
    moved = receive.getActualTCPPose()[0] - HOME_POSE[0]
    assert 0.002 < moved < 0.1
    assert max_error(receive.getActualTCPPose()[1:], HOME_POSE[1:]) < 1e-9


def test_set_tcp_and_get_tcp_offset(control, receive, at_home):
    try:
        assert control.setTcp([0, 0, 0.1, 0, 0, 0])
        assert control.getTCPOffset() == [0, 0, 0.1, 0, 0, 0]
        # The home tool axis points down, so the TCP is reported 0.1 m lower.
        assert wait_until(lambda: abs(receive.getActualTCPPose()[2] - (HOME_POSE[2] - 0.1)) < 1e-9)
    finally:
        assert control.setTcp([0, 0, 0, 0, 0, 0])
    assert control.getTCPOffset() == [0] * 6


def test_move_path_and_movej(control, receive, at_home):
    first = list(HOME_POSE)
    first[0] += 0.03
    second = list(first)
    second[1] += 0.03
    assert control.moveL([first + [0.25, 1.2, 0.0], second + [0.25, 1.2, 0.0]])
    # ur_rtde writes path waypoints into the script with 6 significant digits.
    assert wait_until(lambda: max_error(receive.getActualTCPPose(), second) < 1e-5)
    q = list(HOME_Q)
    q[0] += 0.2
    assert control.moveJ(q, 1.0, 4.0)
    assert wait_until(lambda: max_error(receive.getActualQ(), q) < 1e-9)


def test_stop_script_then_commands_fail_until_reupload(control, receive, at_home):
    control.stopScript()
    assert not control.isProgramRunning()
    assert wait_until(lambda: receive.getRuntimeState() == 1)  # STOPPED
    assert not control.moveL(HOME_POSE, 0.25, 1.2)
    assert control.reuploadScript()
    assert wait_until(control.isProgramRunning)


def test_a_runtime_error_ends_the_program_and_a_reupload_moves_again(control, receive, dashboard, at_home):
    with socket.create_connection((HOST, 30002), timeout=2.0) as sock:  # what sendCustomScript would upload
        sock.sendall(b"def bad():\n  write_output_integer_register(0, 1e309)\nend\n")
    assert wait_until(lambda: receive.getRuntimeState() == 1)  # STOPPED
    assert not receive.getRobotStatus() & 0b10 and not control.isProgramRunning()
    assert dashboard.programState() == "STOPPED bad"
    dashboard.send("get last runtime error\n")
    assert dashboard.receive().startswith("Runtime error in bad: write_output_integer_register: value inf")
    assert not control.moveL(HOME_POSE, 0.25, 1.2)
    assert control.reuploadScript()
    assert wait_until(control.isProgramRunning)
    target = list(HOME_POSE)
    target[1] += 0.02
    assert control.moveL(target, 0.25, 1.2)
    assert wait_until(lambda: max_error(receive.getActualTCPPose(), target) < 1e-9)


def test_watchdog_stops_program_without_kicks(control, at_home):
    assert control.setWatchdog(5.0)  # expires 0.2 s after the last kick
    for _ in range(10):
        assert control.kickWatchdog()
        time.sleep(0.02)
    assert control.isProgramRunning()
    assert wait_until(lambda: not control.isProgramRunning(), timeout=2.0)


def test_two_receivers_stream_and_survive_a_dropped_one(sim, control, at_home):
    a = rtde_receive.RTDEReceiveInterface(HOST)
    b = rtde_receive.RTDEReceiveInterface(HOST, 125.0)
    try:
        ta, tb = a.getTimestamp(), b.getTimestamp()
        assert wait_until(lambda: a.getTimestamp() > ta + 0.05 and b.getTimestamp() > tb + 0.05)
        a.disconnect()
        tb = b.getTimestamp()
        assert wait_until(lambda: b.getTimestamp() > tb + 0.05)
        assert b.isConnected() and control.isProgramRunning()
    finally:
        b.disconnect()


def test_io_interface_sets_outputs_without_starting_sync(receive, control):
    io = rtde_io.RTDEIOInterface(HOST)
    try:
        assert io.setStandardDigitalOut(2, True)
        assert io.setSpeedSlider(0.5)
        assert wait_until(
            lambda: receive.getActualDigitalOutputBits() & 0b100 and receive.getTargetSpeedFraction() == 0.5
        )
        assert io.setStandardDigitalOut(2, False)
        assert io.setSpeedSlider(1.0)
        assert wait_until(lambda: receive.getActualDigitalOutputBits() == 0 and receive.getTargetSpeedFraction() == 1.0)
    finally:
        io.disconnect()
    assert control.isProgramRunning()


def test_dashboard_client_replies(dashboard):
    assert dashboard.polyscopeVersion() == "5.11.1.108318"
    assert dashboard.isInRemoteControl()
    assert dashboard.getSerialNumber().isdigit()
    assert dashboard.robotmode() == "Robotmode: RUNNING"
    assert dashboard.getRobotModel() == "UR5"
    dashboard.closeSafetyPopup()
