"""The deploy loop: the paper's controller on a robot, the simulated twin or the ur-sim controller.

One push move (Section III.C's robot abstraction, as :mod:`mjx_push.trial`
plays it)::

    move to the commanded pose -> tap forward (10 mm) -> grab the camera frame at
    the forward end -> back off (5 mm) -> preprocess the frame exactly as the
    training images were (the checkpoint's PreprocessParams, OpenCV path) ->
    CNN -> contact pose ^F p_S -> jitted control.step(gains, state, ^B T_S, contact,
    ^B T_T) -> next command

:func:`run_deploy` is that loop as library code. It takes a
:class:`~mjx_push.hardware.robot.Robot` (``UR5``, ``SimRobot``, anything),
a frame source (``latest(timeout_s, newer_than) -> (frame, t)``: the real
``TacTipCamera``, the twin's ``SimTacTip``, the ur-sim ``UrSimTacTip``), the
gains, a perception (:class:`~mjx_push.hardware.perceivers.CNNPerception` or, in
simulation only, :class:`~mjx_push.hardware.perceivers.OraclePerception`), the
start and target poses in the work frame, the safety limits and a
:class:`~mjx_push.hardware.runlog.RunLog`. Every command goes through
:class:`~mjx_push.hardware.safety.SafeRobot`; the code path is the same for the
simulated twin, ur-sim and a real UR5: only the Robot and camera objects differ.
Its settings, outcome and exit codes are in :mod:`mjx_push.hardware.deploy_config`;
the command line is :mod:`mjx_push.hardware.deploy_cli`.
"""

from __future__ import annotations

import dataclasses
import datetime
import time
from collections.abc import Callable

import numpy as np

from mjx_push import control, schedule
from mjx_push.hardware.camera import CameraError
from mjx_push.hardware.config import SafetyLimits
from mjx_push.hardware.deploy_config import EXIT_CODES, DeployConfig, DeployResult
from mjx_push.hardware.push_control import (
    approach_targets,
    controller_step,
    hold_work_height,
    resolve_work_frame,
    target_offset,
    work_pose,
)
from mjx_push.hardware.robot import ProtectiveStop, Robot, RobotDisconnected, RobotError, pose_to_matrix_np
from mjx_push.hardware.safety import (
    FrameTimeout,
    LostContact,
    LostContactMonitor,
    SafeRobot,
    SafetyViolation,
    check_command,
    check_frame_age,
)
from mjx_push.tactile.preprocess import preprocess_cv

#: The stops the loop knows after SafetyViolation and Ctrl-C, in the order they are tested (the robot is stopped
#: first): error type, status, message (``{e}``: the error).
_KNOWN_STOPS = (
    (LostContact, "lost_contact", "SAFETY STOP: lost contact: {e}; robot stopped"),
    (FrameTimeout, "camera", "SAFETY STOP: camera frame timeout: {e}; robot stopped"),
    (ProtectiveStop, "protective_stop", "SAFETY STOP: protective stop: {e}"),
    (RobotDisconnected, "disconnected", "SAFETY STOP: robot disconnected: {e}"),
    (RobotError, "robot_error", "SAFETY STOP: robot error: {e}; robot stopped"),
    (CameraError, "camera", "SAFETY STOP: camera failed: {e}; robot stopped"),
)


def _sim_info(info: dict | None, T_target, work_frame) -> dict | None:
    """The simulation's ground truth for a move's record (object pose, true contact, object-target distance)."""
    if not info or "T_base_object" not in info:
        return None
    T_BO = np.asarray(info["T_base_object"], np.float64)
    W = np.asarray(work_frame, np.float64)
    o_w = W[:3, :3].T @ (T_BO[:3, 3] - W[:3, 3])
    t_w = W[:3, :3].T @ (np.asarray(T_target)[:3, 3] - W[:3, 3])
    return {
        "T_base_object": T_BO,
        "contact": info.get("contact"),
        "object_w_mm": o_w,
        "object_target_yz_mm": float(np.linalg.norm(o_w[1:] - t_w[1:])),
    }


def _stop_quietly(robot: Robot) -> str | None:
    try:
        robot.stop()
        return None
    except Exception as e:  # the original failure says more than a failed stop
        return f"{type(e).__name__}: {e}"


