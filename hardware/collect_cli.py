"""``mjx-push collect-tactile``: the tactile data collection (:mod:`mjx_push.hardware.collect`) from the command line.

Opens the rig (``--robot sim``: :class:`~mjx_push.hardware.collect_sim.FlatSurfaceSim`;
an IP address: a UR5 in the vertical mount and its TacTip camera), draws the
splits' poses as ``train-tactile`` does, collects each split through the safety
layer and writes ``DIR/{train,val,test}.npz`` (each written whole, then renamed).
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import os
import sys

import cv2
import numpy as np

from mjx_push.hardware.camera import CameraError, TacTipCamera, load_camera_calibration
from mjx_push.hardware.collect import SIM_SURFACE_POSE, CollectConfig, collect_split
from mjx_push.hardware.collect_sim import FlatSurfaceSim
from mjx_push.hardware.config import (
    ConfigError,
    RobotConfig,
    SafetyLimits,
    load_robot_config,
    parse_pose,
    robot_config_to_dict,
)
from mjx_push.hardware.robot import ProtectiveStop, RobotError, pose_to_matrix_np
from mjx_push.hardware.safety import FrameTimeout, SafeRobot, SafetyViolation
from mjx_push.hardware.ur5 import UR5
from mjx_push.tactile import dataset as ds
from mjx_push.tactile import preprocess as pre


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="mjx-push collect-tactile",
        description="Collect labelled TacTip images on a flat surface (Sobol poses z in [1, 5] mm, alpha, beta "
        "in [-20, 20] deg, each slid into place from a random offset) into a data set that "
        "`mjx-push train-tactile --data DIR` trains or fine-tunes the pose CNN on.",
        epilog="exit codes: 0 done, 2 usage/config, 3 safety refusal, 5 camera, 6 protective stop, "
        "7 robot disconnected/error, 130 Ctrl-C",
    )
    p.add_argument("--robot", required=True, help="the UR controller's IP address, or 'sim' (simulated rig)")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (train.npz, val.npz, test.npz)")
    p.add_argument(
        "--config",
        default=None,
        metavar="YAML",
        help="robot config for the VERTICAL mount (its TCP offset, speeds, and a workspace box around "
        "the collection surface: the work frame of this file is the box's frame). Required "
        "with an IP; --robot IP overrides its ip",
    )
    p.add_argument(
        "--surface-pose",
        default=None,
        metavar="POSE",
        help="base-frame pose (mm, deg) of the tip centre touching the surface, z into it. "
        f"Required with an IP; sim default {','.join(f'{v:g}' for v in SIM_SURFACE_POSE)}",
    )
    p.add_argument("--camera", default=None, help="capture index or video file (required with an IP)")
    p.add_argument(
        "--camera-calibration",
        default=None,
        metavar="YAML",
        help="camera calibration: device settings and the crop/threshold/size used for the images "
        "(hardware/configs/tactip_camera.yaml); the data set records them",
    )
    p.add_argument(
        "--size",
        type=int,
        default=None,
        help="CNN input side (px) without a calibration (128 = the default CNN, 64 = --config small)",
    )
    p.add_argument("--n-train", type=int, default=2000)
    p.add_argument("--n-val", type=int, default=2000)
    p.add_argument("--n-test", type=int, default=2000)
    p.add_argument("--seed", type=int, default=0, help="seeds the Sobol scrambles and offsets (as train-tactile)")
    p.add_argument("--clearance-mm", type=float, default=CollectConfig.clearance_mm)
    p.add_argument("--settle-s", type=float, default=None, help="pause before each frame (default 0.1 s; sim 0)")
    p.add_argument("--save-frames", action="store_true", help="also keep the raw frames (DIR/frames_SPLIT/NNNN.png)")
    p.add_argument("--overwrite", action="store_true", help="replace existing splits in DIR")
    p.add_argument("--quiet", action="store_true")
    return p


def _preprocess_params(args):
    """``(calibration or None, PreprocessParams)``: the calibration's preprocessing, else the default at ``--size``."""
    if not args.camera_calibration:
        return None, pre.PreprocessParams(size=128 if args.size is None else args.size)
    cal = load_camera_calibration(args.camera_calibration)
    if args.size is not None and args.size != cal.size:
        raise ConfigError(f"--size {args.size}: differs from the calibration's size {cal.size}")
    return cal, cal.to_preprocess_params()


def _open_rig(args, sim: bool, surface_pose, T_BF, cal, opened: list):
    """``(robot, camera, robot config)``; each one opened goes to ``opened`` (the camera first) for closing."""
    if sim:
        rig = FlatSurfaceSim(T_BF)
        box = SafetyLimits(workspace_min_mm=(-40.0, -40.0, -60.0), workspace_max_mm=(40.0, 40.0, 8.0))
        rcfg = RobotConfig(ip="sim", work_frame_pose=surface_pose, safety=box)
        robot, camera = rig, rig.camera()
        opened += [camera, robot]
        return robot, camera, rcfg
    rcfg = dataclasses.replace(load_robot_config(args.config), ip=args.robot)
    camera = TacTipCamera(int(args.camera) if args.camera.isdigit() else args.camera, calibration=cal)
    opened.append(camera)
    robot = UR5(rcfg)
    opened.append(robot)
    return robot, camera, rcfg


