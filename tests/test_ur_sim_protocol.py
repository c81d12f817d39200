"""ur_sim without ur_rtde: RTDE wire format, kinematics, arm motion, dashboard, control script, raw sockets."""

from __future__ import annotations

import math
import socket
import struct
import time

import numpy as np
import pytest

from mjx_push.hardware.ur_sim import BoxEnvelope, KinematicArm, SimArm, SubprocessServer, UrController, UrSimServer
from mjx_push.hardware.ur_sim import kinematics as kin
from mjx_push.hardware.ur_sim import rtde_protocol as proto
from mjx_push.hardware.ur_sim.control_script import RtdeControlProgram, parse_move_path, register_offsets
from mjx_push.hardware.ur_sim.dashboard import DashboardHandler
from mjx_push.hardware.ur_sim.script_server import ScriptParser

#: Real sockets against a server process with timeouts: run apart from the parallel workers.
pytestmark = pytest.mark.realtime

RAW_HOST = "127.0.0.21"
HOME_POSE = kin.matrix_to_pose(kin.forward_kinematics(kin.UR5_HOME_Q))


def wait_until(predicate, timeout: float = 2.0) -> bool:
    """Poll ``predicate`` every 5 ms until it holds or ``timeout`` s pass; its last value."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.005)
    return predicate()


# ----- wire format -------------------------------------------------------------
def test_pack_message_header_is_big_endian_size_including_header():
    assert proto.pack_message(ord("V"), b"\x00\x02") == b"\x00\x05V\x00\x02"
    assert proto.pack_message(ord("S")) == b"\x00\x03S"


def test_unpack_header_refuses_sizes_below_the_header():
    assert proto.unpack_header(b"\x00\x05V") == (5, ord("V"))
    with pytest.raises(proto.ProtocolError):
        proto.unpack_header(b"\x00\x02V")
    with pytest.raises(proto.ProtocolError):
        proto.unpack_header(b"\x00")


def test_split_messages_keeps_incomplete_tail():
    buffer = bytearray(b"\x00\x04V\x01" + b"\x00\x03S" + b"\x00\x0bU\x01")
    assert proto.split_messages(buffer) == [(ord("V"), b"\x01"), (ord("S"), b"")]
    assert bytes(buffer) == b"\x00\x0bU\x01"


def test_recipe_pack_matches_hand_written_bytes():
    recipe = proto.Recipe(
        1, ("timestamp", "runtime_state", "robot_mode", "actual_q"), ("DOUBLE", "UINT32", "INT32", "VECTOR6D")
    )
    payload = recipe.pack([1.5, 2, -1, [0.0, 1.0, 2.0, 3.0, 4.0, 5.0]])
    expected = (
        b"\x01"
        + b"\x3f\xf8\x00\x00\x00\x00\x00\x00"  # 1.5 as big-endian double
        + b"\x00\x00\x00\x02"
        + b"\xff\xff\xff\xff"
        + b"".join(struct.pack(">d", float(v)) for v in range(6))
    )
    assert payload == expected
    assert recipe.payload_size == len(expected)
    assert recipe.unpack(expected) == [1.5, 2, -1, [0.0, 1.0, 2.0, 3.0, 4.0, 5.0]]


def test_recipe_all_types_round_trip():
    types = (
        "BOOL",
        "UINT8",
        "UINT32",
        "UINT64",
        "INT32",
        "DOUBLE",
        "VECTOR3D",
        "VECTOR6D",
        "VECTOR6INT32",
        "VECTOR6UINT32",
    )
    values = [
        True,
        255,
        4294967295,
        2**64 - 1,
        -(2**31),
        -0.25,
        [1.0, 2.0, 3.0],
        [0.5] * 6,
        [-1, 2, -3, 4, -5, 6],
        [1, 2, 3, 4, 5, 6],
    ]
    recipe = proto.Recipe(7, tuple(f"f{i}" for i in range(len(types))), types)
    payload = recipe.pack(values)
    assert payload[0] == 7
    assert len(payload) == 1 + 1 + 1 + 4 + 8 + 4 + 8 + 24 + 48 + 24 + 24
    assert recipe.unpack(payload) == values


def test_recipe_unpack_refuses_wrong_size_and_id():
    recipe = proto.Recipe(2, ("input_int_register_0",), ("INT32",))
    with pytest.raises(proto.ProtocolError):
        recipe.unpack(b"\x02\x00\x00")
    with pytest.raises(proto.ProtocolError):
        recipe.unpack(b"\x03\x00\x00\x00\x01")
    assert recipe.unpack(b"\x02\x00\x00\x00\x01") == [1]


def test_unknown_type_is_a_protocol_error():
    with pytest.raises(proto.ProtocolError):
        proto.struct_for_types(["FLOAT128"])


def test_output_setup_decoding_drops_trailing_comma():
    payload = b"\x40\x7f\x40\x00\x00\x00\x00\x00" + b"timestamp,actual_q,"
    assert proto.decode_output_setup(payload) == (500.0, ["timestamp", "actual_q"])
    assert proto.decode_input_setup(b"input_int_register_0,input_double_register_0,") == [
        "input_int_register_0",
        "input_double_register_0",
    ]


def test_replies_and_text_messages_bytes():
    assert (
        proto.encode_controller_version(5, 11, 1, 108318)
        == b"\x00\x00\x00\x05\x00\x00\x00\x0b\x00\x00\x00\x01\x00\x01\xa7\x1e"
    )
    assert proto.encode_setup_reply(1, ["DOUBLE", "VECTOR6D"]) == b"\x01DOUBLE,VECTOR6D"
    assert proto.encode_text_message("hi", "me", proto.WARNING_MESSAGE) == b"\x02hi\x02me\x02"
    assert proto.decode_text_message(b"\x02hi\x02me\x02") == ("hi", "me", 2)
    with pytest.raises(proto.ProtocolError):
        proto.decode_text_message(b"\x05hi")
    assert proto.decode_protocol_request(b"\x00\x02") == 2


def test_field_tables_use_the_guide_types():
    assert proto.OUTPUT_FIELDS["actual_TCP_pose"] == "VECTOR6D"
    assert proto.OUTPUT_FIELDS["runtime_state"] == "UINT32"
    assert proto.OUTPUT_FIELDS["robot_mode"] == "INT32"
    assert proto.OUTPUT_FIELDS["joint_mode"] == "VECTOR6INT32"
    assert proto.OUTPUT_FIELDS["actual_digital_input_bits"] == "UINT64"
    assert proto.OUTPUT_FIELDS["output_int_register_47"] == "INT32"
    assert proto.OUTPUT_FIELDS["payload_cog"] == "VECTOR3D"
    assert proto.INPUT_FIELDS["input_double_register_23"] == "DOUBLE"
    assert proto.INPUT_FIELDS["external_force_torque"] == "VECTOR6D"
    assert "actual_TCP_pose" not in proto.INPUT_FIELDS


# ----- kinematics and arm --------------------------------------------------------
def test_ik_round_trips_and_picks_nearest_branch():
    rng = np.random.default_rng(3)
    for _ in range(50):
        q = rng.uniform(-3.0, 3.0, 6)
        target = kin.forward_kinematics(q)
        q_found, ok = kin.inverse_kinematics(target, q + 0.01)
        assert ok
        np.testing.assert_allclose(q_found, q, atol=1e-7)


def test_rotvec_conversions_near_pi_are_accurate():
    for angle in (1e-10, 0.5, math.pi - 1e-4, math.pi - 1e-9):
        r = np.array([0.3, -0.5, 0.81]) / np.linalg.norm([0.3, -0.5, 0.81]) * angle
        np.testing.assert_allclose(kin.matrix_to_rotvec(kin.rotvec_to_matrix(r)), r, atol=1e-9)


def test_move_linear_follows_trapezoid_and_lands_exactly():
    arm = KinematicArm()
    target = list(arm.tcp_pose())
    target[0] += 0.2
    arm.move_linear(target, 0.25, 1.0)
    dt, t, peak = 0.002, 0.0, 0.0
    while arm.is_moving() and t < 5.0:
        arm.update(dt)
        t += dt
        peak = max(peak, abs(arm.tcp_speed()[0]))
    # 0.2 m at 0.25 m/s with 1 m/s^2: 0.25 s ramps each way + 0.55 s cruise = 1.05 s.
    assert t == pytest.approx(1.05, abs=2 * dt)
    assert peak == pytest.approx(0.25, abs=1e-6)
    assert arm.tcp_pose() == target
    np.testing.assert_allclose(arm.forward_kinematics(arm.q()), target, atol=1e-9)


def test_stop_decelerates_at_the_given_rate():
    arm = KinematicArm()
    start = arm.tcp_pose()
    target = list(start)
    target[1] += 0.3
    arm.move_linear(target, 0.2, 2.0)
    for _ in range(200):
        arm.update(0.002)
    y_at_stop, v = arm.tcp_pose()[1], arm.tcp_speed()[1]
    arm.stop(1.0)
    t = 0.0
    while arm.is_moving() and t < 2.0:
        arm.update(0.002)
        t += 0.002
    assert v == pytest.approx(0.2, abs=1e-6)
    assert t == pytest.approx(0.2, abs=0.005)
    assert arm.tcp_pose()[1] - y_at_stop == pytest.approx(v * v / 2.0, abs=1e-3)
    assert arm.tcp_pose()[1] < target[1] - 0.05


def test_envelope_and_hooks_raise_protective_stop_at_last_safe_pose():
    moved, checks = [], []

    def tip_overload(pose):
        checks.append(pose)
        return "tip overloaded" if pose[0] > HOME_POSE[0] + 0.05 else None

    arm = KinematicArm(
        envelope=BoxEnvelope((-1, -1, 0.0), (1, 1, HOME_POSE[2] + 0.02)),
        safety_check=tip_overload,
        on_tcp_moved=moved.append,
    )
    up = list(arm.tcp_pose())
    up[2] += 0.1
    arm.move_linear(up, 0.25, 1.2)
    for _ in range(500):
        arm.update(0.002)
    assert arm.protective_stop and "outside workspace" in arm.protective_stop_reason
    assert HOME_POSE[2] < arm.tcp_pose()[2] <= HOME_POSE[2] + 0.02
    assert not arm.is_moving() and moved and moved[-1] == arm.tcp_pose()
    arm.move_linear(HOME_POSE, 0.25, 1.2)
    assert not arm.is_moving(), "commands are ignored while protective-stopped"
    arm.clear_protective_stop()
    side = list(arm.tcp_pose())
    side[0] += 0.1
    arm.move_linear(side, 0.25, 1.2)
    for _ in range(500):
        arm.update(0.002)
    assert arm.protective_stop_reason == "tip overloaded" and checks


def test_set_tcp_moves_reported_pose_not_flange():
    arm = KinematicArm()
    assert isinstance(arm, SimArm)
    flange = arm.flange_pose()
    arm.set_tcp([0, 0, 0.1, 0, 0, 0])
    np.testing.assert_allclose(kin.pose_to_matrix(arm.flange_pose()), kin.pose_to_matrix(flange), atol=1e-12)
    # The home tool z axis points down, so the TCP sits 0.1 m below the flange.
    assert arm.tcp_pose()[2] == pytest.approx(flange[2] - 0.1, abs=1e-12)
    assert arm.tcp_offset() == [0, 0, 0.1, 0, 0, 0]


def test_envelope_parse():
    box = BoxEnvelope.parse("-0.5,-0.5,0,0.5,0.5,0.6")
    assert box([0, 0, 0.3, 0, 0, 0]) is None
    assert "z" in box([0, 0, 0.7, 0, 0, 0])
    with pytest.raises(ValueError):
        BoxEnvelope.parse("1,2,3")


# ----- dashboard ---------------------------------------------------------------
def test_dashboard_replies():
    ctrl = UrController(unlock_delay_s=0.0)
    dash = DashboardHandler(ctrl)
    assert dash.reply("PolyscopeVersion") == "URSoftware 5.11.1.108318 (Nov 01 2021)"
    assert dash.reply("get serial number").isdigit()
    assert dash.reply("is in remote control") == "true"
    assert dash.reply("robotmode") == "Robotmode: RUNNING"
    assert dash.reply("safetystatus") == "Safetystatus: NORMAL"
    assert dash.reply("stop") == "Stopped"
    assert dash.reply("play") == "Failed to execute: play"
    assert dash.reply("power off") == "Powering off" and dash.reply("robotmode") == "Robotmode: POWER_OFF"
    assert dash.reply("power on") == "Powering on" and dash.reply("robotmode") == "Robotmode: IDLE"
    assert dash.reply("brake release") == "Brake releasing" and dash.reply("robotmode") == "Robotmode: RUNNING"
    ctrl.trigger_protective_stop("test")
    assert dash.reply("safetystatus") == "Safetystatus: PROTECTIVE_STOP"
    assert dash.reply("close safety popup") == "closing safety popup"
    assert dash.reply("unlock protective stop") == "Protective stop releasing"
    assert dash.reply("safetystatus") == "Safetystatus: NORMAL"
    assert dash.reply("quit") == "Disconnected"
    assert dash.reply("fly") == "could not understand: 'fly'"


def test_unlock_waits_the_configured_delay():
    ctrl = UrController(unlock_delay_s=5.0)
    ctrl.trigger_protective_stop("test")
    assert DashboardHandler(ctrl).reply("unlock protective stop").startswith("Cannot unlock protective stop")


# ----- control script emulation (registers, no sockets) -------------------------
def _run_until(ctrl: UrController, predicate, max_steps: int = 5000) -> None:
    for _ in range(max_steps):
        ctrl.step(ctrl.period)
        if predicate():
            return
    raise AssertionError("condition not reached")


@pytest.mark.parametrize("offset", [0, 24])
def test_control_script_handshake_movel_and_stop_script(offset):
    ctrl = UrController()
    text = (
        "    global reg_offset_float = # float register offset\n"
        f"{offset}    global reg_offset_int = # int register offset\n"
        f"{offset}    def rtde_cmd():\n    end\n    def process_cmd(cmd):\n    end\n"
    )
    assert register_offsets(text) == (offset, offset)
    ctrl.play_program(RtdeControlProgram(text))
    _run_until(ctrl, lambda: ctrl.output_int[offset] == 1)
    target = list(ctrl.arm.tcp_pose())
    target[0] += 0.05
    ctrl.input_double[offset : offset + 8] = target + [0.25, 1.2]
    ctrl.input_int[offset + 1] = 0
    ctrl.input_int[offset] = 3
    _run_until(ctrl, lambda: ctrl.output_int[offset] == 2)
    assert ctrl.arm.tcp_pose() == target
    ctrl.input_int[offset] = 0
    _run_until(ctrl, lambda: ctrl.output_int[offset] == 1)
    ctrl.input_int[offset] = 40  # get_tcp_offset
    _run_until(ctrl, lambda: ctrl.output_int[offset] == 2)
    assert ctrl.output_double[offset : offset + 6] == [0.0] * 6
    ctrl.input_int[offset] = 0
    _run_until(ctrl, lambda: ctrl.output_int[offset] == 1)
    ctrl.input_int[offset] = 255
    _run_until(ctrl, lambda: ctrl.runtime_state == 1)
    assert ctrl.program is None


def test_script_parser_starts_programs_and_runs_custom_functions():
    ctrl = UrController()
    parser = ScriptParser(ctrl)
    parser.feed(b"def rtde_control():\n    def rtde_cmd():\n    end\n    def process_cmd(cmd):\n    end\nend\n")
    assert isinstance(ctrl.program, RtdeControlProgram) and ctrl.runtime_state == 2
    parser.feed(b"def custom():\n\twrite_output_integer_register(0 +0, 1)\n\tsleep(0.01)\n")
    parser.feed(b"\twrite_output_float_register(3, 2.5)\n\twrite_output_integer_register(0 +0, 2)\nend\n")
    assert ctrl.program.name == "custom"
    _run_until(ctrl, lambda: ctrl.runtime_state == 1)
    assert ctrl.output_int[0] == 2 and ctrl.output_double[3] == 2.5
    parser.feed(b"sec side():\n  write_output_integer_register(5, 9)\nend\n")
    assert ctrl.output_int[5] == 9 and ctrl.runtime_state == 1


def test_move_path_injection_is_parsed():
    text = (
        '    def exec_move_path():\n        textmsg("x")\n        # inject move path\n'
        "\tsignal_async_progress(0)\n\tmovel(p[0.1,0.2,0.3,0,3.14,0],a=1.2,v=0.25,r=0)\n"
        "\tmovej([0,-1.57,1.57,-1.57,-1.57,0],a=1.4,v=1.05,r=0)\n    end\n"
    )
    moves = parse_move_path(text)
    assert [(m.kind, m.is_pose, m.accel, m.speed) for m in moves] == [
        ("movel", True, 1.2, 0.25),
        ("movej", False, 1.4, 1.05),
    ]
    assert moves[0].target == [0.1, 0.2, 0.3, 0, 3.14, 0]


# ----- raw RTDE sockets against an in-process server ------------------------------
class RawRtde:
    """Minimal RTDE client for protocol tests; every read is bounded by a timeout."""

    def __init__(self, host: str):
        self.sock = socket.create_connection((host, 30004), timeout=2.0)
        self.buffer = bytearray()

    def send(self, msg_type: int, payload: bytes = b"") -> None:
        self.sock.sendall(proto.pack_message(msg_type, payload))

    def recv(self, want: int | None = None, timeout: float = 2.0) -> tuple[int, bytes]:
        """Next message (the next of type ``want`` if given)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            message = self._pop()
            while message is not None:
                if want is None or message[0] == want:
                    return message
                message = self._pop()
            data = self.sock.recv(65536)
            if not data:
                raise ConnectionError("server closed the connection")
            self.buffer += data
        raise TimeoutError("no reply")

    def latest(self, want: int) -> bytes:
        """Payload of the newest message of type ``want`` received so far (waits for one if none is buffered)."""
        self.sock.setblocking(False)
        try:
            while data := self.sock.recv(65536):
                self.buffer += data
        except BlockingIOError:
            pass
        finally:
            self.sock.settimeout(2.0)
        newest = None
        while (message := self._pop()) is not None:
            if message[0] == want:
                newest = message[1]
        return newest if newest is not None else self.recv(want)[1]

    def _pop(self) -> tuple[int, bytes] | None:
        if len(self.buffer) < 3:
            return None
        size, msg_type = struct.unpack_from(">HB", self.buffer)
        if len(self.buffer) < size:
            return None
        payload = bytes(self.buffer[3:size])
        del self.buffer[:size]
        return msg_type, payload

    def setup_outputs(self, names: list[str], frequency: float = 100.0) -> bytes:
        self.send(proto.CONTROL_PACKAGE_SETUP_OUTPUTS, struct.pack(">d", frequency) + ",".join(names).encode())
        return self.recv(proto.CONTROL_PACKAGE_SETUP_OUTPUTS)[1]

    def setup_inputs(self, names: list[str]) -> bytes:
        self.send(proto.CONTROL_PACKAGE_SETUP_INPUTS, ",".join(names).encode())
        return self.recv(proto.CONTROL_PACKAGE_SETUP_INPUTS)[1]

    def start(self) -> bytes:
        self.send(proto.CONTROL_PACKAGE_START)
        return self.recv(proto.CONTROL_PACKAGE_START)[1]

    def count_packages(self, seconds: float) -> int:
        n, deadline = 0, time.monotonic() + seconds
        self.sock.settimeout(0.2)
        while time.monotonic() < deadline:
            try:
                data = self.sock.recv(65536)
            except TimeoutError:
                continue
            if not data:
                break
            self.buffer += data
            while len(self.buffer) >= 3:
                size, msg_type = struct.unpack_from(">HB", self.buffer)
                if len(self.buffer) < size:
                    break
                n += msg_type == proto.DATA_PACKAGE
                del self.buffer[:size]
        self.sock.settimeout(2.0)
        return n

    def close(self) -> None:
        self.sock.close()


