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
gains, a perception (:class:`CNNPerception` or, in simulation only,
:class:`OraclePerception`), the start and target poses in the work frame, the
safety limits and a :class:`~mjx_push.hardware.runlog.RunLog`. Every command
goes through :class:`~mjx_push.hardware.safety.SafeRobot`; the code path is the
same for the simulated twin, ur-sim and a real UR5: only the Robot and camera
objects differ.

Exit codes (:data:`EXIT_CODES`): 0 reached the target, 1 stopped after
``max_moves`` without reaching it, 2 bad usage/configuration, 3 safety
refusal, 4 lost contact, 5 camera (no frame in time, or failed), 6 protective
stop, 7 robot disconnected or failed, 130 Ctrl-C.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import hashlib
import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from mjx_push.hardware.config import ConfigError, RobotConfig, SafetyLimits
from mjx_push.hardware.robot import ProtectiveStop, Robot, RobotDisconnected, RobotError, inverse_np, pose_to_matrix_np
from mjx_push.hardware.safety import (
    FrameTimeout,
    LostContact,
    LostContactMonitor,
    SafeRobot,
    SafetyViolation,
    check_command,
    check_frame_age,
)

EXIT_CODES = {
    "reached": 0,
    "dry_run": 0,
    "max_moves": 1,
    "usage": 2,
    "safety_refusal": 3,
    "lost_contact": 4,
    "camera": 5,
    "protective_stop": 6,
    "disconnected": 7,
    "robot_error": 7,
    "interrupted": 130,
}

#: Paper's start 1 and target (work frame, mm / deg).
DEFAULT_START = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
DEFAULT_TARGET = (0.0, 200.0, 400.0, 0.0, 0.0, 0.0)


# --- configuration ------------------------------------------------------------------


@dataclass(frozen=True)
class DeployConfig:
    """Settings of the push loop (mm, s).

    ``max_moves``: push moves before giving up. ``tap_forward_mm`` /
    ``tap_back_mm``: the tap (paper: 10 / 5). ``frame_timeout_s``: how long to
    wait for a camera frame taken after the tap arrived. ``max_frame_age_s``:
    oldest acceptable frame (from its capture stamp to its use).
    ``min_depth_mm`` / ``max_depth_mm`` / ``lost_contact_moves``: the perceived
    depth must lie in the range; that many moves in a row outside it is lost
    contact. ``approach_lift_mm``: the sensor first goes this far above the
    start pose (along the work x axis, the surface normal), then down onto it,
    so it never sweeps across the object; 0 goes straight to the start.
    ``hold_height``: every command keeps the start's height along the work x axis (the planar surface's
    normal), the simulator's known-surface assumption (``TrialConfig.follow_surface``,
    :mod:`mjx_push.surface_follow`) for the flat surface the robot pushes on; False leaves the height to
    the tactile servo.
    """

    max_moves: int = 250
    tap_forward_mm: float = 10.0
    tap_back_mm: float = 5.0
    frame_timeout_s: float = 1.0
    max_frame_age_s: float = 0.5
    min_depth_mm: float = 0.5
    max_depth_mm: float = 6.0
    lost_contact_moves: int = 3
    approach_lift_mm: float = 40.0
    hold_height: bool = True

    def __post_init__(self):
        def need(ok, field, allowed):
            if not ok:
                raise ConfigError(f"deploy.{field}: expected {allowed}, got {getattr(self, field)!r}")

        for f in ("max_moves", "lost_contact_moves"):
            v = getattr(self, f)
            need(isinstance(v, int) and not isinstance(v, bool) and v >= 1, f, "an integer >= 1")
        for f in ("tap_forward_mm", "tap_back_mm", "approach_lift_mm", "min_depth_mm"):
            v = getattr(self, f)
            need(isinstance(v, (int, float)) and math.isfinite(v) and v >= 0, f, "a finite number >= 0")
        for f in ("frame_timeout_s", "max_frame_age_s", "max_depth_mm"):
            v = getattr(self, f)
            need(isinstance(v, (int, float)) and math.isfinite(v) and v > 0, f, "a finite number > 0")
        need(self.min_depth_mm < self.max_depth_mm, "min_depth_mm", f"< max_depth_mm ({self.max_depth_mm})")
        need(isinstance(self.hold_height, bool), "hold_height", "true or false")


@dataclass(frozen=True)
class DeployResult:
    """How a deploy run ended. ``status`` is a key of :data:`EXIT_CODES`."""

    status: str
    exit_code: int
    message: str
    moves: int
    distance_mm: Optional[float] = None
    y_targ_mm: Optional[float] = None
    duration_s: float = 0.0
    log_path: Optional[str] = None


