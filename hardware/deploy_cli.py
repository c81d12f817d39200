"""``mjx-push deploy``: the push loop (:func:`mjx_push.hardware.deploy.run_deploy`) from the command line.

Builds the robot (``--robot sim``: the C MuJoCo twin in this process; an IP
address: a UR5 or ``mjx-push ur-sim``), the frame source, the gains and the
perception from the arguments, checks them before anything moves, then runs
the loop (or :func:`~mjx_push.hardware.deploy.dry_run`) and returns its exit
code (:data:`~mjx_push.hardware.deploy_config.EXIT_CODES`).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys

from mjx_push import control, frames, schedule
from mjx_push.hardware.camera import CameraError, TacTipCamera, load_camera_calibration
from mjx_push.hardware.config import ConfigError, RobotConfig, load_robot_config, parse_pose, robot_config_to_dict
from mjx_push.hardware.deploy import dry_run, run_deploy
from mjx_push.hardware.deploy_config import DEFAULT_START, DEFAULT_TARGET, EXIT_CODES, DeployConfig
from mjx_push.hardware.perceivers import CNNPerception, OraclePerception
from mjx_push.hardware.push_control import warm_up_controller
from mjx_push.hardware.robot import ProtectiveStop, RobotError
from mjx_push.hardware.runlog import RunLog
from mjx_push.hardware.safety import FrameTimeout
from mjx_push.hardware.ur5 import UR5
from mjx_push.hardware.ur_sim.tactip import TACTIP_PORT, UrSimTacTip
from mjx_push.placement import Placement

DRY_RUN_HELP = (
    "move nothing: connect, read the robot pose and one camera frame (checks the camera, preprocessing and "
    "CNN), print the approach steps to the start pose and the first push command with their safety checks, "
    "then exit (0 if the plan passes, 3 if the safety layer refuses it). No run log is needed"
)


# A flat table of the command's flags (one add_argument each): it reads best in one piece, so it runs past 60 lines.
def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="mjx-push deploy",
        description="Push an object to a target with the paper's controller on a UR5 (or the simulated twin): "
        "every move taps, reads the TacTip, runs the CNN and the jitted controller, and is logged.",
        epilog="exit codes: 0 reached, 1 max moves without reaching, 2 usage/config, 3 safety refusal, "
        "4 lost contact, 5 camera, 6 protective stop, 7 robot disconnected/error, 130 Ctrl-C",
    )
    p.add_argument(
        "--robot",
        required=True,
        help="'sim' (the C MuJoCo twin in this process) or the UR controller's IP address "
        "(a real UR5, or `mjx-push ur-sim` on a loopback address)",
    )
    p.add_argument(
        "--camera",
        default=None,
        help="TacTip camera: a capture index, a device or video file, or 'sim': the simulated TacTip "
        "(rendered here for --robot sim; fetched from the ur-sim twin at the robot's address "
        "otherwise). Default: sim for --robot sim; required with an IP",
    )
    p.add_argument(
        "--camera-calibration",
        default=None,
        metavar="YAML",
        help="camera calibration (hardware/configs/tactip_camera.yaml): device settings; its crop, "
        "threshold and size must equal the checkpoint's preprocessing",
    )
    p.add_argument("--tactip-port", type=int, default=None, help="ur-sim TacTip frame port (default 30100)")
    p.add_argument(
        "--gains",
        default="paper",
        help="gains file (JSON/YAML, control.save_gains), a schedule file "
        "(mjx-push tune's tuned_schedule*.json) or 'paper' (Table 1)",
    )
    p.add_argument(
        "--checkpoint",
        default=None,
        metavar="DIR",
        help="CNN checkpoint directory (train-tactile output); default: the shipped one",
    )
    p.add_argument(
        "--perception",
        choices=("cnn", "oracle"),
        default="cnn",
        help="cnn (default), or oracle: the simulation's true contact + the paper's CNN error "
        "(--camera sim only; fast, for tests)",
    )
    p.add_argument(
        "--start",
        default=",".join(f"{v:g}" for v in DEFAULT_START),
        metavar="POSE",
        help="start pose x,y,z,alpha,beta,gamma in the work frame (mm, deg); default start 1 (0,0,0,0,0,0). "
        "A pose starting with '-' needs '=': --start=-5,0,0,0,0,0",
    )
    p.add_argument(
        "--target",
        default=",".join(f"{v:g}" for v in DEFAULT_TARGET),
        metavar="POSE",
        help="target pose in the work frame (mm, deg); default the paper's 0,200,400,0,0,0",
    )
    p.add_argument(
        "--config",
        default=None,
        metavar="YAML",
        help="robot config (hardware/configs/ur5_tactip.yaml): frames, TCP, speeds, safety limits; "
        "--robot IP overrides its ip",
    )
    p.add_argument(
        "--object",
        default="blue_square",
        help="--robot sim: the object to push: a built-in name or an object file, as a scenario's "
        "object: names it (e.g. scenes/examples/objects/t_block.yaml; docs/objects.md)",
    )
    p.add_argument(
        "--placement", default="face", choices=("face", "corner", "yaw"), help="--robot sim: object placement"
    )
    p.add_argument("--offset-mm", type=float, default=0.0, help="--robot sim: contact offset (mm)")
    p.add_argument("--angle-deg", type=float, default=0.0, help="--robot sim: contact angle (deg)")
    p.add_argument("--max-moves", type=int, default=DeployConfig.max_moves, help="push moves before giving up (250)")
    p.add_argument(
        "--no-hold-height",
        action="store_true",
        help="leave the sensor's height to the tactile servo (default: every command keeps the start's "
        "height above the planar surface, as the simulator does)",
    )
    p.add_argument(
        "--frame-timeout-s",
        type=float,
        default=DeployConfig.frame_timeout_s,
        help="wait this long for a camera frame after each tap (1 s)",
    )
    p.add_argument(
        "--max-frame-age-s",
        type=float,
        default=DeployConfig.max_frame_age_s,
        help="refuse frames older than this (0.5 s; --camera sim renders on request, so its render "
        "time counts: raise it on a loaded machine)",
    )
    p.add_argument(
        "--min-depth-mm",
        type=float,
        default=DeployConfig.min_depth_mm,
        help="smallest perceived contact depth that counts as in contact (0.5 mm)",
    )
    p.add_argument(
        "--max-depth-mm",
        type=float,
        default=DeployConfig.max_depth_mm,
        help="largest perceived contact depth that counts as in contact (6 mm)",
    )
    p.add_argument(
        "--lost-contact-moves",
        type=int,
        default=DeployConfig.lost_contact_moves,
        help="moves in a row with the perceived depth outside [min, max] that stop the run (3)",
    )
    p.add_argument(
        "--approach-lift-mm",
        type=float,
        default=DeployConfig.approach_lift_mm,
        help="approach the start from this far above it (40 mm; 0 = straight)",
    )
    p.add_argument("--dry-run", action="store_true", help=DRY_RUN_HELP)
    p.add_argument("--log", default=None, metavar="RUNDIR", help="run log directory (required unless --dry-run)")
    p.add_argument(
        "--frames",
        choices=("raw", "processed"),
        default="raw",
        help="log the raw camera frames as PNG (default) or only the preprocessed CNN inputs",
    )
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
            + ": use the calibration the training images were collected with, or retrain"
        )


def _loop_config(args) -> DeployConfig:
    """The loop's settings from the flags; ``--log`` is required unless ``--dry-run``."""
    config = DeployConfig(
        max_moves=args.max_moves,
        frame_timeout_s=args.frame_timeout_s,
        max_frame_age_s=args.max_frame_age_s,
        min_depth_mm=args.min_depth_mm,
        max_depth_mm=args.max_depth_mm,
        lost_contact_moves=args.lost_contact_moves,
        approach_lift_mm=args.approach_lift_mm,
        hold_height=not args.no_hold_height,
    )
    if args.log is None and not args.dry_run:
        raise ConfigError("--log RUNDIR is required (every move is logged), unless --dry-run")
    return config


