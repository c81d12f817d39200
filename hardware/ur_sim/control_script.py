"""Programs the simulated controller can run: ur_rtde's control script and a URScript subset.

``RtdeControlProgram`` re-implements, natively, the main loop and ``process_cmd``
of ur_rtde 1.6.5's ``rtde_control.script`` (the script the client uploads): it
reads the command from ``input_int_register_<offset>``, its arguments from the
input double/int registers, answers on ``output_int_register_<offset>`` (1 ready,
2 done) and results on the output double/int registers, with the same split
between real-time commands (processed every cycle, then "ready") and regular
ones (processed once, then "done" until the client clears the command).  The
register offset (0, or 24 with ur_rtde's upper-range flag) and the injected
``exec_move_path`` waypoints are read from the uploaded text.

Any other program is run by ``urscript.ScriptProgram``.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass

from .controller import UrController
from .program import Program, ScriptRuntimeError, Waiter
from .rtde_commands import COMMANDS

READY = 1
DONE = 2
STOP_SCRIPT = 255
# Commands the script's main loop treats as real-time: processed each cycle, then "ready".
REALTIME_COMMANDS = frozenset({24, 11, 9, 10, 6, 25, 26, 27, 38, 58, 66, 67, 68, 69, 70, 71})
#: Largest register offset: the script addresses registers offset + 0..23 of the 48 (ur_rtde uses 0 or 24).
MAX_REGISTER_OFFSET = 24

_OFFSET_RE = re.compile(r"global\s+reg_offset_{kind}\s*=\s*(?:#[^\n]*\n)?\s*(\d+)")
_MOVE_RE = re.compile(
    r"(movel|movej|movep)\(\s*(p?)\[([^\]]*)\]\s*,\s*a\s*=\s*([-+0-9.eE]+)\s*,\s*v\s*=\s*([-+0-9.eE]+)"
)


def is_rtde_control_script(name: str, text: str) -> bool:
    """True for ur_rtde's control script (by name, or by its command loop)."""
    return name == "rtde_control" or ("def rtde_cmd():" in text and "def process_cmd(" in text)


def register_offsets(text: str) -> tuple[int, int]:
    """(float, int) register offsets injected by ur_rtde into its script (0 when absent).

    An offset above :data:`MAX_REGISTER_OFFSET` is a :class:`ScriptRuntimeError` (the program does not compile).
    """
    found = []
    for kind in ("float", "int"):
        match = re.search(_OFFSET_RE.pattern.format(kind=kind), text)
        digits = match.group(1) if match else "0"
        if len(digits) > 2 or int(digits) > MAX_REGISTER_OFFSET:
            raise ScriptRuntimeError(f"reg_offset_{kind} = {digits[:20]} is outside 0-{MAX_REGISTER_OFFSET}")
        found.append(int(digits))
    return found[0], found[1]


@dataclass
class PathMove:
    """One waypoint of an injected move path: ``movel``/``movej``/``movep`` with pose or joints."""

    kind: str
    is_pose: bool
    target: list[float]
    accel: float
    speed: float


def parse_move_path(text: str) -> list[PathMove]:
    """Waypoints that ur_rtde injected into ``exec_move_path()`` (empty when none)."""
    start = text.find("def exec_move_path():")
    if start < 0:
        return []
    end = re.compile(r"^\s*end\s*$", re.M).search(text, start)
    body = text[start : end.start() if end else len(text)]
    moves = []
    for match in _MOVE_RE.finditer(body):
        kind, p, values, accel, speed = match.groups()
        try:
            target = [float(v) for v in values.split(",")]
            moves.append(PathMove(kind, p == "p" or kind == "movep", target, float(accel), float(speed)))
        except ValueError:
            raise ScriptRuntimeError(f"exec_move_path: malformed waypoint {match.group(0)[:80]!r}") from None
    return moves