# --- perception -----------------------------------------------------------------------


def checkpoint_digest(directory) -> str:
    """SHA-256 over a checkpoint directory's weights and config (file names and bytes, sorted)."""
    h = hashlib.sha256()
    root = Path(directory)
    for f in sorted(p for p in root.rglob("*") if p.is_file()):
        rel = f.relative_to(root).as_posix()
        if rel in ("report.md", "curves.png") or rel.endswith(".png"):
            continue
        h.update(rel.encode() + b"\0")
        h.update(f.read_bytes())
    return h.hexdigest()


_CNN_CACHE: dict = {}


class CNNPerception:
    """The pose CNN of a checkpoint (default: the shipped one) on preprocessed frames.

    ``params`` is the checkpoint's :class:`~mjx_push.tactile.preprocess.PreprocessParams`
    (the preprocessing its training images had); ``__call__(image)`` runs the
    jitted ``cnn.predict`` and returns ``(z mm, alpha deg, beta deg)``.
    """

    kind = "cnn"

    def __init__(self, checkpoint=None):
        import jax

        from mjx_push.tactile import cnn, pipeline
        from mjx_push.tactile import preprocess as pre
        from mjx_push.tactile.train import load_checkpoint

        self.checkpoint = os.path.abspath(checkpoint or pipeline.DEFAULT_CHECKPOINT)
        if not os.path.isfile(os.path.join(self.checkpoint, "config.json")):
            raise FileNotFoundError(f"--checkpoint: no config.json in {self.checkpoint} "
                                    "(expected a train-tactile output directory)")
        self.digest = checkpoint_digest(self.checkpoint)
        key = (self.checkpoint, self.digest)
        if key not in _CNN_CACHE:  # one load and one compile per checkpoint and process
            graphdef, state, meta = load_checkpoint(self.checkpoint)
            _CNN_CACHE[key] = (state, meta, jax.jit(lambda st, x: cnn.predict(graphdef, st, x)))
        self._state, self.meta, self._fn = _CNN_CACHE[key]
        self.params = pre.PreprocessParams.from_dict(self.meta["preprocess"])
        self.render_cfg = pipeline.configs_from_meta(self.meta)[0] if "render" in self.meta else None

    def __call__(self, image) -> np.ndarray:
        import jax.numpy as jnp

        return np.asarray(self._fn(self._state, jnp.asarray(image, jnp.float32)), np.float64)

    def warm_up(self) -> None:
        """Compile the CNN (the first call is slow) before the robot moves."""
        self(np.zeros((self.params.size, self.params.size), np.float32))

    def describe(self) -> dict:
        return {"kind": self.kind, "checkpoint": self.checkpoint, "sha256": self.digest,
                "preprocess": self.params.to_dict()}


class OraclePerception:
    """Simulation only: the true contact pose of the frame (``camera.last_info['contact']``) plus the paper's CNN error.

    For fast tests and as the reference the CNN is judged against; the frame is
    still read, preprocessed and logged, but not looked at. Gaussian noise with
    sd = the paper's test MAE x sqrt(pi/2) x ``noise_scale``.
    """

    kind = "oracle"

    def __init__(self, camera, params=None, noise_scale: float = 1.0, seed: int = 0):
        from mjx_push import perception
        from mjx_push.tactile import preprocess as pre

        self.camera = camera
        self.params = params or pre.PreprocessParams()
        self.sd = np.asarray(perception.PAPER_CNN_MAE, np.float64) * perception.MAE_TO_SD * float(noise_scale)
        self.seed = int(seed)
        self._rng = np.random.default_rng(seed)

    def __call__(self, image) -> np.ndarray:
        info = getattr(self.camera, "last_info", None)
        if not info or "contact" not in info:
            raise RuntimeError("oracle perception needs a simulated camera (its last_info['contact'])")
        c = np.asarray(info["contact"], np.float64)
        return c[2:5] + self._rng.normal(size=3) * self.sd

    def warm_up(self) -> None:
        pass

    def describe(self) -> dict:
        return {"kind": self.kind, "noise_sd": self.sd.tolist(), "seed": self.seed, "preprocess": self.params.to_dict()}


# --- the loop -------------------------------------------------------------------------

_JIT: dict = {}