@pytest.fixture(scope="module")
def raw_server():
    with UrSimServer(RAW_HOST, frequency=250.0, unlock_delay_s=0.0) as server:
        yield server


def test_rtde_handshake_and_streaming(raw_server):
    client = RawRtde(RAW_HOST)
    try:
        client.send(proto.REQUEST_PROTOCOL_VERSION, b"\x00\x01")
        assert client.recv() == (proto.REQUEST_PROTOCOL_VERSION, b"\x00")
        client.send(proto.REQUEST_PROTOCOL_VERSION, b"\x00\x02")
        assert client.recv() == (proto.REQUEST_PROTOCOL_VERSION, b"\x01")
        client.send(proto.GET_URCONTROL_VERSION)
        assert struct.unpack(">IIII", client.recv()[1]) == (5, 11, 1, 108318)
        assert client.setup_outputs(["timestamp", "no_such_field"]) == b"\x00DOUBLE,NOT_FOUND"
        assert (
            client.setup_outputs(["timestamp", "actual_TCP_pose", "runtime_state"], 100.0)
            == b"\x01DOUBLE,VECTOR6D,UINT32"
        )
        assert client.start() == b"\x01"
        _, payload = client.recv(proto.DATA_PACKAGE)
        recipe = proto.Recipe(1, ("t", "p", "r"), ("DOUBLE", "VECTOR6D", "UINT32"))
        timestamp, pose, runtime_state = recipe.unpack(payload)
        assert timestamp > 0 and runtime_state == 1
        np.testing.assert_allclose(pose, HOME_POSE, atol=1e-9)
        assert 5 <= client.count_packages(0.2) <= 40  # 100 Hz for 0.2 s, with slack for a loaded machine
        client.send(proto.CONTROL_PACKAGE_PAUSE)
        assert client.recv(proto.CONTROL_PACKAGE_PAUSE)[1] == b"\x01"
    finally:
        client.close()


