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
from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np

from . import kinematics as kin
from .controller import UrController
from .program import Program, ScriptRuntimeError, Waiter
from .urscript import DEFAULT_STOP_DECELERATION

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
        self._waiter: Optional[Waiter] = None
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

    # ----- registers ---------------------------------------------------------
    def _d(self, ctrl: UrController, i: int) -> float:
        return ctrl.input_double[i + self.float_offset]

    def _i(self, ctrl: UrController, i: int) -> int:
        return ctrl.input_int[i + self.int_offset]

    def _vec(self, ctrl: UrController, start: int, n: int = 6) -> list[float]:
        return [self._d(ctrl, start + k) for k in range(n)]

    def _out_int(self, ctrl: UrController, i: int, value: int) -> None:
        ctrl.output_int[i + self.int_offset] = int(value)

    def _out_vec(self, ctrl: UrController, start: int, values) -> None:
        for k, v in enumerate(values):
            ctrl.output_double[start + k + self.float_offset] = float(v)

    def _signal_ready(self, ctrl: UrController) -> None:
        self._out_int(ctrl, 0, READY)

    def _signal_done(self, ctrl: UrController) -> None:
        self._out_int(ctrl, 0, DONE)

    def _write_async_progress(self, ctrl: UrController, value: int) -> None:
        """The script's async status word: op id, write count, running bit, progress."""
        self._wr_count = 0 if self._wr_count >= 127 else self._wr_count + 1
        if value == 0:
            self._op_id = 0 if self._op_id >= 127 else self._op_id + 1
        word = self._wr_count * 65536 + self._op_id * 16777216
        if value >= 0:
            word += min(value, 32767) + 32768
        self._out_int(ctrl, 2, word)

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
        cmd = self._i(ctrl, 0)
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
        handler = _COMMANDS.get(cmd)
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

    def _motion(self, ctrl: UrController, start: Callable[[], None]) -> Optional[Waiter]:
        """Start a move; asynchronous (int register 1 == 1) returns at once, else wait for rest."""
        asynchronous = self._i(ctrl, 1) == 1
        self._stop_async_move(ctrl)
        start()
        if asynchronous:
            self._async_motion = True
            self._write_async_progress(ctrl, 0)
            return None
        return lambda: not ctrl.arm.is_moving()

    def _stop_motion(self, ctrl: UrController) -> Optional[Waiter]:
        decel = self._d(ctrl, 0)
        asynchronous = self._i(ctrl, 1) == 1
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

    # ----- commands (return None: done now, a waiter: done later, False: script error) ----
    def _movej(self, ctrl):
        q = self._vec(ctrl, 0)
        return self._motion(ctrl, lambda: ctrl.arm.move_joint(q, self._d(ctrl, 6), self._d(ctrl, 7)))

    def _movej_ik(self, ctrl):
        q = ctrl.arm.inverse_kinematics(self._vec(ctrl, 0))
        if q is None:
            return False
        return self._motion(ctrl, lambda: ctrl.arm.move_joint(q, self._d(ctrl, 6), self._d(ctrl, 7)))

    def _movel(self, ctrl):
        pose = self._vec(ctrl, 0)
        return self._motion(ctrl, lambda: ctrl.arm.move_linear(pose, self._d(ctrl, 6), self._d(ctrl, 7)))

    def _movel_fk(self, ctrl):
        pose = ctrl.arm.forward_kinematics(self._vec(ctrl, 0))
        return self._motion(ctrl, lambda: ctrl.arm.move_linear(pose, self._d(ctrl, 6), self._d(ctrl, 7)))

    def _force_mode(self, ctrl):
        self.in_force_mode = True

    def _force_mode_stop(self, ctrl):
        self.in_force_mode = False
        ctrl.arm.stop(DEFAULT_STOP_DECELERATION)

    def _zero_ft_sensor(self, ctrl):
        raw = ctrl.external_force_torque if ctrl.external_ft_enabled else ctrl.arm.tcp_force()
        ctrl.ft_zero = list(raw)

    def _speedj(self, ctrl):
        ctrl.arm.speed_joint(self._vec(ctrl, 0), self._d(ctrl, 6))

    def _speedl(self, ctrl):
        ctrl.arm.speed_linear(self._vec(ctrl, 0), self._d(ctrl, 6))

    def _servoj(self, ctrl):
        ctrl.arm.servo_joint(self._vec(ctrl, 0), self._d(ctrl, 8))

    def _servoc(self, ctrl):
        ctrl.arm.move_linear(self._vec(ctrl, 0), self._d(ctrl, 6), self._d(ctrl, 7))

    def _speed_stop(self, ctrl):
        ctrl.arm.stop(self._d(ctrl, 0))
        return lambda: not ctrl.arm.is_moving()

    def _set_payload(self, ctrl):
        ctrl.payload_mass = self._d(ctrl, 0)
        cog = self._vec(ctrl, 1, 3)
        if any(cog):
            ctrl.payload_cog = cog

    def _teach_mode(self, ctrl):
        self.teach_mode = True

    def _end_teach_mode(self, ctrl):
        self.teach_mode = False

    def _servol(self, ctrl):
        ctrl.arm.servo_pose(self._vec(ctrl, 0), self._d(ctrl, 8))

    def _tool_contact(self, ctrl):
        self._out_int(ctrl, 1, 0)

    def _get_steptime(self, ctrl):
        self._out_vec(ctrl, 0, [ctrl.period])

    def _joint_history(self, ctrl):
        steps = max(0, min(self._i(ctrl, 1), len(ctrl.joint_history) - 1))
        self._out_vec(ctrl, 0, ctrl.joint_history[steps] if ctrl.joint_history else ctrl.arm.q())

    def _target_waypoint(self, ctrl):
        self._out_vec(ctrl, 0, ctrl.arm.tcp_pose())

    def _set_tcp(self, ctrl):
        ctrl.arm.set_tcp(self._vec(ctrl, 0))

    def _ik_args(self, ctrl):
        q = ctrl.arm.inverse_kinematics(self._vec(ctrl, 0), self._vec(ctrl, 6))
        if q is None:
            return False
        self._out_vec(ctrl, 0, q)

    def _protective_stop(self, ctrl):
        ctrl.trigger_protective_stop("protective_stop() called by the program")

    def _set_watchdog(self, ctrl):
        register = f"input_int_register_{self.int_offset}"
        ctrl.set_watchdog(register, self._d(ctrl, 0))

    def _pose_within_limits(self, ctrl):
        self._out_int(ctrl, 1, 1 if ctrl.arm.within_limits(self._vec(ctrl, 0)) else 0)

    def _joints_within_limits(self, ctrl):
        pose = ctrl.arm.forward_kinematics(self._vec(ctrl, 0))
        self._out_int(ctrl, 1, 1 if ctrl.arm.within_limits(pose) else 0)

    def _joint_torques(self, ctrl):
        self._out_vec(ctrl, 0, [0.0] * 6)

    def _pose_trans(self, ctrl):
        self._out_vec(ctrl, 0, kin.pose_trans(self._vec(ctrl, 0), self._vec(ctrl, 6)))

    def _get_tcp_offset(self, ctrl):
        self._out_vec(ctrl, 0, ctrl.arm.tcp_offset())

    def _jog_start(self, ctrl):
        speed = np.array(self._vec(ctrl, 0))
        feature = int(self._d(ctrl, 6))
        if feature == 1:
            frame = kin.rotvec_to_matrix(ctrl.arm.tcp_pose()[3:])
        elif feature == 2:
            frame = kin.rotvec_to_matrix(self._vec(ctrl, 8)[3:])
        else:
            frame = np.eye(3)
        twist = np.concatenate([frame @ speed[:3], frame @ speed[3:]])
        ctrl.arm.speed_linear(twist.tolist(), self._d(ctrl, 7))

    def _jog_stop(self, ctrl):
        ctrl.arm.stop(1.2)
        return lambda: not ctrl.arm.is_moving()

    def _fk_default(self, ctrl):
        self._out_vec(ctrl, 0, ctrl.arm.forward_kinematics())

    def _fk_args(self, ctrl):
        self._out_vec(ctrl, 0, ctrl.arm.forward_kinematics(self._vec(ctrl, 0), self._vec(ctrl, 6)))

    def _move_path(self, ctrl):
        if not self.path:
            return None
        asynchronous = self._i(ctrl, 1) == 1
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

    def _ik_default(self, ctrl):
        q = ctrl.arm.inverse_kinematics(self._vec(ctrl, 0))
        if q is None:
            return False
        self._out_vec(ctrl, 0, q)

    def _is_steady(self, ctrl):
        self._out_int(ctrl, 1, 0 if ctrl.arm.is_moving() else 1)

    def _freedrive(self, ctrl):
        self.freedrive = True

    def _end_freedrive(self, ctrl):
        self.freedrive = False

    def _freedrive_status(self, ctrl):
        self._out_int(ctrl, 1, 1 if self.freedrive else 0)

    def _ft_input_enable(self, ctrl):
        ctrl.external_ft_enabled = self._i(ctrl, 1) == 1

    def _flange_pose(self, ctrl):
        self._out_vec(ctrl, 0, ctrl.arm.flange_pose())

    def _ik_has_solution_default(self, ctrl):
        self._out_int(ctrl, 1, 1 if ctrl.arm.inverse_kinematics(self._vec(ctrl, 0)) is not None else 0)

    def _ik_has_solution_args(self, ctrl):
        q = ctrl.arm.inverse_kinematics(self._vec(ctrl, 0), self._vec(ctrl, 6))
        self._out_int(ctrl, 1, 1 if q is not None else 0)

    def _start_contact(self, ctrl):
        self.contact_detection = True

    def _stop_contact(self, ctrl):
        self.contact_detection = False
        self._out_int(ctrl, 1, 0)

    def _read_contact(self, ctrl):
        self._out_int(ctrl, 1, 0)

    def _set_target_payload(self, ctrl):
        ctrl.payload_mass = self._d(ctrl, 0)
        ctrl.payload_cog = self._vec(ctrl, 1, 3)
        ctrl.payload_inertia = self._vec(ctrl, 4, 6)

    def _noop(self, ctrl):
        return None

    def _stop_script(self, ctrl):
        ctrl.log("Received stop script!")