def _jitted():
    """``(step, scheduled step, target_offset)``: the controller's steps (plain gains, a gain schedule) and the
    stop test, jitted once per process."""
    if not _JIT:
        import jax

        from mjx_push import control, schedule

        _JIT["step"] = jax.jit(control.step)
        _JIT["scheduled"] = jax.jit(schedule.scheduled_step)
        _JIT["offset"] = jax.jit(control.target_offset)
    return _JIT["step"], _JIT["scheduled"], _JIT["offset"]


def controller_step(gains, state, T_base_sensor, prediction, T_base_target):
    """One jitted ``control.step`` from a perceived ``(z, alpha, beta)``; returns ``(state, out, T_cmd float64)``.

    ``gains``: a ``control.Gains`` or a ``ScheduledGains`` (then ``schedule.scheduled_step``, as in the simulator).
    The same call in :func:`run_deploy` and in ``mjx-push replay`` (float32, as in the simulator).
    """
    import jax.numpy as jnp

    from mjx_push import schedule

    plain, scheduled, _ = _jitted()
    step = scheduled if schedule.is_scheduled(gains) else plain
    z, a, b = (float(v) for v in prediction)
    contact = jnp.asarray([0.0, 0.0, z, a, b, 0.0], jnp.float32)
    state, out = step(gains, state, jnp.asarray(T_base_sensor, jnp.float32), contact,
                      jnp.asarray(T_base_target, jnp.float32))
    return state, out, np.asarray(out.matrix, np.float64)


def hold_work_height(T_cmd, T_start, work_frame) -> np.ndarray:
    """``T_cmd`` moved along the work x axis (the surface normal) to the height of ``T_start`` (base frame, mm)."""
    n = np.asarray(work_frame, np.float64)[:3, 0]
    T = np.array(T_cmd, np.float64)
    T[:3, 3] += float((np.asarray(T_start, np.float64)[:3, 3] - T[:3, 3]) @ n) * n
    return T


def warm_up_controller(gains) -> None:
    """Compile the controller step and the stop test (the first calls are slow) before the robot moves."""
    from mjx_push import control, schedule

    T = np.eye(4)
    controller_step(gains, control.init_state(), T, np.asarray(schedule.reference_contact(gains))[2:5], T)
    target_offset(T, T)


def target_offset(T_base_sensor, T_base_target) -> tuple[float, float]:
    """``(distance, y_targ)`` (mm) as ``control.target_offset`` computes them (jitted, float32)."""
    import jax.numpy as jnp

    _, _, offset = _jitted()
    d, y = offset(jnp.asarray(T_base_sensor, jnp.float32), jnp.asarray(T_base_target, jnp.float32))
    return float(d), float(y)


def work_pose(T_base, work_frame) -> list[float]:
    """A base-frame transform as a work-frame pose (mm, deg), for messages and logs."""
    import jax.numpy as jnp

    from mjx_push import geometry

    T_w = inverse_np(work_frame) @ np.asarray(T_base, np.float64)
    return [round(float(v), 4) for v in np.asarray(geometry.matrix_to_pose(jnp.asarray(T_w, jnp.float32)))]


def _work_frame(work_frame=None) -> np.ndarray:
    """^B T_W (4x4, mm): ``work_frame``, or the paper's when None."""
    from mjx_push import frames

    return np.asarray(pose_to_matrix_np(frames.WORK_FRAME_POSE) if work_frame is None else work_frame, np.float64)


def _lifted(T, lift_mm, work_frame) -> np.ndarray:
    T = np.asarray(T, np.float64).copy()
    T[:3, 3] += float(lift_mm) * np.asarray(work_frame, np.float64)[:3, 0]
    return T


def _approach_targets(T_start, config: DeployConfig, work_frame) -> list[np.ndarray]:
    if config.approach_lift_mm > 0:
        return [_lifted(T_start, config.approach_lift_mm, work_frame), np.asarray(T_start, np.float64)]
    return [np.asarray(T_start, np.float64)]


def _sim_info(info: dict | None, T_target, work_frame) -> dict | None:
    """The simulation's ground truth for a move's record (object pose, true contact, object-target distance)."""
    if not info or "T_base_object" not in info:
        return None
    T_BO = np.asarray(info["T_base_object"], np.float64)
    W = np.asarray(work_frame, np.float64)
    o_w = W[:3, :3].T @ (T_BO[:3, 3] - W[:3, 3])
    t_w = W[:3, :3].T @ (np.asarray(T_target)[:3, 3] - W[:3, 3])
    return {"T_base_object": T_BO, "contact": info.get("contact"),
            "object_w_mm": o_w, "object_target_yz_mm": float(np.linalg.norm(o_w[1:] - t_w[1:]))}


