"""ur_sim under malformed input: each bad script, register write or burst ends cleanly and the simulator keeps serving.

Every input here once killed the controller thread, grew memory without bound
or stalled connects (see the module docstrings of ``controller``,
``script_server`` and ``netutil``). Loopback only; every loop is bounded.
"""

from __future__ import annotations

import os
import resource
import selectors
import socket
import struct
import time
import tracemalloc

import pytest
from test_ur_sim_protocol import RawRtde, wait_until

from mjx_push.hardware.ur_sim import KinematicArm, UrController, UrSimServer
from mjx_push.hardware.ur_sim import rtde_protocol as proto
from mjx_push.hardware.ur_sim.control_script import RtdeControlProgram
from mjx_push.hardware.ur_sim.netutil import POLL_S
from mjx_push.hardware.ur_sim.script_server import MAX_LINE_CHARS, MAX_PROGRAM_LINES, ScriptParser

#: Real sockets against an in-process server with timeouts: run apart from the parallel workers.
pytestmark = pytest.mark.realtime

HOST = "127.0.0.31"
RUNTIME_STOPPED, RUNTIME_PLAYING = 1, 2
PROGRAM_RUNNING_BIT = 1 << 1
#: Python heap (tracemalloc peak) a parser may use on any input: the old parser held 279 MB for a script
#: without a newline and 1.16 GB for an unterminated def; the bounded one holds about 7 MB at most.
PARSER_HEAP_BOUND = 16 * 1024 * 1024
#: A burst of connects must all complete well before the kernel's 1 s SYN retry.
BURST_CONNECTS = 200
BURST_DEADLINE_S = 0.5

BAD_SCRIPTS = {
    "overflowing integer": b"def bad_int():\n  write_output_integer_register(0, 1e309)\nend\n",
    "30,000-term expression": b"def bad_sum():\n  write_output_integer_register(0, "
    + b"+".join([b"1"] * 30_000)
    + b")\nend\n",
    "deep expression": b"def bad_deep():\n  write_output_float_register(1, " + b"-" * 3000 + b"1)\nend\n",
    "boolean register 4e9": b"def bad_bool():\n  write_output_boolean_register(4000000000, True)\nend\n",
    "negative register": b"def bad_index():\n  write_output_integer_register(-1, 3)\nend\n",
    "integer above int32": b"def bad_int32():\n  write_output_integer_register(5, 2147483648)\nend\n",
    "division by zero": b"def bad_div():\n  write_output_float_register(3, 1/0)\nend\n",
    "list arithmetic": b"def bad_list():\n  set_tcp([0]*100000000)\nend\n",
    "zero acceleration": b"def bad_accel():\n  movel(p[0.1,0.2,0.3,0,3.14,0], a=0, v=0.1)\nend\n",
}


class Dashboard:
    """Raw dashboard client: one reply line per command, every read bounded."""

    def __init__(self, host: str = HOST):
        self.sock = socket.create_connection((host, 29999), timeout=2.0)
        self.file = self.sock.makefile("rb")
        assert self.file.readline().startswith(b"Connected")

    def ask(self, command: bytes | str) -> str:
        self.sock.sendall((command.encode() if isinstance(command, str) else command) + b"\n")
        return self.file.readline().decode().rstrip("\n")

    def close(self) -> None:
        self.file.close()
        self.sock.close()


def send_script(data: bytes, port: int = 30002) -> None:
    with socket.create_connection((HOST, port), timeout=2.0) as sock:
        sock.sendall(data)


@pytest.fixture(scope="module")
def server():
    with UrSimServer(HOST, frequency=250.0, unlock_delay_s=0.0) as srv:
        yield srv


@pytest.fixture
def dash(server):
    d = Dashboard()
    yield d
    d.close()


def _state_stream() -> RawRtde:
    rtde = RawRtde(HOST)
    assert rtde.setup_outputs(["runtime_state", "robot_status_bits"], 125.0)[0] == 1
    assert rtde.start() == b"\x01"
    return rtde


