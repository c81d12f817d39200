"""Script ports (30002 secondary, 30003 real-time): accept URScript text and run it.

The controller compiles whatever arrives on these ports: a top-level
``def name(): ... end`` program replaces the running program (ur_rtde's control
script becomes an ``RtdeControlProgram``, anything else a ``ScriptProgram``), a
``sec name(): ... end`` secondary program runs its plain statements at once
without touching the main program, and a bare statement outside any block is
run as a one-line program.  The robot-state stream these ports also send on a
real controller is not emulated (ur_rtde's script client never reads it).
"""

from __future__ import annotations

import re
import socket
import threading

from .control_script import RtdeControlProgram, is_rtde_control_script
from .controller import UrController
from .netutil import TcpService, recv_chunks
from .urscript import ScriptProgram, execute_statement

SCRIPT_PORTS = (30002, 30003)
_BLOCK_START = re.compile(r"^(def|sec)\s+(\w+)\s*\(\s*\)\s*:")
_IGNORED_TOP_LEVEL = re.compile(r"^(run\s+program|#.*)$")


class ScriptParser:
    """Splits a URScript byte stream into programs and hands each to the controller."""

    def __init__(self, ctrl: UrController):
        self.ctrl = ctrl
        self._pending = ""
        self._block: list[str] | None = None
        self._kind = ""
        self._name = ""

    def feed(self, data: bytes) -> None:
        self._pending += data.decode("utf-8", "replace")
        while "\n" in self._pending:
            line, self._pending = self._pending.split("\n", 1)
            self._line(line.rstrip("\r"))

    def _line(self, line: str) -> None:
        if self._block is not None:
            if line.strip() == "end" and not line[:1].isspace():
                body, self._block = self._block, None
                self._finish(self._kind, self._name, body)
            else:
                self._block.append(line)
            return
        stripped = line.strip()
        if not stripped or _IGNORED_TOP_LEVEL.match(stripped):
            return
        match = _BLOCK_START.match(line)
        if match:
            self._kind, self._name = match.group(1), match.group(2)
            self._block = []
            return
        program = ScriptProgram("<unnamed>", [stripped])
        self.ctrl.log(f"running one-line program {stripped!r}")
        self.ctrl.settle_inputs()
        self.ctrl.play_program(program)

    def _finish(self, kind: str, name: str, body: list[str]) -> None:
        text = "\n".join(body)
        if kind == "sec":
            with self.ctrl.lock:
                for statement in ScriptProgram(name, body).statements:
                    try:
                        execute_statement(self.ctrl, statement)
                    except (ValueError, SyntaxError, TypeError, IndexError, ZeroDivisionError):
                        self.ctrl.log(f"{name}: skipped unsupported statement {statement!r}")
            return
        if is_rtde_control_script(name, text):
            program = RtdeControlProgram(text, name)
        else:
            program = ScriptProgram(name, body)
        self.ctrl.log(f"starting program {name}")
        self.ctrl.settle_inputs()
        self.ctrl.play_program(program)


class ScriptServer:
    """One listener per script port, each connection with its own parser."""

    def __init__(self, ctrl: UrController, host: str, ports=SCRIPT_PORTS):
        self.ctrl = ctrl
        self.services = [TcpService(f"script-{port}", host, port, self._serve) for port in ports]

    def _serve(self, conn: socket.socket, stop: threading.Event) -> None:
        parser = ScriptParser(self.ctrl)
        for data in recv_chunks(conn, stop):
            parser.feed(data)

    def start(self) -> None:
        started = []
        try:
            for service in self.services:
                service.start()
                started.append(service)
        except OSError:
            for service in started:
                service.stop()
            raise

    def stop(self) -> None:
        for service in self.services:
            service.stop()