def _collect(args, argv, opened: list, say) -> int:
    """Check the arguments, open the rig, then collect and write every split."""
    sim = args.robot == "sim"
    for name in ("n_train", "n_val", "n_test"):
        if getattr(args, name) < 1:
            raise ConfigError(f"--{name.replace('_', '-')}: expected an integer >= 1, got {getattr(args, name)}")
    if not sim and (args.config is None or args.surface_pose is None or args.camera is None):
        raise ConfigError("--robot IP needs --config (vertical mount), --surface-pose and --camera")
    cfg = CollectConfig(
        clearance_mm=args.clearance_mm, settle_s=(0.0 if sim else 0.1) if args.settle_s is None else args.settle_s
    )
    surface_pose = parse_pose(args.surface_pose, "--surface-pose") if args.surface_pose else SIM_SURFACE_POSE
    T_BF = pose_to_matrix_np(surface_pose)
    cal, params = _preprocess_params(args)
    splits = {"train": args.n_train, "val": args.n_val, "test": args.n_test}
    os.makedirs(args.out, exist_ok=True)
    existing = [s for s in splits if os.path.exists(os.path.join(args.out, f"{s}.npz"))]
    if existing and not args.overwrite:
        raise FileExistsError(f"{args.out}: {existing} exist; choose a new --out or pass --overwrite")
    robot, camera, rcfg = _open_rig(args, sim, surface_pose, T_BF, cal, opened)
    if hasattr(camera, "warm_up"):
        camera.warm_up()
    safe = SafeRobot.from_config(robot, rcfg)
    data_cfg = ds.DataConfig()
    for split, n in splits.items():
        s = ds.sample_split(n, args.seed, split, data_cfg)
        say(f"collecting {split}: {n} samples")
        frames_dir = os.path.join(args.out, f"frames_{split}") if args.save_frames else None
        if frames_dir:
            os.makedirs(frames_dir, exist_ok=True)

        def keep(i, frame, d=frames_dir):
            cv2.imwrite(os.path.join(d, f"{i:04d}.png"), np.asarray(frame))

        data = collect_split(
            safe, camera, T_BF, s["labels"], s["shear_mm"], params, cfg, keep if frames_dir else None, say
        )
        meta = {
            "source": "sim" if sim else "robot",
            "robot": args.robot,
            "split": split,
            "seed": args.seed,
            "preprocess": params.to_dict(),
            "surface_pose": list(surface_pose),
            "clearance_mm": cfg.clearance_mm,
            "data": data_cfg.to_dict(),
            "robot_config": robot_config_to_dict(rcfg),
            "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC"),
            "command": "mjx-push collect-tactile " + " ".join(sys.argv[1:] if argv is None else list(argv)),
        }
        path = os.path.join(args.out, f"{split}.npz")
        tmp = os.path.join(args.out, f".{split}.tmp.npz")
        ds.save_split(tmp, data, meta)
        os.replace(tmp, path)
        say(f"wrote {path}")
    say(f"done: train with `mjx-push train-tactile --data {args.out} --out RUN` (--config small for 64 px images)")
    return 0


def main(argv=None) -> int:
    """``mjx-push collect-tactile``; returns the exit code."""
    args = build_parser().parse_args(argv)
    err = lambda m: print(f"mjx-push collect-tactile: error: {m}", file=sys.stderr)  # noqa: E731
    say = (lambda m: None) if args.quiet else (lambda m: print(m, flush=True))
    opened: list = []
    try:
        return _collect(args, argv, opened, say)
    except (ConfigError, ValueError, FileNotFoundError, FileExistsError) as e:
        err(str(e))
        return 2
    except SafetyViolation as e:
        err(f"SAFETY STOP: command refused ({e.limit}): {e}")
        return 3
    except (FrameTimeout, CameraError) as e:
        err(f"SAFETY STOP: camera: {e}")
        return 5
    except ProtectiveStop as e:
        err(f"SAFETY STOP: protective stop: {e}")
        return 6
    except RobotError as e:
        err(f"SAFETY STOP: robot: {e}")
        return 7
    except KeyboardInterrupt:
        err("interrupted (Ctrl-C): robot stopped")
        return 130
    finally:
        for obj in opened:
            try:
                obj.close()
            except Exception as e:
                print(f"mjx-push collect-tactile: warning: closing failed: {e}", file=sys.stderr)


if __name__ == "__main__":
    sys.exit(main())