def test_input_recipes_in_use_and_freed_on_drop(raw_server):
    first, second = RawRtde(RAW_HOST), RawRtde(RAW_HOST)
    try:
        assert first.setup_inputs(["input_int_register_0", "input_double_register_0"]) == b"\x01INT32,DOUBLE"
        assert first.setup_inputs(["input_int_register_0"]) == b"\x02INT32"
        assert second.setup_inputs(["input_int_register_0", "input_int_register_1"]) == b"\x00IN_USE,INT32"
        assert second.setup_inputs(["bogus"]) == b"\x00NOT_FOUND"
        assert first.start() == b"\x01"
        first.send(proto.DATA_PACKAGE, b"\x01" + struct.pack(">id", 7, 0.5))
        first.send(proto.DATA_PACKAGE, b"\x02" + struct.pack(">i", 9))
        ctrl = raw_server.controller
        deadline = time.monotonic() + 2.0
        while ctrl.input_int[0] != 9 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert ctrl.input_int[0] == 9 and ctrl.input_double[0] == 0.5
        first.close()
        deadline = time.monotonic() + 2.0
        reply = second.setup_inputs(["input_int_register_0"])
        while reply[0] == 0 and time.monotonic() < deadline:
            time.sleep(0.05)
            reply = second.setup_inputs(["input_int_register_0"])
        assert reply == b"\x01INT32"
    finally:
        first.close()
        second.close()


