"""The simulated UR controller: registers, robot/safety/runtime state, programs, control loop.

One ``UrController`` is shared by the dashboard, script and RTDE servers.  Its
thread runs the control cycle at ``frequency`` Hz: advance the arm by one period
of simulated time, latch protective stops, step the running program (the
emulated ur_rtde control script or a small URScript subset), check the RTDE
watchdog, then hand the cycle to listeners (the RTDE server streams outputs).
Every state change from any thread happens under ``lock``.

Faults never stop the control loop.  An exception from the running program is
a URScript runtime error: that program ends (the arm decelerates, runtime state
STOPPED) and the error stays readable in ``last_runtime_error``; an exception
from the arm model is an arm fault and latches a protective stop.
"""

from __future__ import annotations

import collections
import logging
import math
import threading
import time
from collections.abc import Callable, Sequence

from . import rtde_protocol as proto
from .arm import KinematicArm, SimArm
from .program import MAX_ERROR_CHARS, Program, describe_error
from .rtde_inputs import apply_inputs
from .rtde_outputs import build_output_getters
from .states import (
    ROBOT_MODE_IDLE,
    ROBOT_MODE_POWER_OFF,
    ROBOT_MODE_RUNNING,
    ROBOT_STATUS_POWER_ON,
    ROBOT_STATUS_PROGRAM_RUNNING,
    RUNTIME_PAUSED,
    RUNTIME_PLAYING,
    RUNTIME_STOPPED,
    SAFETY_BIT_NORMAL,
    SAFETY_BIT_PROTECTIVE_STOPPED,
    SAFETY_BIT_STOPPED_DUE_TO_SAFETY,
    SAFETY_NORMAL,
    SAFETY_PROTECTIVE_STOP,
)

log = logging.getLogger(__name__)

PROGRAM_STOP_DECELERATION = 10.0
JOINT_HISTORY_LENGTH = 1024
#: A fault that recurs every cycle is logged at most this often (s).
FAULT_LOG_INTERVAL_S = 1.0