def _robot_config(args, sim: bool) -> RobotConfig:
    """``--config`` (or the defaults) with ``--robot IP`` as its address; ``--robot sim`` needs the paper's frame."""
    rcfg = load_robot_config(args.config) if args.config else RobotConfig(ip="127.0.0.1" if sim else args.robot)
    if not sim:
        rcfg = dataclasses.replace(rcfg, ip=args.robot)
    if sim and tuple(rcfg.work_frame_pose) != tuple(frames.WORK_FRAME_POSE):
        raise ConfigError(
            f"robot.work_frame_pose: --robot sim is built around the paper's work frame "
            f"{list(frames.WORK_FRAME_POSE)}, got {list(rcfg.work_frame_pose)}"
        )
    return rcfg


def _camera_arg(args, sim: bool) -> str:
    """``--camera`` (default ``sim`` for ``--robot sim``), checked against the robot and perception flags."""
    camera_arg = args.camera if args.camera is not None else ("sim" if sim else None)
    if camera_arg is None:
        raise ConfigError(
            "--camera is required with --robot IP: a capture index, a video file, or 'sim' "
            "(the simulated TacTip of `mjx-push ur-sim --twin`)"
        )
    if sim and camera_arg != "sim":
        raise ConfigError(
            f"--camera {camera_arg}: --robot sim renders its own TacTip frames; leave --camera out or pass --camera sim"
        )
    if args.perception == "oracle" and camera_arg != "sim":
        raise ConfigError("--perception oracle: needs --camera sim (the simulation knows the true contact)")
    if args.tactip_port is not None and not (camera_arg == "sim" and not sim):
        raise ConfigError("--tactip-port: only for --camera sim with --robot IP (the ur-sim twin)")
    return camera_arg