def _latest_state(rtde: RawRtde) -> tuple[int, int]:
    """The newest (runtime_state, robot_status_bits) the stream has delivered."""
    return struct.unpack(">II", rtde.latest(proto.DATA_PACKAGE)[1:])


def move_and_check(server, dash: Dashboard) -> None:
    """A fresh program runs to its end and its movel lands exactly: ur_sim still serves."""
    target = list(server.arm.tcp_pose())
    target[0] += 0.01 if target[0] < 0.3 else -0.01
    send_script(
        ("def recover():\n  movel(p[{}], a=1.2, v=0.25)\nend\n".format(",".join(repr(v) for v in target))).encode()
    )
    assert wait_until(
        lambda: max(abs(a - b) for a, b in zip(server.arm.tcp_pose(), target, strict=True)) < 1e-9, timeout=3.0
    )
    assert wait_until(lambda: dash.ask("programState") == "STOPPED recover")


@pytest.mark.parametrize("name", list(BAD_SCRIPTS))
def test_a_bad_script_ends_with_a_runtime_error_and_ur_sim_keeps_serving(server, dash, name):
    ctrl = server.controller
    rtde = _state_stream()
    try:
        send_script(b"def waiting():\n  sleep(30)\nend\n")
        assert wait_until(lambda: dash.ask("programState") == "PLAYING waiting")
        assert wait_until(lambda: _latest_state(rtde) == (RUNTIME_PLAYING, 1 | PROGRAM_RUNNING_BIT))
        errors = ctrl.runtime_errors
        send_script(BAD_SCRIPTS[name])
        assert wait_until(lambda errors=errors: ctrl.runtime_errors == errors + 1)
        program = BAD_SCRIPTS[name].split(b"(")[0][4:].decode()
        assert dash.ask("programState") == f"STOPPED {program}"
        assert dash.ask("running") == "Program running: false"
        assert dash.ask("get last runtime error").startswith(f"Runtime error in {program}: ")
        assert dash.ask("safetystatus") == "Safetystatus: NORMAL"
        assert wait_until(lambda: _latest_state(rtde) == (RUNTIME_STOPPED, 1))
        assert ctrl.output_bits == 0 and ctrl._thread.is_alive()
        move_and_check(server, dash)
    finally:
        rtde.close()


def test_runtime_error_messages_name_the_fault(server, dash):
    expected = {
        "overflowing integer": "write_output_integer_register: value inf is not an integer in "
        "[-2147483648, 2147483647]",
        "30,000-term expression": "expression of 59999 characters is longer than 4096",
        "deep expression": "expression cannot be parsed: RecursionError",
        "boolean register 4e9": "write_output_boolean_register: register address 4000000000 is outside 0-127",
        "negative register": "write_output_integer_register: register address -1 is outside 0-47",
        "integer above int32": "write_output_integer_register: value 2147483648 is not an integer in",
        "division by zero": "arithmetic error: division by zero",
        "list arithmetic": "arithmetic needs numbers, got [0]",
        "zero acceleration": "movel: a must be a finite number > 0, got 0",
    }
    for name, message in expected.items():
        errors = server.controller.runtime_errors
        send_script(BAD_SCRIPTS[name])
        assert wait_until(lambda errors=errors: server.controller.runtime_errors == errors + 1)
        assert message in dash.ask("get last runtime error"), name


def test_register_ranges_are_the_e_series_ones(server, dash):
    ctrl = server.controller
    send_script(
        b"def edges():\n  write_output_integer_register(47, -2147483648)\n"
        b"  write_output_float_register(47, 2.5)\n  write_output_boolean_register(127, True)\nend\n"
    )
    assert wait_until(lambda: ctrl.output_bits == 1 << 127)
    assert ctrl.output_int[47] == -(2**31) and ctrl.output_double[47] == 2.5
    for script in (
        b"write_output_integer_register(48, 1)\n",
        b"write_output_float_register(48, 1.0)\n",
        b"write_output_boolean_register(128, True)\n",
    ):
        errors = ctrl.runtime_errors
        send_script(script)
        assert wait_until(lambda errors=errors: ctrl.runtime_errors == errors + 1)
        assert "is outside 0-" in dash.ask("get last runtime error")
    send_script(b"write_output_boolean_register(127, False)\n")
    assert wait_until(lambda: ctrl.output_bits == 0)