def _known_stop(e: BaseException, robot: Robot) -> tuple[str, str] | None:
    """``(status, message)`` of a stop the loop knows, with the robot stopped; None for any other error."""
    if isinstance(e, SafetyViolation):  # SafeRobot has stopped the robot; the command never reached it
        return "safety_refusal", f"SAFETY STOP: command refused ({e.limit}): {e}; robot stopped"
    if isinstance(e, KeyboardInterrupt):
        failed = _stop_quietly(robot)  # stopL before anything else
        why = f" (stop failed: {failed})" if failed else ""
        return "interrupted", f"interrupted (Ctrl-C): robot stopped{why}"
    for kind, status, message in _KNOWN_STOPS:
        if isinstance(e, kind):
            _stop_quietly(robot)
            return status, message.format(e=e)
    return None


def _core_meta(gains, perception, start_w, target_w, T_start, T_target, limits, config, work_frame) -> dict:
    return {
        "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M:%S UTC"),
        "gains": gains.to_dict(),
        "start_w": list(start_w),
        "target_w": list(target_w),
        "T_base_start": T_start,
        "T_base_target": T_target,
        "work_frame": np.asarray(work_frame, np.float64),
        "limits": dataclasses.asdict(limits),
        "deploy": dataclasses.asdict(config),
        "perception": perception.describe(),
    }