class RtdeControlProgram(Program):
    """Native emulation of ur_rtde's ``rtde_control.script``."""

    def __init__(self, text: str, name: str = "rtde_control"):
        self.name = name
        self.float_offset, self.int_offset = register_offsets(text)
        self.path = parse_move_path(text)
        self.executing_cmd = False
        self.internal_cmd = 0
        self._waiter: Waiter | None = None
        self._waiting_cmd = 0
        self._async_motion = False
        self._async_stop = False
        self._async_path: list[PathMove] = []
        self._wr_count = 0
        self._op_id = 0
        self.in_force_mode = False
        self.teach_mode = False
        self.freedrive = False
        self.contact_detection = False

    # ----- registers (the commands' arguments and results, shifted by the script's offsets) -------------
    def read_float(self, ctrl: UrController, i: int) -> float:
        """Input float register ``i`` of the script's range."""
        return ctrl.input_double[i + self.float_offset]

    def read_int(self, ctrl: UrController, i: int) -> int:
        """Input int register ``i`` of the script's range."""
        return ctrl.input_int[i + self.int_offset]

    def read_floats(self, ctrl: UrController, start: int, n: int = 6) -> list[float]:
        """Input float registers ``start`` to ``start + n - 1`` (a pose, joints, ...)."""
        return [self.read_float(ctrl, start + k) for k in range(n)]

    def write_int(self, ctrl: UrController, i: int, value: int) -> None:
        """Output int register ``i`` of the script's range."""
        ctrl.output_int[i + self.int_offset] = int(value)

    def write_floats(self, ctrl: UrController, start: int, values) -> None:
        """Output float registers from ``start`` on."""
        for k, v in enumerate(values):
            ctrl.output_double[start + k + self.float_offset] = float(v)

    def _signal_ready(self, ctrl: UrController) -> None:
        self.write_int(ctrl, 0, READY)

    def _signal_done(self, ctrl: UrController) -> None:
        self.write_int(ctrl, 0, DONE)

    def _write_async_progress(self, ctrl: UrController, value: int) -> None:
        """The script's async status word: op id, write count, running bit, progress."""
        self._wr_count = 0 if self._wr_count >= 127 else self._wr_count + 1
        if value == 0:
            self._op_id = 0 if self._op_id >= 127 else self._op_id + 1
        word = self._wr_count * 65536 + self._op_id * 16777216
        if value >= 0:
            word += min(value, 32767) + 32768
        self.write_int(ctrl, 2, word)

    # ----- main loop ---------------------------------------------------------
    def start(self, ctrl: UrController) -> None:
        self._write_async_progress(ctrl, -1)
        self._signal_ready(ctrl)

    def step(self, ctrl: UrController, dt: float) -> bool:
        self._track_async(ctrl)
        if self._waiter is not None:
            if not self._waiter():
                return True
            self._waiter = None
            return self._finish(ctrl, self._waiting_cmd)
        cmd = self.read_int(ctrl, 0)
        if cmd == 0 and self.internal_cmd:
            cmd, self.internal_cmd = self.internal_cmd, 0
        if cmd in REALTIME_COMMANDS:
            keep = self._process(ctrl, cmd)
            self._signal_ready(ctrl)
            return keep
        if cmd == 0:
            self.executing_cmd = False
            self._signal_ready(ctrl)
            return True
        keep = True
        if not self.executing_cmd:
            keep = self._process(ctrl, cmd)
        self.executing_cmd = True
        return keep

    def _process(self, ctrl: UrController, cmd: int) -> bool:
        handler = COMMANDS.get(cmd)
        waiter = handler(self, ctrl) if handler is not None else None
        if waiter is False:
            raise ScriptRuntimeError(f"command {cmd}: no inverse kinematics solution")
        if waiter is not None:
            self._waiter = waiter
            self._waiting_cmd = cmd
            return True
        return self._finish(ctrl, cmd)

    def _finish(self, ctrl: UrController, cmd: int) -> bool:
        if cmd != STOP_SCRIPT:
            self._signal_done(ctrl)
        return cmd != STOP_SCRIPT

    # ----- async motion ------------------------------------------------------
    def _track_async(self, ctrl: UrController) -> None:
        if self._async_motion and not ctrl.arm.is_moving():
            if self._async_path:
                self._start_path_move(ctrl, self._async_path.pop(0))
                return
            self._async_motion = False
            self._write_async_progress(ctrl, -1)
        if self._async_stop and not ctrl.arm.is_moving():
            self._async_stop = False
            self._write_async_progress(ctrl, -1)

    def _stop_async_move(self, ctrl: UrController) -> None:
        if self._async_motion:
            self._async_motion = False
            self._async_path = []
            self._write_async_progress(ctrl, -1)

    def start_motion(self, ctrl: UrController, start: Callable[[], None]) -> Waiter | None:
        """Start a move; asynchronous (int register 1 == 1) returns at once, else wait for rest."""
        asynchronous = self.read_int(ctrl, 1) == 1
        self._stop_async_move(ctrl)
        start()
        if asynchronous:
            self._async_motion = True
            self._write_async_progress(ctrl, 0)
            return None
        return lambda: not ctrl.arm.is_moving()

    def stop_motion(self, ctrl: UrController) -> Waiter | None:
        """stopL / stopJ: decelerate at float register 0, asynchronously when int register 1 is 1."""
        decel = self.read_float(ctrl, 0)
        asynchronous = self.read_int(ctrl, 1) == 1
        stop_move = True
        if self._async_stop:
            stop_move = False
            self._async_stop = False
            self._write_async_progress(ctrl, -1)
        if stop_move:
            self._stop_async_move(ctrl)
        ctrl.arm.stop(decel)
        if asynchronous:
            self._async_stop = True
            self._write_async_progress(ctrl, 0)
            return None
        return lambda: not ctrl.arm.is_moving()

    def _start_path_move(self, ctrl: UrController, move: PathMove) -> None:
        if move.kind == "movej" and not move.is_pose:
            ctrl.arm.move_joint(move.target, move.speed, move.accel)
        elif move.kind == "movej":
            q = ctrl.arm.inverse_kinematics(move.target)
            if q is not None:
                ctrl.arm.move_joint(q, move.speed, move.accel)
        else:
            pose = move.target if move.is_pose else ctrl.arm.forward_kinematics(move.target)
            ctrl.arm.move_linear(pose, move.speed, move.accel)

    def move_path(self, ctrl: UrController) -> Waiter | None:
        """The injected ``exec_move_path`` waypoints one after another, asynchronously when int register 1 is 1."""
        if not self.path:
            return None
        asynchronous = self.read_int(ctrl, 1) == 1
        self._stop_async_move(ctrl)
        remaining = list(self.path)
        self._start_path_move(ctrl, remaining.pop(0))
        if asynchronous:
            self._async_motion = True
            self._async_path = remaining
            self._write_async_progress(ctrl, 0)
            return None

        def waiter() -> bool:
            if ctrl.arm.is_moving():
                return False
            if remaining:
                self._start_path_move(ctrl, remaining.pop(0))
                return False
            return True

        return waiter