class UrController:
    """Shared state of the simulated controller and its fixed-rate control loop."""

    def __init__(
        self,
        arm: SimArm | None = None,
        frequency: float = 500.0,
        version: tuple[int, int, int, int] = (5, 11, 1, 108318),
        serial_number: str = "20185500001",
        robot_model: str = "UR5",
        unlock_delay_s: float = 5.0,
    ):
        self.arm: SimArm = KinematicArm() if arm is None else arm
        self.frequency = float(frequency)
        self.period = 1.0 / self.frequency
        self.version = version
        self.serial_number = serial_number
        self.robot_model = robot_model
        self.unlock_delay_s = unlock_delay_s
        self.lock = threading.RLock()
        self.time = 0.0
        self.input_int = [0] * proto.N_INT_REGISTERS
        self.input_double = [0.0] * proto.N_DOUBLE_REGISTERS
        self.input_bits = 0
        self.output_int = [0] * proto.N_INT_REGISTERS
        self.output_double = [0.0] * proto.N_DOUBLE_REGISTERS
        self.output_bits = 0
        self.digital_outputs = 0
        self.digital_inputs = 0
        self.analog_outputs = [0.0, 0.0]
        self.speed_fraction = 1.0
        self.external_force_torque = [0.0] * 6
        self.external_ft_enabled = False
        self.ft_zero = [0.0] * 6
        self.payload_mass = 0.0
        self.payload_cog = [0.0, 0.0, 0.0]
        self.payload_inertia = [0.0] * 6
        self.robot_mode = ROBOT_MODE_RUNNING
        self.safety_mode = SAFETY_NORMAL
        self.protective_stop_time: float | None = None
        self.runtime_state = RUNTIME_STOPPED
        self.program: Program | None = None
        self.loaded_program_name = "<unnamed>"
        self.watchdog: tuple[str, float] | None = None
        self._watchdog_last = 0.0
        self.joint_history: collections.deque = collections.deque(maxlen=JOINT_HISTORY_LENGTH)
        self.messages: collections.deque = collections.deque(maxlen=256)
        self.last_runtime_error: str | None = None
        self.runtime_errors = 0
        self._fault_log_time = -math.inf
        self._faults_suppressed = 0
        self._listeners: list[Callable[[float], None]] = []
        self._settle_hooks: list[Callable[[], None]] = []
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._getters = build_output_getters(self)

    # ----- lifecycle ---------------------------------------------------------
    def add_listener(self, fn: Callable[[float], None]) -> None:
        """Call ``fn(monotonic_now)`` after every control cycle, outside the lock."""
        self._listeners.append(fn)

    def add_settle_hook(self, fn: Callable[[], None]) -> None:
        """Register ``fn()``, run (without the lock) before a newly uploaded program starts."""
        self._settle_hooks.append(fn)

    def settle_inputs(self) -> None:
        """Let input already sent on other connections land before a new program starts.

        A client clears the command register on RTDE and then uploads the control
        script on another socket; across sockets nothing orders the two, and a
        script that started while the stale command was still unread would run
        it.  A real controller hides this behind its compile time.
        """
        for hook in self._settle_hooks:
            hook()

    def start(self) -> None:
        if self._thread is not None:
            return
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="ur_sim-controller", daemon=True)
        self._thread.start()

    def stop(self, timeout: float = 2.0) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout)
            self._thread = None

    def _run(self) -> None:
        next_tick = time.monotonic()
        while not self._stop.is_set():
            try:
                self.step(self.period)
            except Exception as exc:  # the control loop outlives any fault
                self._log_fault(f"control cycle failed: {describe_error(exc)}")
            now = time.monotonic()
            for listener in self._listeners:
                try:
                    listener(now)
                except Exception as exc:  # a broken listener must not stop the controller
                    self._log_fault(f"controller listener failed: {describe_error(exc)}")
            next_tick += self.period
            delay = next_tick - time.monotonic()
            if delay > 0:
                self._stop.wait(delay)
            elif delay < -0.1:
                next_tick = time.monotonic()

    # ----- control cycle -----------------------------------------------------
    def step(self, dt: float) -> None:
        """One control cycle of ``dt`` seconds of simulated time."""
        with self.lock:
            self.time += dt
            if self.robot_mode == ROBOT_MODE_RUNNING:
                try:
                    self.arm.update(dt)
                except Exception as exc:
                    self._arm_fault(exc)
            self.joint_history.appendleft(self.arm.q())
            if self.arm.protective_stop and self.safety_mode != SAFETY_PROTECTIVE_STOP:
                self._enter_protective_stop(self.arm.protective_stop_reason or "protective stop")
            if self.program is not None and self.runtime_state == RUNTIME_PLAYING:
                self._step_program(dt)
            if self.watchdog is not None and self.runtime_state == RUNTIME_PLAYING:
                name, min_frequency = self.watchdog
                if self.time - self._watchdog_last > 1.0 / min_frequency:
                    self.log(f"RTDE watchdog on {name} expired: stopping program")
                    self.stop_program()

    def _step_program(self, dt: float) -> None:
        program = self.program
        try:
            running = program.step(self, dt)
        except Exception as exc:  # what URScript calls a runtime error
            self.fail_program(describe_error(exc))
            return
        if not running and self.program is program:
            self._end_program()

    def log(self, text: str) -> None:
        """Record a controller message (what textmsg and the log tab would show)."""
        self.messages.append(text)
        log.info("ur_sim: %s", text)

    def _log_fault(self, text: str) -> None:
        """Log a fault, at most once per :data:`FAULT_LOG_INTERVAL_S` (one that recurs every cycle)."""
        now = time.monotonic()
        if now - self._fault_log_time < FAULT_LOG_INTERVAL_S:
            self._faults_suppressed += 1
            return
        suppressed = f" ({self._faults_suppressed} more since the last report)" if self._faults_suppressed else ""
        self._fault_log_time, self._faults_suppressed = now, 0
        self.messages.append(text)
        log.error("ur_sim: %s%s", text, suppressed)

    def _arm_fault(self, exc: BaseException) -> None:
        """The arm model raised: halt it with a latched protective stop, as a real arm's fault would."""
        reason = f"arm fault: {describe_error(exc)}"
        self._log_fault(reason)
        try:
            self.arm.trigger_protective_stop(reason)
        except Exception:  # the stop below still pauses the program and refuses motion
            pass
        if self.safety_mode != SAFETY_PROTECTIVE_STOP:
            self._enter_protective_stop(reason)

    def record_runtime_error(self, program_name: str, reason: str) -> None:
        """Remember (``last_runtime_error``) and log a program's runtime or compile error."""
        text = f"{program_name}: {reason}"[:MAX_ERROR_CHARS]
        with self.lock:
            self.last_runtime_error = text
            self.runtime_errors += 1
            self.messages.append(f"runtime error in {text}")
        log.warning("ur_sim: runtime error in %s", text)

    # ----- programs ----------------------------------------------------------
    def play_program(self, program: Program) -> bool:
        """Stop whatever runs and start ``program``; False when the robot cannot run programs."""
        with self.lock:
            if self.program is not None:
                self.stop_program()
            self.loaded_program_name = program.name
            if self.robot_mode != ROBOT_MODE_RUNNING or self.safety_mode != SAFETY_NORMAL:
                self.log(f"cannot start {program.name}: robot is not ready")
                return False
            self.program = program
            self.runtime_state = RUNTIME_PLAYING
            self.watchdog = None
            try:
                program.start(self)
            except Exception as exc:
                self.fail_program(describe_error(exc))
                return False
            return True

    def fail_program(self, reason: str) -> None:
        """End the running program with a runtime error, as a URScript runtime exception does.

        The arm decelerates, the runtime state goes to STOPPED (RTDE ``runtime_state``,
        dashboard ``programState``) and ``reason`` stays in ``last_runtime_error``.
        """
        with self.lock:
            name = self.program.name if self.program is not None else self.loaded_program_name
            self.record_runtime_error(name, reason)
            self.stop_program()

    def stop_program(self) -> None:
        with self.lock:
            if self.program is not None:
                self._stop_arm()
            self.program = None
            self.watchdog = None
            self.runtime_state = RUNTIME_STOPPED

    def pause_program(self) -> bool:
        with self.lock:
            if self.program is None:
                return False
            self._stop_arm()
            self.runtime_state = RUNTIME_PAUSED
            return True

    def resume_program(self) -> bool:
        with self.lock:
            if self.program is None or self.runtime_state != RUNTIME_PAUSED:
                return False
            if self.safety_mode != SAFETY_NORMAL or self.robot_mode != ROBOT_MODE_RUNNING:
                return False
            self.runtime_state = RUNTIME_PLAYING
            return True

    def _stop_arm(self) -> None:
        try:
            self.arm.stop(PROGRAM_STOP_DECELERATION)
        except Exception as exc:
            self._arm_fault(exc)

    def _end_program(self) -> None:
        self.log(f"program {self.program.name if self.program else ''} finished")
        self.program = None
        self.watchdog = None
        self.runtime_state = RUNTIME_STOPPED

    # ----- safety ------------------------------------------------------------
    def trigger_protective_stop(self, reason: str) -> None:
        with self.lock:
            self.arm.trigger_protective_stop(reason)
            self._enter_protective_stop(reason)

    def _enter_protective_stop(self, reason: str) -> None:
        self.safety_mode = SAFETY_PROTECTIVE_STOP
        self.protective_stop_time = self.time
        self.log(f"protective stop: {reason}")
        if self.program is not None:
            self.runtime_state = RUNTIME_PAUSED

    def unlock_protective_stop(self) -> str:
        """Dashboard ``unlock protective stop``; returns the controller's reply line."""
        with self.lock:
            if self.safety_mode != SAFETY_PROTECTIVE_STOP:
                return "Protective stop releasing"
            if self.time - (self.protective_stop_time or 0.0) < self.unlock_delay_s:
                return (
                    f"Cannot unlock protective stop until {self.unlock_delay_s:g}s after occurrence. "
                    "Always inspect cause of protective stop before unlocking"
                )
            self.arm.clear_protective_stop()
            self.safety_mode = SAFETY_NORMAL
            self.protective_stop_time = None
            return "Protective stop releasing"

    def safety_status_bits(self) -> int:
        if self.safety_mode == SAFETY_NORMAL:
            return 1 << SAFETY_BIT_NORMAL
        if self.safety_mode == SAFETY_PROTECTIVE_STOP:
            return (1 << SAFETY_BIT_PROTECTIVE_STOPPED) | (1 << SAFETY_BIT_STOPPED_DUE_TO_SAFETY)
        return 1 << SAFETY_BIT_STOPPED_DUE_TO_SAFETY

    def robot_status_bits(self) -> int:
        bits = 0
        if self.robot_mode >= ROBOT_MODE_IDLE:
            bits |= 1 << ROBOT_STATUS_POWER_ON
        if self.runtime_state == RUNTIME_PLAYING:
            bits |= 1 << ROBOT_STATUS_PROGRAM_RUNNING
        return bits

    # ----- power -------------------------------------------------------------
    def power_on(self) -> None:
        with self.lock:
            if self.robot_mode < ROBOT_MODE_IDLE:
                self.robot_mode = ROBOT_MODE_IDLE

    def power_off(self) -> None:
        with self.lock:
            self.stop_program()
            self.robot_mode = ROBOT_MODE_POWER_OFF

    def brake_release(self) -> None:
        with self.lock:
            if self.robot_mode >= ROBOT_MODE_IDLE:
                self.robot_mode = ROBOT_MODE_RUNNING

    # ----- RTDE inputs -------------------------------------------------------
    def set_watchdog(self, register_name: str, min_frequency: float) -> None:
        with self.lock:
            if min_frequency > 0:
                self.watchdog = (register_name, float(min_frequency))
                self._watchdog_last = self.time
            else:
                self.watchdog = None

    def write_inputs(self, names: Sequence[str], values: Sequence) -> None:
        """Apply one RTDE input data package (:func:`~.rtde_inputs.apply_inputs`); it feeds the watchdog."""
        with self.lock:
            fields = dict(zip(names, values, strict=False))
            apply_inputs(self, fields)
            if self.watchdog is not None and self.watchdog[0] in fields:
                self._watchdog_last = self.time

    # ----- RTDE outputs ------------------------------------------------------
    def read_outputs(self, names: Sequence[str]) -> list:
        """Current values of RTDE output fields (call with the lock held)."""
        return [self._getters[name]() for name in names]

    def tcp_force(self) -> list[float]:
        raw = self.external_force_torque if self.external_ft_enabled else self.arm.tcp_force()
        return [f - z for f, z in zip(raw, self.ft_zero, strict=True)]