def _parser_peak(chunks) -> tuple[int, UrController]:
    """tracemalloc peak (bytes) of feeding ``chunks`` to a fresh parser of a fresh controller."""
    ctrl = UrController()
    parser = ScriptParser(ctrl)
    tracemalloc.start()
    try:
        for chunk in chunks:
            parser.feed(chunk)
        return tracemalloc.get_traced_memory()[1], ctrl
    finally:
        tracemalloc.stop()


def test_a_script_without_a_newline_is_refused_in_bounded_memory():
    chunk = b"x" * 65536
    peak, ctrl = _parser_peak(chunk for _ in range(512))  # 32 MiB without a newline
    assert peak < PARSER_HEAP_BOUND
    assert ctrl.last_runtime_error == f"<unnamed>: compile error: script line longer than {MAX_LINE_CHARS} characters"
    parser = ScriptParser(ctrl)
    parser.feed(b"y" * (MAX_LINE_CHARS + 1) + b"\nwrite_output_integer_register(2, 7)\n")  # the next line runs
    assert ctrl.program is not None and ctrl.program.statements == ["write_output_integer_register(2, 7)"]


def test_an_unterminated_def_is_refused_in_bounded_memory():
    body = b"  textmsg(1)\n" * 5000
    peak, ctrl = _parser_peak([b"def endless():\n"] + [body] * 40)  # 200,000 lines, never ended
    assert peak < PARSER_HEAP_BOUND
    assert ctrl.last_runtime_error == (
        f"endless: compile error: program longer than 4194304 characters or {MAX_PROGRAM_LINES} lines"
    )
    parser = ScriptParser(ctrl)
    oversized = b"def huge():\n" + b"  textmsg(1)\n" * (MAX_PROGRAM_LINES + 1) + b"end\n"
    parser.feed(oversized + b"def small():\n  sleep(1)\nend\n")
    assert ctrl.program.name == "small"  # the oversized program is skipped up to its end, the next one runs


def test_a_huge_boolean_register_address_allocates_nothing():
    ctrl = UrController()
    tracemalloc.start()
    try:
        ScriptParser(ctrl).feed(b"write_output_boolean_register(4000000000, True)\n")
        for _ in range(3):
            ctrl.step(ctrl.period)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 1024 * 1024  # `1 << 4000000000` would be 500 MB
    assert ctrl.output_bits == 0 and "4000000000 is outside 0-127" in ctrl.last_runtime_error


def test_nan_and_zero_motion_from_rtde_registers_end_the_control_script():
    """ur_rtde's command registers carry any double: a NaN pose or a zero speed ends the script, never hangs."""
    text = "def rtde_cmd():\nend\ndef process_cmd(cmd):\nend\n"
    for pose_x, speed in ((float("nan"), 0.25), (0.1, 0.0), (0.1, float("inf"))):
        ctrl = UrController()
        ctrl.play_program(RtdeControlProgram(text))
        ctrl.step(ctrl.period)
        ctrl.input_double[:8] = [pose_x, -0.2, 0.3, 0.0, 3.14, 0.0, speed, 1.2]
        ctrl.input_int[0] = 3  # moveL
        for _ in range(10):
            ctrl.step(ctrl.period)
        assert ctrl.runtime_state == RUNTIME_STOPPED and ctrl.program is None
        assert "move_linear:" in ctrl.last_runtime_error and not ctrl.arm.is_moving()


def test_a_register_offset_out_of_range_does_not_compile():
    ctrl = UrController()
    parser = ScriptParser(ctrl)
    parser.feed(
        b"def rtde_control():\n  global reg_offset_int = 40\n  def rtde_cmd():\n  end\n"
        b"  def process_cmd(cmd):\n  end\nend\n"
    )
    assert ctrl.program is None
    assert ctrl.last_runtime_error == "rtde_control: compile error: reg_offset_int = 40 is outside 0-24"