def test_malformed_packets_are_refused_without_hurting_others(raw_server):
    watcher = RawRtde(RAW_HOST)
    try:
        watcher.setup_outputs(["timestamp"], 50.0)
        assert watcher.start() == b"\x01"
        for bad in (
            proto.pack_message(ord("Z"), b"junk"),  # unknown message type
            proto.pack_message(proto.DATA_PACKAGE, b""),  # no recipe id
            proto.pack_message(proto.DATA_PACKAGE, b"\x05\x00"),  # unknown recipe
            proto.pack_message(proto.REQUEST_PROTOCOL_VERSION, b"\x02"),  # truncated uint16
            proto.pack_message(proto.CONTROL_PACKAGE_SETUP_OUTPUTS, b"\x00\x01"),  # no frequency
            proto.pack_message(proto.TEXT_MESSAGE, b"\x09ab"),  # truncated text
        ):
            client = RawRtde(RAW_HOST)
            try:
                client.sock.sendall(bad)
                msg_type, payload = client.recv()
                assert msg_type == proto.TEXT_MESSAGE
                assert proto.decode_text_message(payload)[2] == proto.ERROR_MESSAGE
                client.send(proto.REQUEST_PROTOCOL_VERSION, b"\x00\x02")  # still served afterwards
                assert client.recv(proto.REQUEST_PROTOCOL_VERSION)[1] == b"\x01"
            finally:
                client.close()
        wrong_size = RawRtde(RAW_HOST)
        try:
            assert wrong_size.setup_inputs(["input_int_register_5"]) == b"\x01INT32"
            assert wrong_size.start() == b"\x01"
            wrong_size.send(proto.DATA_PACKAGE, b"\x01\x00\x00")  # truncated INT32
            msg_type, payload = wrong_size.recv(proto.TEXT_MESSAGE)
            assert "expected 5" in proto.decode_text_message(payload)[0]
        finally:
            wrong_size.close()
        impossible = RawRtde(RAW_HOST)
        try:
            impossible.sock.sendall(b"\x00\x01V")  # size below the header: stream cannot resync
            with pytest.raises(ConnectionError):
                while True:
                    impossible.recv(proto.DATA_PACKAGE)
        finally:
            impossible.close()
        truncated = RawRtde(RAW_HOST)
        truncated.sock.sendall(b"\x01\x00U\x01\x02")  # promises 256 bytes, then hangs up
        truncated.close()
        assert watcher.count_packages(0.2) >= 5
        assert len(raw_server.rtde.clients) >= 1
    finally:
        watcher.close()