def _stop_quietly(robot: Robot) -> Optional[str]:
    try:
        robot.stop()
        return None
    except Exception as e:  # the original failure says more than a failed stop
        return f"{type(e).__name__}: {e}"


def _core_meta(gains, perception, start_w, target_w, T_start, T_target, limits, config, work_frame) -> dict:
    return {
        "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M:%S UTC"),
        "gains": gains.to_dict(),
        "start_w": list(start_w), "target_w": list(target_w),
        "T_base_start": T_start, "T_base_target": T_target, "work_frame": np.asarray(work_frame, np.float64),
        "limits": dataclasses.asdict(limits), "deploy": dataclasses.asdict(config),
        "perception": perception.describe(),
    }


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
    meta: Optional[dict] = None,
    say: Optional[Callable[[str], None]] = None,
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
    from mjx_push import control
    from mjx_push.tactile.preprocess import preprocess_cv

    say = say or (lambda msg: None)
    W = _work_frame(work_frame)
    T_start = W @ pose_to_matrix_np(start_w)
    T_target = W @ pose_to_matrix_np(target_w)
    safe = SafeRobot(robot, limits, W)
    monitor = LostContactMonitor(config.min_depth_mm, config.max_depth_mm, config.lost_contact_moves)
    stop_radius = float(np.asarray(gains.stop_radius))
    t_run = time.monotonic()
    state = {"moves": 0, "distance": None, "y": None}
    if log is not None:
        log.start(dict(meta or {}, **_core_meta(gains, perception, start_w, target_w, T_start, T_target, limits,
                                                config, W)))

    def finish(status: str, message: str) -> DeployResult:
        res = DeployResult(status, EXIT_CODES[status], message, state["moves"], state["distance"], state["y"],
                           time.monotonic() - t_run, None if log is None else str(log.path))
        if log is not None:
            log.finish(dataclasses.asdict(res))
        return res

    try:
        for T in _approach_targets(T_start, config, W):
            safe.approach(T)
        say(f"at the start pose {work_pose(safe.sensor_pose(), W)} (work frame); pushing to {list(target_w)}")
        ctrl = control.init_state()
        T_cmd = T_start
        for k in range(config.max_moves):
            t0 = time.monotonic()
            if k > 0:
                safe.move_to(T_cmd)
            t1 = time.monotonic()
            shot: dict = {}

            def grab(T_fwd):
                t_arrive = time.monotonic()
                frame, t_frame = camera.latest(timeout_s=config.frame_timeout_s, newer_than=t_arrive)
                check_frame_age(t_frame, config.max_frame_age_s)
                shot.update(frame=frame, t_frame=t_frame, t_arrive=t_arrive,
                            info=getattr(camera, "last_info", None), t_grabbed=time.monotonic())

            T_fwd = safe.tap(config.tap_forward_mm, config.tap_back_mm, on_contact=grab)
            t2 = time.monotonic()
            image = preprocess_cv(shot["frame"], perception.params)
            t3 = time.monotonic()
            pred = perception(image)
            t4 = time.monotonic()
            T_back = safe.sensor_pose()
            dist, y = target_offset(T_back, T_target)
            state.update(distance=dist, y=y)
            rec = {
                "move": k, "prediction": pred, "sensor_contact": T_fwd, "sensor": T_back,
                "sensor_w": work_pose(T_back, W), "distance_mm": dist, "y_targ_mm": y,
                "frame_age_s": shot["t_grabbed"] - shot["t_frame"], "command": None, "event": None,
                "sim": _sim_info(shot["info"], T_target, W),
            }
            timings = {"move": t1 - t0, "tap": t2 - t1, "preprocess": t3 - t2, "perception": t4 - t3}

            def write(event=None):
                rec["event"] = event
                rec["timings_s"] = dict(timings, total=time.monotonic() - t0)
                if log is not None:
                    log.move(rec, shot["frame"], image)
                state["moves"] = k + 1

            if dist < stop_radius:
                write("reached")
                return finish("reached", f"reached the target in {k + 1} moves: distance {dist:.1f} mm "
                                         f"< stop radius {stop_radius:g} mm, y_targ {y:.2f} mm")
            try:
                monitor.update(pred[0])
            except LostContact:
                write("lost_contact")
                raise
            t5 = time.monotonic()
            ctrl, out, T_cmd = controller_step(gains, ctrl, T_back, pred, T_target)
            if config.hold_height:
                T_cmd = hold_work_height(T_cmd, T_start, W)
            timings["control"] = time.monotonic() - t5
            rec.update(command=T_cmd, command_w=work_pose(T_cmd, W), bearing_deg=float(out.bearing),
                       aligning=bool(out.aligning), align_mm=float(out.align), servo_error=np.asarray(out.error))
            write()
            say(f"move {k + 1}: distance {dist:6.1f} mm, contact z {pred[0]:.2f} mm alpha {pred[1]:+.2f} "
                f"beta {pred[2]:+.2f} deg, bearing {float(out.bearing):+.2f} deg ({time.monotonic() - t0:.2f} s)")
        return finish("max_moves", f"stopped after {config.max_moves} moves (max moves) without reaching the "
                                   f"target: distance {state['distance']:.1f} mm")
    except SafetyViolation as e:  # SafeRobot has stopped the robot; the command never reached it
        return finish("safety_refusal", f"SAFETY STOP: command refused ({e.limit}): {e}; robot stopped")
    except LostContact as e:
        _stop_quietly(robot)
        return finish("lost_contact", f"SAFETY STOP: lost contact: {e}; robot stopped")
    except FrameTimeout as e:
        _stop_quietly(robot)
        return finish("camera", f"SAFETY STOP: camera frame timeout: {e}; robot stopped")
    except ProtectiveStop as e:
        _stop_quietly(robot)
        return finish("protective_stop", f"SAFETY STOP: protective stop: {e}")
    except RobotDisconnected as e:
        _stop_quietly(robot)
        return finish("disconnected", f"SAFETY STOP: robot disconnected: {e}")
    except RobotError as e:
        _stop_quietly(robot)
        return finish("robot_error", f"SAFETY STOP: robot error: {e}; robot stopped")
    except KeyboardInterrupt:
        failed = _stop_quietly(robot)  # stopL before anything else
        why = f" (stop failed: {failed})" if failed else ""
        return finish("interrupted", f"interrupted (Ctrl-C): robot stopped{why}")
    except Exception as e:
        from mjx_push.hardware.camera import CameraError

        if isinstance(e, CameraError):
            _stop_quietly(robot)
            return finish("camera", f"SAFETY STOP: camera failed: {e}; robot stopped")
        _stop_quietly(robot)
        if log is not None:
            log.finish({"status": "crashed", "message": f"{type(e).__name__}: {e}", "moves": state["moves"]})
        raise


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
    from mjx_push import control, schedule
    from mjx_push.tactile.preprocess import preprocess_cv

    W = _work_frame(work_frame)
    T_start = W @ pose_to_matrix_np(start_w)
    T_target = W @ pose_to_matrix_np(target_w)
    safe = SafeRobot(robot, limits, W)
    t0 = time.monotonic()
    try:
        T_now = robot.sensor_pose()
        say(f"dry run (nothing moves): sensor now at {work_pose(T_now, W)} (work frame, mm / deg)")
        T_from, n = T_now, 0
        for T_goal in _approach_targets(T_start, config, W):
            for T in safe.plan_approach(T_goal, T_from=T_from):
                n += 1
                step = float(np.linalg.norm(T[:3, 3] - T_from[:3, 3]))
                say(f"  approach step {n}: to {work_pose(T, W)} ({step:.1f} mm)")
                T_from = T
        say(f"  approach: {n} steps, all within the safety limits")
        frame, t = camera.latest(timeout_s=config.frame_timeout_s)
        pred = perception(preprocess_cv(frame, perception.params))
        say(f"  camera frame {np.asarray(frame).shape}, perception ({perception.kind}) now: z {pred[0]:.2f} mm, "
            f"alpha {pred[1]:+.2f} deg, beta {pred[2]:+.2f} deg (the tip is not at the start yet)")
        ref = np.asarray(schedule.reference_contact(gains), np.float64)[2:5]
        _, out, T_cmd = controller_step(gains, control.init_state(), T_start, ref, T_target)
        if config.hold_height:
            T_cmd = hold_work_height(T_cmd, T_start, W)
        check_command(T_start, T_cmd, limits, W)
        dist, _ = target_offset(T_start, T_target)
        say(f"  first push move (contact at the reference pose): to {work_pose(T_cmd, W)}, "
            f"bearing {float(out.bearing):+.2f} deg, target {dist:.1f} mm away: within the safety limits")
        say(f"  then up to {config.max_moves} moves of tap {config.tap_forward_mm:g} mm / back "
            f"{config.tap_back_mm:g} mm until the target is within {float(np.asarray(gains.stop_radius)):g} mm")
        return DeployResult("dry_run", 0, "dry run: nothing was moved", 0, dist, None, time.monotonic() - t0)
    except SafetyViolation as e:
        return DeployResult("safety_refusal", EXIT_CODES["safety_refusal"],
                            f"dry run: the plan is refused ({e.limit}): {e}", 0, duration_s=time.monotonic() - t0)
    except FrameTimeout as e:
        return DeployResult("camera", EXIT_CODES["camera"], f"dry run: camera frame timeout: {e}", 0,
                            duration_s=time.monotonic() - t0)