class _FaultyArm(KinematicArm):
    """An arm model whose update raises once armed (a broken physics twin)."""

    broken = False

    def update(self, dt: float) -> None:
        if self.broken:
            raise FloatingPointError("twin diverged")
        super().update(dt)


def test_an_arm_fault_is_a_protective_stop_and_the_loop_keeps_running():
    arm = _FaultyArm()
    with UrSimServer("127.0.0.32", arm=arm, frequency=250.0, unlock_delay_s=0.0) as srv:
        ctrl = srv.controller
        arm.broken = True
        assert wait_until(lambda: ctrl.safety_mode == 3)  # PROTECTIVE_STOP
        t = ctrl.time
        assert wait_until(lambda: ctrl.time > t + 0.1) and ctrl._thread.is_alive()
        assert arm.protective_stop_reason == "arm fault: FloatingPointError: twin diverged"
        arm.broken = False
        assert ctrl.unlock_protective_stop() == "Protective stop releasing" and ctrl.safety_mode == 1


def test_overlong_dashboard_command_is_refused_and_the_connection_serves_on(dash):
    assert dash.ask(b"x" * 100_000) == "could not understand: command longer than 4096 bytes"
    assert dash.ask("robotmode") == "Robotmode: RUNNING"


def test_an_output_recipe_too_big_for_a_package_is_refused(server):
    rtde = RawRtde(HOST)
    try:
        names = ",".join(["actual_q"] * 2000).encode()  # 96 kB a package: over the 16-bit size field
        rtde.send(proto.CONTROL_PACKAGE_SETUP_OUTPUTS, struct.pack(">d", 125.0) + names)
        msg_type, text = rtde.recv()
        assert msg_type == proto.TEXT_MESSAGE and "would exceed 65535 bytes" in proto.decode_text_message(text)[0]
        assert rtde.recv()[1][0] == 0  # recipe id 0: refused
        assert rtde.setup_outputs(["timestamp"], 125.0)[0] == 1  # still served
    finally:
        rtde.close()


def test_a_burst_of_connects_is_accepted_without_syn_retries(server):
    for port in (29999, 30002, 30004):
        selector = selectors.DefaultSelector()
        socks, started = [], time.monotonic()
        try:
            for _ in range(BURST_CONNECTS):
                sock = socket.socket()
                sock.setblocking(False)
                sock.connect_ex((HOST, port))
                socks.append(sock)
                selector.register(sock, selectors.EVENT_WRITE)
            pending = set(socks)
            while pending and time.monotonic() - started < 3.0:
                for key, _ in selector.select(0.05):
                    pending.discard(key.fileobj)
                    selector.unregister(key.fileobj)
            elapsed = time.monotonic() - started
            assert not pending and elapsed < BURST_DEADLINE_S, (port, len(pending), elapsed)
        finally:
            for sock in socks:
                sock.close()
            selector.close()


def test_running_out_of_file_descriptors_does_not_stop_the_accept_loop(server):
    """accept() failing with EMFILE (too many open connections) once ended the dashboard's accept thread."""
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    held = []
    try:
        resource.setrlimit(resource.RLIMIT_NOFILE, (len(os.listdir("/proc/self/fd")) + 8, hard))
        for _ in range(16):  # client and server ends share this process's descriptors: both run out
            try:
                held.append(socket.create_connection((HOST, 29999), timeout=0.5))
            except OSError:
                break
        time.sleep(3 * POLL_S)  # the accept thread meets EMFILE and must retry, not exit
    finally:
        for sock in held:
            sock.close()
        resource.setrlimit(resource.RLIMIT_NOFILE, (soft, hard))
    d = Dashboard()
    try:
        assert d.ask("robotmode") == "Robotmode: RUNNING"
    finally:
        d.close()
