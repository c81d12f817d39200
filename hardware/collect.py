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
with the tactile renderer (:mod:`mjx_push.hardware.collect_sim`); the command
line is :mod:`mjx_push.hardware.collect_cli`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from mjx_push.hardware.config import ConfigError
from mjx_push.hardware.robot import Robot, as_transform, pose_to_matrix_np
from mjx_push.hardware.safety import check_frame_age
from mjx_push.tactile.preprocess import preprocess_cv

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
    on_frame: Callable[[int, np.ndarray], None] | None = None,
    say: Callable[[str], None] = lambda m: None,
) -> dict:
    """Collect one split on ``robot`` (a :class:`SafeRobot` unless you know better): see the module docstring.

    Returns ``{"images": uint8 (n, S, S), "labels": (n, 3), "shear_mm": (n, 2), "render_seed": -1}``.
    Errors (safety refusal, camera, robot) propagate after the robot is stopped.
    """
    labels = np.asarray(labels, np.float32)
    n = len(labels)
    images = np.zeros((n, params.size, params.size), np.uint8)
    shears = np.zeros((n, 2), np.float32)
    approach = getattr(robot, "approach", None)
    t0 = time.monotonic()
    try:
        for i in range(n):
            T_above, T_start, T_label, T_lift, shear = sample_poses(
                T_base_surface, labels[i], offsets[i], config.clearance_mm
            )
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
