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

import codecs
import logging
import re
import socket
import threading

from .control_script import RtdeControlProgram, is_rtde_control_script
from .controller import UrController
from .netutil import TcpService, recv_chunks
from .program import describe_error
from .urscript import ScriptProgram, UnsupportedStatement, execute_statement

log = logging.getLogger(__name__)

SCRIPT_PORTS = (30002, 30003)
#: Bounds on what one connection may buffer. ur_rtde's control script is ~1,600 lines and ~64 kB with a
#: 200-waypoint path, its longest line ~220 characters; a longer line or program is refused whole.
MAX_LINE_CHARS = 64 * 1024
MAX_PROGRAM_CHARS = 4 * 1024 * 1024
MAX_PROGRAM_LINES = 100_000
_BLOCK_START = re.compile(r"^(def|sec)\s+(\w+)\s*\(\s*\)\s*:")
_IGNORED_TOP_LEVEL = re.compile(r"^(run\s+program|#.*)$")


class ScriptParser:
    """Splits a URScript byte stream into programs and hands each to the controller.

    Memory is bounded: a line over :data:`MAX_LINE_CHARS` or a program over
    :data:`MAX_PROGRAM_CHARS` / :data:`MAX_PROGRAM_LINES` is refused as a compile
    error (recorded like a runtime error, and the running program stops, as a
    new upload stops it on a real controller); the rest of that line, or of that
    program up to its ``end``, is discarded.
    """

    def __init__(self, ctrl: UrController):
        self.ctrl = ctrl
        self._decoder = codecs.getincrementaldecoder("utf-8")("replace")
        self._pending: list[str] = []
        self._pending_chars = 0
        self._discard_line = False
        self._block: list[str] | None = None
        self._block_chars = 0
        self._discard_block = False
        self._kind = ""
        self._name = ""

    def feed(self, data: bytes) -> None:
        pieces = self._decoder.decode(data).split("\n")
        for piece in pieces[:-1]:
            self._take(piece)
            line = "".join(self._pending)
            discard = self._discard_line
            self._pending, self._pending_chars, self._discard_line = [], 0, False
            if not discard:
                self._line(line.rstrip("\r"))
        self._take(pieces[-1])

    def close(self) -> None:
        """The connection ended: an unterminated program is dropped, as the controller never compiles it."""
        if self._block is not None and not self._discard_block:
            self.ctrl.log(f"{self._kind} {self._name}(): connection closed before its end: not run")
        self._block = None

    def _take(self, piece: str) -> None:
        """Append ``piece`` to the unfinished line, unless that line is already too long."""
        if self._discard_line or not piece:
            return
        if self._pending_chars + len(piece) > MAX_LINE_CHARS:
            self._pending, self._pending_chars, self._discard_line = [], 0, True
            self._compile_error(
                self._name if self._block is not None else "<unnamed>",
                f"script line longer than {MAX_LINE_CHARS} characters",
            )
            return
        self._pending.append(piece)
        self._pending_chars += len(piece)

    def _compile_error(self, name: str, reason: str) -> None:
        if self._block is not None:
            self._block, self._discard_block = [], True  # skip the rest of the program up to its end
        with self.ctrl.lock:
            self.ctrl.stop_program()
            self.ctrl.record_runtime_error(name, f"compile error: {reason}")

    def _line(self, line: str) -> None:
        if self._block is not None:
            if line.strip() == "end" and not line[:1].isspace():
                body, discard = self._block, self._discard_block
                self._block, self._discard_block = None, False
                if not discard:
                    self._finish(self._kind, self._name, body)
            elif not self._discard_block:
                self._add_to_block(line)
            return
        stripped = line.strip()
        if not stripped or _IGNORED_TOP_LEVEL.match(stripped):
            return
        match = _BLOCK_START.match(line)
        if match:
            self._kind, self._name = match.group(1), match.group(2)
            self._block, self._block_chars, self._discard_block = [], 0, False
            return
        self.ctrl.log(f"running one-line program {stripped[:200]!r}")
        self._play(ScriptProgram("<unnamed>", [stripped]))

    def _add_to_block(self, line: str) -> None:
        self._block.append(line)
        self._block_chars += len(line) + 1
        if self._block_chars > MAX_PROGRAM_CHARS or len(self._block) > MAX_PROGRAM_LINES:
            self._compile_error(
                self._name, f"program longer than {MAX_PROGRAM_CHARS} characters or {MAX_PROGRAM_LINES} lines"
            )

    def _play(self, program) -> None:
        self.ctrl.settle_inputs()
        self.ctrl.play_program(program)

    def _finish(self, kind: str, name: str, body: list[str]) -> None:
        if kind == "sec":
            self._run_secondary(name, body)
            return
        text = "\n".join(body)
        try:
            rtde_control = is_rtde_control_script(name, text)
            program = RtdeControlProgram(text, name) if rtde_control else ScriptProgram(name, body)
        except Exception as exc:  # what URScript calls a compile error
            self._compile_error(name, describe_error(exc))
            return
        self.ctrl.log(f"starting program {name}")
        self._play(program)

    def _run_secondary(self, name: str, body: list[str]) -> None:
        """A ``sec`` program runs at once, beside the main program; an error ends it, not the main one."""
        with self.ctrl.lock:
            for statement in ScriptProgram(name, body).statements:
                try:
                    execute_statement(self.ctrl, statement)
                except UnsupportedStatement:
                    self.ctrl.log(f"{name}: skipped unsupported statement {statement[:200]!r}")
                except Exception as exc:
                    self.ctrl.record_runtime_error(name, describe_error(exc))
                    return


class ScriptServer:
    """One listener per script port, each connection with its own parser."""

    def __init__(self, ctrl: UrController, host: str, ports=SCRIPT_PORTS):
        self.ctrl = ctrl
        self.services = [TcpService(f"script-{port}", host, port, self._serve) for port in ports]

    def _serve(self, conn: socket.socket, stop: threading.Event) -> None:
        parser = ScriptParser(self.ctrl)
        try:
            for data in recv_chunks(conn, stop):
                try:
                    parser.feed(data)
                except Exception:  # a parser fault drops what it held, never the connection or the server
                    log.exception("ur_sim script port: could not handle a script chunk")
                    parser.close()
                    parser = ScriptParser(self.ctrl)
        finally:
            parser.close()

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