class _PushRun:
    """One run of :func:`run_deploy`: its poses, safety wrapper and contact monitor, and what its summary reports."""

    def __init__(self, robot, camera, gains, perception, start_w, target_w, limits, log, config, work_frame, say):
        self.camera, self.gains, self.perception, self.log, self.config = camera, gains, perception, log, config
        self.target_w, self.say = target_w, say
        self.W = resolve_work_frame(work_frame)
        self.T_start = self.W @ pose_to_matrix_np(start_w)
        self.T_target = self.W @ pose_to_matrix_np(target_w)
        self.safe = SafeRobot(robot, limits, self.W)
        self.monitor = LostContactMonitor(config.min_depth_mm, config.max_depth_mm, config.lost_contact_moves)
        self.stop_radius = float(np.asarray(gains.stop_radius))
        self.t_run = time.monotonic()
        self.moves, self.distance, self.y = 0, None, None

    def finish(self, status: str, message: str) -> DeployResult:
        """The run's result, written to the log's summary."""
        res = DeployResult(
            status,
            EXIT_CODES[status],
            message,
            self.moves,
            self.distance,
            self.y,
            time.monotonic() - self.t_run,
            None if self.log is None else str(self.log.path),
        )
        if self.log is not None:
            self.log.finish(dataclasses.asdict(res))
        return res

    def push(self) -> DeployResult:
        """Approach the start pose, then push until the target is reached or ``max_moves`` have run."""
        for T in approach_targets(self.T_start, self.config, self.W):
            self.safe.approach(T)
        self.say(
            f"at the start pose {work_pose(self.safe.sensor_pose(), self.W)} (work frame); "
            f"pushing to {list(self.target_w)}"
        )
        ctrl, T_cmd = control.init_state(), self.T_start
        for k in range(self.config.max_moves):
            step = self.move(k, ctrl, T_cmd)
            if isinstance(step, DeployResult):
                return step
            ctrl, T_cmd = step
        return self.finish(
            "max_moves",
            f"stopped after {self.config.max_moves} moves (max moves) without "
            f"reaching the target: distance {self.distance:.1f} mm",
        )

    def tap(self) -> tuple[np.ndarray, dict]:
        """Tap, grabbing the first camera frame taken after the tip arrived forward: ``(T_fwd, shot)``."""
        shot: dict = {}

        def grab(T_fwd):
            t_arrive = time.monotonic()
            frame, t_frame = self.camera.latest(timeout_s=self.config.frame_timeout_s, newer_than=t_arrive)
            check_frame_age(t_frame, self.config.max_frame_age_s)
            shot.update(
                frame=frame,
                t_frame=t_frame,
                t_arrive=t_arrive,
                info=getattr(self.camera, "last_info", None),
                t_grabbed=time.monotonic(),
            )

        T_fwd = self.safe.tap(self.config.tap_forward_mm, self.config.tap_back_mm, on_contact=grab)
        return T_fwd, shot

    def move(self, k: int, ctrl, T_cmd):
        """Push move ``k`` to ``T_cmd``, logged: the next ``(controller state, command)``, or the result."""
        t0 = time.monotonic()
        if k > 0:
            self.safe.move_to(T_cmd)
        t1 = time.monotonic()
        T_fwd, shot = self.tap()
        t2 = time.monotonic()
        image = preprocess_cv(shot["frame"], self.perception.params)
        t3 = time.monotonic()
        pred = self.perception(image)
        t4 = time.monotonic()
        T_back = self.safe.sensor_pose()
        dist, y = target_offset(T_back, self.T_target)
        self.distance, self.y = dist, y
        rec = {
            "move": k,
            "prediction": pred,
            "sensor_contact": T_fwd,
            "sensor": T_back,
            "sensor_w": work_pose(T_back, self.W),
            "distance_mm": dist,
            "y_targ_mm": y,
            "frame_age_s": shot["t_grabbed"] - shot["t_frame"],
            "command": None,
            "event": None,
            "sim": _sim_info(shot["info"], self.T_target, self.W),
        }
        timings = {"move": t1 - t0, "tap": t2 - t1, "preprocess": t3 - t2, "perception": t4 - t3}

        def write(event=None):
            rec["event"] = event
            rec["timings_s"] = dict(timings, total=time.monotonic() - t0)
            if self.log is not None:
                self.log.move(rec, shot["frame"], image)
            self.moves = k + 1

        if dist < self.stop_radius:
            write("reached")
            return self.finish(
                "reached",
                f"reached the target in {k + 1} moves: distance {dist:.1f} mm "
                f"< stop radius {self.stop_radius:g} mm, y_targ {y:.2f} mm",
            )
        try:
            self.monitor.update(pred[0])
        except LostContact:
            write("lost_contact")
            raise
        t5 = time.monotonic()
        ctrl, out, T_cmd = controller_step(self.gains, ctrl, T_back, pred, self.T_target)
        if self.config.hold_height:
            T_cmd = hold_work_height(T_cmd, self.T_start, self.W)
        timings["control"] = time.monotonic() - t5
        rec.update(
            command=T_cmd,
            command_w=work_pose(T_cmd, self.W),
            bearing_deg=float(out.bearing),
            aligning=bool(out.aligning),
            align_mm=float(out.align),
            servo_error=np.asarray(out.error),
        )
        write()
        self.say(
            f"move {k + 1}: distance {dist:6.1f} mm, contact z {pred[0]:.2f} mm alpha {pred[1]:+.2f} "
            f"beta {pred[2]:+.2f} deg, bearing {float(out.bearing):+.2f} deg ({time.monotonic() - t0:.2f} s)"
        )
        return ctrl, T_cmd


def run_deploy(
    robot: Robot,
    camera,
    gains,
    perception,
    start_w,
    target_w,
    limits: SafetyLimits,
    log=None,
    config: DeployConfig = DeployConfig(),
    work_frame=None,
    meta: dict | None = None,
    say: Callable[[str], None] | None = None,
) -> DeployResult:
    """Push from ``start_w`` to ``target_w`` (work frame, mm / deg) on ``robot``, logging every move to ``log``.

    ``robot`` is wrapped in :class:`SafeRobot` with ``limits`` (a refused
    command stops the robot and never reaches it). First the sensor
    approaches the start pose (from above, see :class:`DeployConfig`), then
    up to ``config.max_moves`` push moves run. Never raises for the stops it
    knows (safety refusal, lost contact, camera, protective stop,
    disconnection, Ctrl-C): the robot is stopped (``stop()``, i.e. ``stopL``,
    first thing on Ctrl-C), the run log gets its summary, and the
    :class:`DeployResult` carries the status, exit code and message. The caller
    owns (and closes) ``robot`` and ``camera``. ``say`` receives one line per
    move (default: silent).
    """
    run = _PushRun(
        robot, camera, gains, perception, start_w, target_w, limits, log, config, work_frame, say or (lambda msg: None)
    )
    if log is not None:
        log.start(
            dict(
                meta or {},
                **_core_meta(gains, perception, start_w, target_w, run.T_start, run.T_target, limits, config, run.W),
            )
        )
    try:
        return run.push()
    except (Exception, KeyboardInterrupt) as e:
        known = _known_stop(e, robot)
        if known is not None:
            return run.finish(*known)
        _stop_quietly(robot)
        if log is not None:
            log.finish({"status": "crashed", "message": f"{type(e).__name__}: {e}", "moves": run.moves})
        raise