_COMMANDS: dict[int, Callable] = {
    1: RtdeControlProgram._movej,
    2: RtdeControlProgram._movej_ik,
    3: RtdeControlProgram._movel,
    4: RtdeControlProgram._movel_fk,
    6: RtdeControlProgram._force_mode,
    7: RtdeControlProgram._force_mode_stop,
    8: RtdeControlProgram._zero_ft_sensor,
    9: RtdeControlProgram._speedj,
    10: RtdeControlProgram._speedl,
    11: RtdeControlProgram._servoj,
    12: RtdeControlProgram._servoc,
    15: RtdeControlProgram._speed_stop,
    16: RtdeControlProgram._speed_stop,
    17: RtdeControlProgram._set_payload,
    18: RtdeControlProgram._teach_mode,
    19: RtdeControlProgram._end_teach_mode,
    20: RtdeControlProgram._noop,
    21: RtdeControlProgram._noop,
    24: RtdeControlProgram._servol,
    25: RtdeControlProgram._tool_contact,
    26: RtdeControlProgram._get_steptime,
    27: RtdeControlProgram._joint_history,
    28: RtdeControlProgram._target_waypoint,
    29: RtdeControlProgram._set_tcp,
    30: RtdeControlProgram._ik_args,
    31: RtdeControlProgram._protective_stop,
    33: RtdeControlProgram._stop_motion,
    34: RtdeControlProgram._stop_motion,
    35: RtdeControlProgram._set_watchdog,
    36: RtdeControlProgram._pose_within_limits,
    37: RtdeControlProgram._joints_within_limits,
    38: RtdeControlProgram._joint_torques,
    39: RtdeControlProgram._pose_trans,
    40: RtdeControlProgram._get_tcp_offset,
    41: RtdeControlProgram._jog_start,
    42: RtdeControlProgram._jog_stop,
    43: RtdeControlProgram._fk_default,
    44: RtdeControlProgram._fk_args,
    45: RtdeControlProgram._move_path,
    46: RtdeControlProgram._ik_default,
    47: RtdeControlProgram._is_steady,
    52: RtdeControlProgram._freedrive,
    53: RtdeControlProgram._end_freedrive,
    54: RtdeControlProgram._freedrive_status,
    56: RtdeControlProgram._ft_input_enable,
    57: RtdeControlProgram._ft_input_enable,
    58: RtdeControlProgram._flange_pose,
    59: RtdeControlProgram._noop,
    60: RtdeControlProgram._ik_has_solution_default,
    61: RtdeControlProgram._ik_has_solution_args,
    62: RtdeControlProgram._start_contact,
    63: RtdeControlProgram._stop_contact,
    64: RtdeControlProgram._read_contact,
    65: RtdeControlProgram._set_target_payload,
    255: RtdeControlProgram._stop_script,
}
