"""``mjx-push collect-tactile``: the paper's tactile data collection on the robot (Section III.D).

The sensor, in the vertical mount, is pressed into a flat training surface at
quasi-random poses (scrambled Sobol, the same sampler as the simulated data:
``z`` in [1, 5] mm, ``alpha``, ``beta`` in [-20, 20] deg), each time *slid into
place* across the surface from a random tangential offset (up to 3 mm) rather
than pressed straight down. For every sample:

1. approach (checked steps) to ``clearance_mm`` above the slide's start point;
2. go down onto the start point, at the labelled depth and angles;
3. slide along the surface to the labelled pose;
4. wait ``settle_s``, grab a camera frame taken after arriving, preprocess it;
5. lift off by ``clearance_mm``.

The surface frame F (``--surface-pose``, base frame, mm / deg) is where the
tip centre sits when the undeformed tip just touches the surface, z pointing
into it; a sample's pose is ``^B T_S = ^B T_F . pose_to_matrix(0, 0, z, alpha, beta, 0)``
(``mjx_push.tactile.dataset.flat_contact_transform``'s convention, so the
labels mean what the simulated labels mean).

The result is what ``mjx-push train-tactile --data DIR`` reads:
``DIR/{train,val,test}.npz`` with ``images`` (uint8 ``(N, S, S)``, ``round(255 *
preprocessed)``), ``labels`` ``(N, 3)`` (z mm, alpha, beta deg), ``shear_mm``
``(N, 2)`` (the slide in sensor x, y) and a JSON ``meta`` whose ``preprocess``
(the camera calibration's crop, threshold, size) train-tactile records in the
checkpoint, so deploy preprocesses live frames the same way. ``--robot sim``
runs the same procedure on a kinematic robot over the simulated flat surface
with the tactile renderer.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import functools
import math
import os
import sys
import time
from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np

from mjx_push.hardware.config import ConfigError, RobotConfig, SafetyLimits
from mjx_push.hardware.robot import (
    ProtectiveStop,
    Robot,
    RobotDisconnected,
    RobotError,
    as_transform,
    inverse_np,
    pose_to_matrix_np,
)
from mjx_push.hardware.safety import FrameTimeout, SafeRobot, SafetyViolation, check_frame_age

#: Surface frame of ``--robot sim`` (base frame, mm / deg): the tip points straight down.
SIM_SURFACE_POSE = (0.0, -400.0, 100.0, 180.0, 0.0, 0.0)


@dataclass(frozen=True)
class CollectConfig:
    """``clearance_mm``: lift above the surface between samples; ``settle_s``: pause at the pose before the
    frame; ``frame_timeout_s``/``max_frame_age_s``: as in deploy."""

    clearance_mm: float = 10.0
    settle_s: float = 0.1
    frame_timeout_s: float = 1.0
    max_frame_age_s: float = 0.5

    def __post_init__(self):
        for f in ("clearance_mm", "frame_timeout_s", "max_frame_age_s"):
            v = getattr(self, f)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ConfigError(f"collect.{f}: expected a finite number > 0, got {v!r}")
        if not (isinstance(self.settle_s, (int, float)) and math.isfinite(self.settle_s) and self.settle_s >= 0):
            raise ConfigError(f"collect.settle_s: expected a finite number >= 0, got {self.settle_s!r}")


def sample_poses(T_base_surface, label, offset_mm, clearance_mm: float):
    """The moves of one sample: ``(T_above, T_slide_start, T_label, T_lift, shear_mm)`` (4x4, mm; shear (2,)).

    ``label`` = (z mm, alpha, beta deg); ``offset_mm`` = (x, y) of the slide in
    the surface frame: the tip starts ``offset_mm`` short of the labelled pose
    and slides over it. ``shear_mm`` is that slide in the sensor's x, y at the
    labelled pose (the renderer's convention).
    """
    F = as_transform(T_base_surface, "T_base_surface")
    z, a, b = (float(v) for v in label)
    T_label = F @ pose_to_matrix_np((0.0, 0.0, z, a, b, 0.0))
    d_B = F[:3, :3] @ np.array([float(offset_mm[0]), float(offset_mm[1]), 0.0])
    T_start = T_label.copy()
    T_start[:3, 3] -= d_B
    up = -F[:3, 2] * clearance_mm  # away from the surface
    T_above = T_start.copy()
    T_above[:3, 3] += up
    T_lift = T_label.copy()
    T_lift[:3, 3] += up
    shear = (T_label[:3, :3].T @ d_B)[:2]
    return T_above, T_start, T_label, T_lift, shear


def collect_split(
    robot: Robot,
    camera,
    T_base_surface,
    labels,
    offsets,
    params,
    config: CollectConfig = CollectConfig(),
    on_frame: Optional[Callable[[int, np.ndarray], None]] = None,
    say: Callable[[str], None] = lambda m: None,
) -> dict:
    """Collect one split on ``robot`` (a :class:`SafeRobot` unless you know better): see the module docstring.

    Returns ``{"images": uint8 (n, S, S), "labels": (n, 3), "shear_mm": (n, 2), "render_seed": -1}``.
    Errors (safety refusal, camera, robot) propagate after the robot is stopped.
    """
    from mjx_push.tactile.preprocess import preprocess_cv

    labels = np.asarray(labels, np.float32)
    n = len(labels)
    images = np.zeros((n, params.size, params.size), np.uint8)
    shears = np.zeros((n, 2), np.float32)
    approach = getattr(robot, "approach", None)
    t0 = time.monotonic()
    try:
        for i in range(n):
            T_above, T_start, T_label, T_lift, shear = sample_poses(T_base_surface, labels[i], offsets[i],
                                                                    config.clearance_mm)
            (approach or robot.move_to)(T_above)
            robot.move_to(T_start)
            robot.move_to(T_label)
            t_arrive = time.monotonic()
            if config.settle_s > 0:
                time.sleep(config.settle_s)
            frame, t_frame = camera.latest(timeout_s=config.frame_timeout_s, newer_than=t_arrive)
            check_frame_age(t_frame, config.max_frame_age_s)
            robot.move_to(T_lift)
            img = preprocess_cv(frame, params)
            images[i] = np.round(img * 255.0).astype(np.uint8)
            shears[i] = shear
            if on_frame is not None:
                on_frame(i, frame)
            if (i + 1) % 50 == 0 or i + 1 == n:
                say(f"  {i + 1}/{n} samples ({(time.monotonic() - t0) / (i + 1):.2f} s each)")
    except BaseException:
        try:
            robot.stop()
        except Exception:
            pass
        raise
    return {"images": images, "labels": labels, "shear_mm": shears, "render_seed": -1}


# --- the simulated rig ----------------------------------------------------------------


class FlatSurfaceSim(Robot):
    """``--robot sim``: a kinematic robot over the simulated flat training surface, tracking the slide shear.

    The tip goes exactly where it is commanded (no physics is needed to press
    a tip into a flat surface); while it stays in contact, its tangential motion
    (sensor x, y) accumulates as the shear the renderer's stick-slip skin sees;
    leaving contact resets it. ``camera()`` is its TacTip.
    """

    def __init__(self, T_base_surface, tip_radius_mm: float = 20.0):
        from mjx_push.tactile import dataset

        self.F = as_transform(T_base_surface, "T_base_surface")
        self.R = float(tip_radius_mm)
        T_OF = np.eye(4)
        T_OF[:3, :3] = np.diag([1.0, -1.0, -1.0])  # rot_x(pi)
        T_OF[2, 3] = self.R
        self.T_base_object = self.F @ inverse_np(T_OF)  # the surface box: top face z = 0, normal +z
        self.prisms = dataset.flat_surface()
        self.T = self.F.copy()
        self.T[:3, 3] -= 30.0 * self.F[:3, 2]  # start 30 mm above the surface
        self.shear = np.zeros(2)
        self.closed = False

    def depth_mm(self, T) -> float:
        """Depth of the undeformed tip into the surface at sensor pose ``T`` (negative: clear of it)."""
        p_O = inverse_np(self.T_base_object) @ np.append(np.asarray(T)[:3, 3], 1.0)
        return self.R - float(p_O[2])

    def move_to(self, T_base_sensor_mm, *, speed_mm_s=None, accel_mm_s2=None) -> None:
        if self.closed:
            raise RobotDisconnected("simulated collection robot: closed")
        T = as_transform(T_base_sensor_mm, "T_base_sensor_mm")
        if self.depth_mm(T) > 0 and self.depth_mm(self.T) > 0:
            d = T[:3, 3] - self.T[:3, 3]
            n = self.F[:3, 2]
            d_t = d - (d @ n) * n
            self.shear = self.shear + (T[:3, :3].T @ d_t)[:2]
        else:
            self.shear = np.zeros(2)
        self.T = T

    def sensor_pose(self) -> np.ndarray:
        return self.T.copy()

    def stop(self) -> None:
        pass

    def close(self) -> None:
        self.closed = True

    def camera(self, render_cfg=None, seed: int = 0) -> "FlatSurfaceTacTip":
        return FlatSurfaceTacTip(self, render_cfg, seed)


@functools.lru_cache(maxsize=4)
def _flat_render_fn(cfg):
    """Jitted ``render(cfg, T_OS, prisms, shear, key)``, shared by every simulated rig of one render config."""
    import jax

    from mjx_push.tactile import render

    return jax.jit(lambda T_OS, prisms, shear, key: render.render(cfg, T_OS, prisms, shear, key))


class FlatSurfaceTacTip:
    """Frames of the simulated TacTip on the flat surface (``latest``: the frame-source interface)."""

    def __init__(self, rig: FlatSurfaceSim, render_cfg=None, seed: int = 0):
        import jax
        import jax.numpy as jnp

        from mjx_push.tactile import render

        self.rig = rig
        self.cfg = render_cfg or render.RenderConfig()
        self._render = _flat_render_fn(self.cfg)
        self._key = jax.random.PRNGKey(seed)
        self._jnp = jnp
        self.frames = 0
        self.last_info: dict | None = None

    def warm_up(self) -> None:
        """Compile the renderer (seconds) so the first frame comes in time."""
        jnp = self._jnp
        self._render(jnp.eye(4, dtype=jnp.float32), self.rig.prisms, jnp.zeros(2, jnp.float32), self._key)

    def latest(self, timeout_s: float = 1.0, newer_than: float | None = None):
        import jax

        t = time.monotonic()
        T_OS = inverse_np(self.rig.T_base_object) @ self.rig.T
        self.frames += 1
        jnp = self._jnp
        img = np.asarray(self._render(jnp.asarray(T_OS, jnp.float32), self.rig.prisms,
                                      jnp.asarray(self.rig.shear, jnp.float32),
                                      jax.random.fold_in(self._key, self.frames)))
        self.last_info = {"T_object_sensor": T_OS.tolist(), "shear_mm": self.rig.shear.tolist()}
        return img, t

    def close(self) -> None:
        pass


# --- command line ---------------------------------------------------------------------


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
    p.add_argument("--config", default=None, metavar="YAML",
                   help="robot config for the VERTICAL mount (its TCP offset, speeds, and a workspace box around "
                        "the collection surface: the work frame of this file is the box's frame). Required "
                        "with an IP; --robot IP overrides its ip")
    p.add_argument("--surface-pose", default=None, metavar="POSE",
                   help="base-frame pose (mm, deg) of the tip centre touching the surface, z into it. "
                        f"Required with an IP; sim default {','.join(f'{v:g}' for v in SIM_SURFACE_POSE)}")
    p.add_argument("--camera", default=None, help="capture index or video file (required with an IP)")
    p.add_argument("--camera-calibration", default=None, metavar="YAML",
                   help="camera calibration: device settings and the crop/threshold/size used for the images "
                        "(hardware/configs/tactip_camera.yaml); the data set records them")
    p.add_argument("--size", type=int, default=None,
                   help="CNN input side (px) without a calibration (128 = the default CNN, 64 = --config small)")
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


def main(argv=None) -> int:
    """``mjx-push collect-tactile``; returns the exit code."""
    from mjx_push.hardware.camera import CameraError
    from mjx_push.hardware.config import load_robot_config, parse_pose, robot_config_to_dict
    from mjx_push.tactile import dataset as ds
    from mjx_push.tactile import preprocess as pre

    args = build_parser().parse_args(argv)
    err = lambda m: print(f"mjx-push collect-tactile: error: {m}", file=sys.stderr)  # noqa: E731
    say = (lambda m: None) if args.quiet else (lambda m: print(m, flush=True))
    robot = camera = None
    sim = args.robot == "sim"
    try:
        for name in ("n_train", "n_val", "n_test"):
            if getattr(args, name) < 1:
                raise ConfigError(f"--{name.replace('_', '-')}: expected an integer >= 1, got {getattr(args, name)}")
        if not sim and (args.config is None or args.surface_pose is None or args.camera is None):
            raise ConfigError("--robot IP needs --config (vertical mount), --surface-pose and --camera")
        cfg = CollectConfig(clearance_mm=args.clearance_mm,
                            settle_s=(0.0 if sim else 0.1) if args.settle_s is None else args.settle_s)
        surface_pose = parse_pose(args.surface_pose, "--surface-pose") if args.surface_pose else SIM_SURFACE_POSE
        T_BF = pose_to_matrix_np(surface_pose)
        cal = None
        if args.camera_calibration:
            from mjx_push.hardware.camera import load_camera_calibration

            cal = load_camera_calibration(args.camera_calibration)
            if args.size is not None and args.size != cal.size:
                raise ConfigError(f"--size {args.size}: differs from the calibration's size {cal.size}")
            params = cal.to_preprocess_params()
        else:
            params = pre.PreprocessParams(size=128 if args.size is None else args.size)
        splits = {"train": args.n_train, "val": args.n_val, "test": args.n_test}
        os.makedirs(args.out, exist_ok=True)
        existing = [s for s in splits if os.path.exists(os.path.join(args.out, f"{s}.npz"))]
        if existing and not args.overwrite:
            raise FileExistsError(f"{args.out}: {existing} exist; choose a new --out or pass --overwrite")
        if sim:
            rig = FlatSurfaceSim(T_BF)
            box = SafetyLimits(workspace_min_mm=(-40.0, -40.0, -60.0), workspace_max_mm=(40.0, 40.0, 8.0))
            rcfg = RobotConfig(ip="sim", work_frame_pose=surface_pose, safety=box)
            robot, camera = rig, rig.camera()
        else:
            rcfg = dataclasses.replace(load_robot_config(args.config), ip=args.robot)
            from mjx_push.hardware.camera import TacTipCamera
            from mjx_push.hardware.ur5 import UR5

            camera = TacTipCamera(int(args.camera) if args.camera.isdigit() else args.camera, calibration=cal)
            robot = UR5(rcfg)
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
                import cv2

                cv2.imwrite(os.path.join(d, f"{i:04d}.png"), np.asarray(frame))

            data = collect_split(safe, camera, T_BF, s["labels"], s["shear_mm"], params, cfg,
                                 keep if frames_dir else None, say)
            meta = {"source": "sim" if sim else "robot", "robot": args.robot, "split": split, "seed": args.seed,
                    "preprocess": params.to_dict(), "surface_pose": list(surface_pose),
                    "clearance_mm": cfg.clearance_mm, "data": data_cfg.to_dict(),
                    "robot_config": robot_config_to_dict(rcfg),
                    "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
                    "command": "mjx-push collect-tactile " + " ".join(sys.argv[1:] if argv is None else list(argv))}
            path = os.path.join(args.out, f"{split}.npz")
            tmp = os.path.join(args.out, f".{split}.tmp.npz")
            ds.save_split(tmp, data, meta)
            os.replace(tmp, path)
            say(f"wrote {path}")
        say(f"done: train with `mjx-push train-tactile --data {args.out} --out RUN` "
            f"(--config small for 64 px images)")
        return 0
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
        for obj in (camera, robot):
            if obj is not None:
                try:
                    obj.close()
                except Exception as e:
                    print(f"mjx-push collect-tactile: warning: closing failed: {e}", file=sys.stderr)


if __name__ == "__main__":
    sys.exit(main())