def _say_approach(safe: SafeRobot, T_now, T_start, config: DeployConfig, W, say) -> None:
    """Plan the approach from ``T_now`` to the start as :meth:`SafeRobot.approach` would, printing each step."""
    T_from, n = T_now, 0
    for T_goal in approach_targets(T_start, config, W):
        for T in safe.plan_approach(T_goal, T_from=T_from):
            n += 1
            step = float(np.linalg.norm(T[:3, 3] - T_from[:3, 3]))
            say(f"  approach step {n}: to {work_pose(T, W)} ({step:.1f} mm)")
            T_from = T
    say(f"  approach: {n} steps, all within the safety limits")


def dry_run(
    robot: Robot,
    camera,
    gains,
    perception,
    start_w,
    target_w,
    limits: SafetyLimits,
    config: DeployConfig = DeployConfig(),
    work_frame=None,
    say: Callable[[str], None] = print,
) -> DeployResult:
    """Print what a run would do, moving nothing: the checked approach steps and the first push command.

    Reads the robot's pose and one camera frame (checking the camera, the
    preprocessing and the perception), plans the approach to the start pose
    with the same checks :meth:`SafeRobot.approach` applies, and computes the
    first push move the controller would command at the start pose if the
    contact were at the gains' reference contact pose (no tactile feedback
    exists before the first tap). Never calls ``move_to``, ``tap`` or ``stop``.
    """
    W = resolve_work_frame(work_frame)
    T_start = W @ pose_to_matrix_np(start_w)
    T_target = W @ pose_to_matrix_np(target_w)
    safe = SafeRobot(robot, limits, W)
    t0 = time.monotonic()
    try:
        T_now = robot.sensor_pose()
        say(f"dry run (nothing moves): sensor now at {work_pose(T_now, W)} (work frame, mm / deg)")
        _say_approach(safe, T_now, T_start, config, W, say)
        frame, t = camera.latest(timeout_s=config.frame_timeout_s)
        pred = perception(preprocess_cv(frame, perception.params))
        say(
            f"  camera frame {np.asarray(frame).shape}, perception ({perception.kind}) now: z {pred[0]:.2f} mm, "
            f"alpha {pred[1]:+.2f} deg, beta {pred[2]:+.2f} deg (the tip is not at the start yet)"
        )
        ref = np.asarray(schedule.reference_contact(gains), np.float64)[2:5]
        _, out, T_cmd = controller_step(gains, control.init_state(), T_start, ref, T_target)
        if config.hold_height:
            T_cmd = hold_work_height(T_cmd, T_start, W)
        check_command(T_start, T_cmd, limits, W)
        dist, _ = target_offset(T_start, T_target)
        say(
            f"  first push move (contact at the reference pose): to {work_pose(T_cmd, W)}, "
            f"bearing {float(out.bearing):+.2f} deg, target {dist:.1f} mm away: within the safety limits"
        )
        say(
            f"  then up to {config.max_moves} moves of tap {config.tap_forward_mm:g} mm / back "
            f"{config.tap_back_mm:g} mm until the target is within {float(np.asarray(gains.stop_radius)):g} mm"
        )
        return DeployResult("dry_run", 0, "dry run: nothing was moved", 0, dist, None, time.monotonic() - t0)
    except SafetyViolation as e:
        return DeployResult(
            "safety_refusal",
            EXIT_CODES["safety_refusal"],
            f"dry run: the plan is refused ({e.limit}): {e}",
            0,
            duration_s=time.monotonic() - t0,
        )
    except FrameTimeout as e:
        return DeployResult(
            "camera", EXIT_CODES["camera"], f"dry run: camera frame timeout: {e}", 0, duration_s=time.monotonic() - t0
        )