# --- command line ---------------------------------------------------------------------

DRY_RUN_HELP = (
    "move nothing: connect, read the robot pose and one camera frame (checks the camera, preprocessing and "
    "CNN), print the approach steps to the start pose and the first push command with their safety checks, "
    "then exit (0 if the plan passes, 3 if the safety layer refuses it). No run log is needed"
)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="mjx-push deploy",
        description="Push an object to a target with the paper's controller on a UR5 (or the simulated twin): "
                    "every move taps, reads the TacTip, runs the CNN and the jitted controller, and is logged.",
        epilog="exit codes: 0 reached, 1 max moves without reaching, 2 usage/config, 3 safety refusal, "
               "4 lost contact, 5 camera, 6 protective stop, 7 robot disconnected/error, 130 Ctrl-C",
    )
    p.add_argument("--robot", required=True,
                   help="'sim' (the C MuJoCo twin in this process) or the UR controller's IP address "
                        "(a real UR5, or `mjx-push ur-sim` on a loopback address)")
    p.add_argument("--camera", default=None,
                   help="TacTip camera: a capture index, a device or video file, or 'sim': the simulated TacTip "
                        "(rendered here for --robot sim; fetched from the ur-sim twin at the robot's address "
                        "otherwise). Default: sim for --robot sim; required with an IP")
    p.add_argument("--camera-calibration", default=None, metavar="YAML",
                   help="camera calibration (hardware/configs/tactip_camera.yaml): device settings; its crop, "
                        "threshold and size must equal the checkpoint's preprocessing")
    p.add_argument("--tactip-port", type=int, default=None, help="ur-sim TacTip frame port (default 30100)")
    p.add_argument("--gains", default="paper", help="gains file (JSON/YAML, control.save_gains), a schedule file "
                   "(mjx-push tune's tuned_schedule*.json) or 'paper' (Table 1)")
    p.add_argument("--checkpoint", default=None, metavar="DIR",
                   help="CNN checkpoint directory (train-tactile output); default: the shipped one")
    p.add_argument("--perception", choices=("cnn", "oracle"), default="cnn",
                   help="cnn (default), or oracle: the simulation's true contact + the paper's CNN error "
                        "(--camera sim only; fast, for tests)")
    p.add_argument("--start", default=",".join(f"{v:g}" for v in DEFAULT_START), metavar="POSE",
                   help="start pose x,y,z,alpha,beta,gamma in the work frame (mm, deg); default start 1 (0,0,0,0,0,0). "
                        "A pose starting with '-' needs '=': --start=-5,0,0,0,0,0")
    p.add_argument("--target", default=",".join(f"{v:g}" for v in DEFAULT_TARGET), metavar="POSE",
                   help="target pose in the work frame (mm, deg); default the paper's 0,200,400,0,0,0")
    p.add_argument("--config", default=None, metavar="YAML",
                   help="robot config (hardware/configs/ur5_tactip.yaml): frames, TCP, speeds, safety limits; "
                        "--robot IP overrides its ip")
    p.add_argument("--object", default="blue_square", help="--robot sim: the built-in object to push")
    p.add_argument("--placement", default="face", choices=("face", "corner", "yaw"),
                   help="--robot sim: object placement")
    p.add_argument("--offset-mm", type=float, default=0.0, help="--robot sim: contact offset (mm)")
    p.add_argument("--angle-deg", type=float, default=0.0, help="--robot sim: contact angle (deg)")
    p.add_argument("--max-moves", type=int, default=DeployConfig.max_moves, help="push moves before giving up (250)")
    p.add_argument("--no-hold-height", action="store_true",
                   help="leave the sensor's height to the tactile servo (default: every command keeps the start's "
                        "height above the planar surface, as the simulator does)")
    p.add_argument("--frame-timeout-s", type=float, default=DeployConfig.frame_timeout_s,
                   help="wait this long for a camera frame after each tap (1 s)")
    p.add_argument("--max-frame-age-s", type=float, default=DeployConfig.max_frame_age_s,
                   help="refuse frames older than this (0.5 s; --camera sim renders on request, so its render "
                        "time counts: raise it on a loaded machine)")
    p.add_argument("--min-depth-mm", type=float, default=DeployConfig.min_depth_mm,
                   help="smallest perceived contact depth that counts as in contact (0.5 mm)")
    p.add_argument("--max-depth-mm", type=float, default=DeployConfig.max_depth_mm,
                   help="largest perceived contact depth that counts as in contact (6 mm)")
    p.add_argument("--lost-contact-moves", type=int, default=DeployConfig.lost_contact_moves,
                   help="moves in a row with the perceived depth outside [min, max] that stop the run (3)")
    p.add_argument("--approach-lift-mm", type=float, default=DeployConfig.approach_lift_mm,
                   help="approach the start from this far above it (40 mm; 0 = straight)")
    p.add_argument("--dry-run", action="store_true", help=DRY_RUN_HELP)
    p.add_argument("--log", default=None, metavar="RUNDIR", help="run log directory (required unless --dry-run)")
    p.add_argument("--frames", choices=("raw", "processed"), default="raw",
                   help="log the raw camera frames as PNG (default) or only the preprocessed CNN inputs")
    p.add_argument("--overwrite", action="store_true", help="reuse a non-empty run log directory")
    p.add_argument("--seed", type=int, default=0, help="sim: frame nuisance and oracle noise seed")
    p.add_argument("--quiet", action="store_true", help="print only the outcome")
    return p