def _sim_rig(args, start_w, config: DeployConfig, cnn, desc: dict):
    """``--robot sim``: the twin's robot and TacTip (rendered as the checkpoint's training images were)."""
    # MuJoCo's twin and MJX (which warns on import about GPU back ends it lacks) load only for --robot sim
    from mjx_push.hardware import sim_robot  # noqa: PLC0415 - only for --robot sim

    try:
        spec = sim_robot.push_object(args.object)
    except ValueError as e:
        raise ConfigError(f"--object: {str(e).removeprefix('object: ')}") from None
    where = Placement(args.placement, args.offset_mm, args.angle_deg)
    tw, scene, _, _ = sim_robot.build_push_twin(spec, start_w, where, config.approach_lift_mm)
    robot = sim_robot.SimRobot(tw)
    camera = sim_robot.SimTacTip(tw, scene.prisms, cnn.render_cfg if cnn is not None else None, seed=args.seed)
    desc["sim"] = {
        "object": spec.name,
        "object_arg": args.object,
        "placement": args.placement,
        "offset_mm": args.offset_mm,
        "angle_deg": args.angle_deg,
        "seed": args.seed,
    }
    return robot, camera


def _deploy(args, argv, closers: list):
    """Check the arguments, build robot, camera and perception (their ``close`` goes to ``closers``), then run."""
    start_w = parse_pose(args.start, "--start")
    target_w = parse_pose(args.target, "--target")
    config = _loop_config(args)
    sim = args.robot == "sim"
    rcfg = _robot_config(args, sim)
    camera_arg = _camera_arg(args, sim)
    gains = control.Gains.paper() if args.gains == "paper" else schedule.load_controller(args.gains)
    log = None if args.log is None else RunLog(args.log, frames=args.frames, overwrite=args.overwrite)

    cnn = CNNPerception(args.checkpoint) if args.perception == "cnn" else None
    if cnn is not None and args.camera_calibration:
        _check_calibration(load_camera_calibration(args.camera_calibration), cnn.params)
    desc: dict = {
        "command": "mjx-push deploy " + " ".join(sys.argv[1:] if argv is None else list(argv)),
        "robot": args.robot,
        "camera": camera_arg,
        "robot_config": robot_config_to_dict(rcfg),
    }
    if sim:
        robot, camera = _sim_rig(args, start_w, config, cnn, desc)
    else:
        camera = _open_camera(camera_arg, args, rcfg)
        closers.append(camera.close)
        robot = UR5(rcfg)
    closers.append(robot.close)
    perception = cnn if cnn is not None else OraclePerception(camera, seed=args.seed)
    perception.warm_up()
    warm_up_controller(gains)
    if hasattr(camera, "warm_up"):
        camera.warm_up()
    say = (lambda m: None) if args.quiet else (lambda m: print(m, flush=True))
    if args.dry_run:
        return dry_run(robot, camera, gains, perception, start_w, target_w, rcfg.safety, config, rcfg.work_frame, say)
    return run_deploy(
        robot, camera, gains, perception, start_w, target_w, rcfg.safety, log, config, rcfg.work_frame, desc, say
    )


def main(argv=None) -> int:
    """``mjx-push deploy``: see :func:`build_parser`; returns the exit code."""
    args = build_parser().parse_args(argv)
    err = lambda msg: print(f"mjx-push deploy: error: {msg}", file=sys.stderr)  # noqa: E731
    closers: list = []
    try:
        res = _deploy(args, argv, closers)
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
        cam = UrSimTacTip(rcfg.ip, TACTIP_PORT if args.tactip_port is None else args.tactip_port)
        cam.state()  # fail now (exit 5 below is too late) if no twin serves frames there
        return cam
    cal = load_camera_calibration(args.camera_calibration) if args.camera_calibration else None
    source = int(camera_arg) if _is_index(camera_arg) else camera_arg
    return TacTipCamera(source, calibration=cal)


if __name__ == "__main__":
    sys.exit(main())
