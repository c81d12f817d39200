"""The deploy loop's settings (:class:`DeployConfig`), its outcome (:class:`DeployResult`) and exit codes.

Exit codes (:data:`EXIT_CODES`): 0 reached the target, 1 stopped after
``max_moves`` without reaching it, 2 bad usage/configuration, 3 safety
refusal, 4 lost contact, 5 camera (no frame in time, or failed), 6 protective
stop, 7 robot disconnected or failed, 130 Ctrl-C.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from mjx_push.hardware.config import ConfigError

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
    distance_mm: float | None = None
    y_targ_mm: float | None = None
    duration_s: float = 0.0
    log_path: str | None = None