def _is_index(text: str) -> bool:
    return text.isdigit()


def _check_calibration(cal, params) -> None:
    """Refuse a camera calibration whose preprocessing differs from the checkpoint's."""
    want, got = params.to_dict(), cal.to_preprocess_params().to_dict()
    diff = [k for k in want if want[k] != got[k]]
    if diff:
        raise ConfigError(
            "--camera-calibration: preprocessing differs from the checkpoint's training preprocessing in "
            + ", ".join(f"{k} (calibration {got[k]}, checkpoint {want[k]})" for k in diff)
            + ": use the calibration the training images were collected with, or retrain")


def main(argv=None) -> int:
    """``mjx-push deploy``: see :func:`build_parser`; returns the exit code."""
    from mjx_push import control, frames, schedule
    from mjx_push.hardware.camera import CameraError
    from mjx_push.hardware.config import load_robot_config, parse_pose
    from mjx_push.hardware.runlog import RunLog

    args = build_parser().parse_args(argv)
    err = lambda msg: print(f"mjx-push deploy: error: {msg}", file=sys.stderr)  # noqa: E731
    closers: list = []
    try:
        start_w = parse_pose(args.start, "--start")
        target_w = parse_pose(args.target, "--target")
        config = DeployConfig(max_moves=args.max_moves, frame_timeout_s=args.frame_timeout_s,
                              max_frame_age_s=args.max_frame_age_s, min_depth_mm=args.min_depth_mm,
                              max_depth_mm=args.max_depth_mm, lost_contact_moves=args.lost_contact_moves,
                              approach_lift_mm=args.approach_lift_mm, hold_height=not args.no_hold_height)
        if args.log is None and not args.dry_run:
            raise ConfigError("--log RUNDIR is required (every move is logged), unless --dry-run")
        sim = args.robot == "sim"
        rcfg = load_robot_config(args.config) if args.config else RobotConfig(ip="127.0.0.1" if sim else args.robot)
        if not sim:
            rcfg = dataclasses.replace(rcfg, ip=args.robot)
        if sim and tuple(rcfg.work_frame_pose) != tuple(frames.WORK_FRAME_POSE):
            raise ConfigError(f"robot.work_frame_pose: --robot sim is built around the paper's work frame "
                              f"{list(frames.WORK_FRAME_POSE)}, got {list(rcfg.work_frame_pose)}")
        camera_arg = args.camera if args.camera is not None else ("sim" if sim else None)
        if camera_arg is None:
            raise ConfigError("--camera is required with --robot IP: a capture index, a video file, or 'sim' "
                              "(the simulated TacTip of `mjx-push ur-sim --twin`)")
        if sim and camera_arg != "sim":
            raise ConfigError(f"--camera {camera_arg}: --robot sim renders its own TacTip frames; "
                              "leave --camera out or pass --camera sim")
        if args.perception == "oracle" and camera_arg != "sim":
            raise ConfigError("--perception oracle: needs --camera sim (the simulation knows the true contact)")
        if args.tactip_port is not None and not (camera_arg == "sim" and not sim):
            raise ConfigError("--tactip-port: only for --camera sim with --robot IP (the ur-sim twin)")
        gains = control.Gains.paper() if args.gains == "paper" else schedule.load_controller(args.gains)
        log = None if args.log is None else RunLog(args.log, frames=args.frames, overwrite=args.overwrite)

        cnn = CNNPerception(args.checkpoint) if args.perception == "cnn" else None
        if cnn is not None and args.camera_calibration:
            from mjx_push.hardware.camera import load_camera_calibration

            _check_calibration(load_camera_calibration(args.camera_calibration), cnn.params)
        desc: dict = {"command": "mjx-push deploy " + " ".join(sys.argv[1:] if argv is None else list(argv)),
                      "robot": args.robot, "camera": camera_arg, "robot_config": None}
        from mjx_push.hardware.config import robot_config_to_dict

        desc["robot_config"] = robot_config_to_dict(rcfg)
        if sim:
            from mjx_push.hardware.sim_robot import SimRobot, SimTacTip, build_push_twin
            from mjx_push.placement import Placement

            tw, scene, _, _ = build_push_twin(args.object, start_w, Placement(args.placement, args.offset_mm,
                                                                             args.angle_deg), config.approach_lift_mm)
            robot = SimRobot(tw)
            camera = SimTacTip(tw, scene.prisms, cnn.render_cfg if cnn is not None else None, seed=args.seed)
            desc["sim"] = {"object": args.object, "placement": args.placement, "offset_mm": args.offset_mm,
                           "angle_deg": args.angle_deg, "seed": args.seed}
        else:
            camera = _open_camera(camera_arg, args, rcfg)
            closers.append(camera.close)
            from mjx_push.hardware.ur5 import UR5

            robot = UR5(rcfg)
        closers.append(robot.close)
        perception = cnn if cnn is not None else OraclePerception(camera, seed=args.seed)
        perception.warm_up()
        warm_up_controller(gains)
        if hasattr(camera, "warm_up"):
            camera.warm_up()
        say = (lambda m: None) if args.quiet else (lambda m: print(m, flush=True))
        if args.dry_run:
            res = dry_run(robot, camera, gains, perception, start_w, target_w, rcfg.safety, config,
                          rcfg.work_frame, say)
        else:
            res = run_deploy(robot, camera, gains, perception, start_w, target_w, rcfg.safety, log, config,
                             rcfg.work_frame, desc, say)
    except (ConfigError, ValueError, FileNotFoundError, FileExistsError) as e:
        err(str(e))
        return EXIT_CODES["usage"]
    except ProtectiveStop as e:
        err(f"protective stop: {e}")
        return EXIT_CODES["protective_stop"]
    except (FrameTimeout, CameraError) as e:
        err(f"camera: {e}")
        return EXIT_CODES["camera"]
    except RobotError as e:
        err(f"robot: {e}")
        return EXIT_CODES["disconnected"]
    except KeyboardInterrupt:
        err("interrupted (Ctrl-C) before the robot moved")
        return EXIT_CODES["interrupted"]
    finally:
        for close in reversed(closers):
            try:
                close()
            except Exception as e:  # closing must not hide the outcome
                print(f"mjx-push deploy: warning: closing failed: {e}", file=sys.stderr)
    stream = sys.stdout if res.exit_code == 0 else sys.stderr
    where = f"; log: {res.log_path}" if res.log_path else ""
    print(f"mjx-push deploy: {res.message}{where}", file=stream)
    return res.exit_code


def _open_camera(camera_arg: str, args, rcfg: RobotConfig):
    """The frame source for ``--camera`` with ``--robot IP``."""
    if camera_arg == "sim":
        from mjx_push.hardware.ur_sim.tactip import TACTIP_PORT, UrSimTacTip

        cam = UrSimTacTip(rcfg.ip, TACTIP_PORT if args.tactip_port is None else args.tactip_port)
        cam.state()  # fail now (exit 5 below is too late) if no twin serves frames there
        return cam
    from mjx_push.hardware.camera import TacTipCamera, load_camera_calibration

    cal = load_camera_calibration(args.camera_calibration) if args.camera_calibration else None
    source = int(camera_arg) if _is_index(camera_arg) else camera_arg
    return TacTipCamera(source, calibration=cal)


if __name__ == "__main__":
    sys.exit(main())
