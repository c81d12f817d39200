"""Watchdogs of the tactile loop: perceived contact depth out of range, stale camera frames.

Part of the safety layer's API (``mjx_push.hardware.safety`` re-exports them):
:class:`LostContactMonitor` raises :class:`LostContact` when the CNN's depth
stays out of range; :func:`check_frame_age` raises :class:`FrameTimeout` for a
frame older than allowed.
"""

from __future__ import annotations

import math
import time


class LostContact(RuntimeError):
    """The perceived contact depth stayed out of range for too many consecutive moves."""


class FrameTimeout(TimeoutError):
    """No new (or no fresh enough) tactile frame within the allowed time."""


class LostContactMonitor:
    """Raise :class:`LostContact` when the perceived depth is outside ``[min_depth_mm, max_depth_mm]``
    (or not finite) for ``max_consecutive`` consecutive moves."""

    def __init__(self, min_depth_mm: float = 0.5, max_depth_mm: float = 6.0, max_consecutive: int = 3):
        if not min_depth_mm < max_depth_mm:
            raise ValueError(f"min_depth_mm ({min_depth_mm}) must be < max_depth_mm ({max_depth_mm})")
        if int(max_consecutive) < 1:
            raise ValueError(f"max_consecutive must be >= 1, got {max_consecutive}")
        self.min_depth_mm = float(min_depth_mm)
        self.max_depth_mm = float(max_depth_mm)
        self.max_consecutive = int(max_consecutive)
        self.count = 0
        self.recent: list[float] = []

    def update(self, depth_mm: float) -> None:
        """Record one move's perceived depth (mm); raises :class:`LostContact` at the limit."""
        d = float(depth_mm)
        if math.isfinite(d) and self.min_depth_mm <= d <= self.max_depth_mm:
            self.count = 0
            self.recent = []
            return
        self.count += 1
        self.recent.append(d)
        if self.count >= self.max_consecutive:
            raise LostContact(
                f"perceived depth outside [{self.min_depth_mm:g}, {self.max_depth_mm:g}] mm for "
                f"{self.count} consecutive moves: {[round(x, 3) for x in self.recent]} mm"
            )

    def reset(self) -> None:
        """Forget the run of out-of-range depths."""
        self.count = 0
        self.recent = []


def check_frame_age(t_frame: float, max_age_s: float, now: float | None = None) -> None:
    """Raise :class:`FrameTimeout` if a frame stamped ``t_frame`` (``time.monotonic`` s) is older than ``max_age_s``."""
    now = time.monotonic() if now is None else now
    age = now - t_frame
    if age > max_age_s:
        raise FrameTimeout(
            f"tactile frame is {age:.3f} s old, above the limit {max_age_s:.3f} s by {age - max_age_s:.3f} s"
        )