def test_two_raw_clients_stream_independently(raw_server):
    a, b = RawRtde(RAW_HOST), RawRtde(RAW_HOST)
    try:
        assert a.setup_outputs(["timestamp"], 50.0)[0] == 1
        assert b.setup_outputs(["actual_q", "output_int_register_0"], 250.0)[0] == 1
        assert a.start() == b"\x01" and b.start() == b"\x01"
        n_b = b.count_packages(0.2)
        n_a = a.count_packages(0.2)  # includes what queued up while b was counted
        assert 15 <= n_b <= 80 and 5 <= n_a <= 40
        a.close()
        assert b.count_packages(0.2) >= 15
    finally:
        a.close()
        b.close()


def test_command_line_server_in_a_child_process():
    host = "127.0.0.22"
    with SubprocessServer(host, ["--frequency", "125", "--envelope=-0.5,-0.5,0,0.5,0.5,0.8"]):
        with socket.create_connection((host, 29999), timeout=2.0) as dash:
            dash.settimeout(2.0)
            assert dash.recv(256) == b"Connected: Universal Robots Dashboard Server\n"
            dash.sendall(b"PolyscopeVersion\n")
            assert dash.recv(256) == b"URSoftware 5.11.1.108318 (Nov 01 2021)\n"
        client = RawRtde(host)
        try:
            client.send(proto.REQUEST_PROTOCOL_VERSION, b"\x00\x02")
            assert client.recv()[1] == b"\x01"
            assert client.setup_outputs(["timestamp"], 500.0) == b"\x01DOUBLE"
            assert client.start() == b"\x01"
            assert 5 <= client.count_packages(0.2) <= 40  # capped at the 125 Hz control rate
        finally:
            client.close()
