"""Motion profiles of the simulated arm: where a move is along its path, and how fast, at each time.

A move of fixed length runs a trapezoidal (or triangular) speed profile that
honours the commanded speed and acceleration; a stop replaces it by constant
deceleration to rest, never beyond the path's end. Lengths are metres (tool
moves) or radians (joint moves and pure reorientations).
"""

from __future__ import annotations

import math

import numpy as np


class Trapezoid:
    """Trapezoidal (or triangular) speed profile over a path of ``length``."""

    def __init__(self, length: float, speed: float, accel: float):
        self.length = length
        v = max(speed, 1e-9)
        a = max(accel, 1e-9)
        if v * (v / a) >= length:  # no cruise phase (written so that huge v and a cannot overflow)
            v = math.sqrt(a) * math.sqrt(length)
        self.a = a
        self.v = v
        self.t_acc = v / a
        self.t_cruise = max(length - v * (v / a), 0.0) / v if v > 0 else 0.0
        self.duration = 2.0 * self.t_acc + self.t_cruise

    def at(self, t: float) -> tuple[float, float]:
        if t <= 0.0:
            return 0.0, 0.0
        a, v = self.a, self.v
        if t < self.t_acc:
            return 0.5 * a * t * t, a * t
        if t < self.t_acc + self.t_cruise:
            return 0.5 * v * self.t_acc + v * (t - self.t_acc), v
        if t < self.duration:
            left = self.duration - t
            return self.length - 0.5 * a * left * left, a * left
        return self.length, 0.0


class Deceleration:
    """Constant deceleration from ``(s0, v0)`` to rest, never beyond the path end."""

    def __init__(self, s0: float, v0: float, decel: float, length: float):
        self.s0, self.v0, self.d, self.length = s0, v0, max(decel, 1e-9), length
        self.duration = v0 / self.d

    def at(self, t: float) -> tuple[float, float]:
        t = min(max(t, 0.0), self.duration)
        s = self.s0 + self.v0 * t - 0.5 * self.d * t * t
        v = self.v0 - self.d * t
        if s >= self.length:
            return self.length, 0.0
        return s, v


class PathMotion:
    """A move along a fixed 1-D parametrised path (linear in tool or joint space)."""

    def __init__(self, length: float, speed: float, accel: float):
        self.length = length
        self.profile: Trapezoid | Deceleration = Trapezoid(length, speed, accel)
        self.t = 0.0
        self.s, self.sd = 0.0, 0.0

    def advance(self, dt: float) -> None:
        self.t += dt
        self.s, self.sd = self.profile.at(self.t)

    @property
    def done(self) -> bool:
        return self.t >= self.profile.duration

    def decelerate(self, decel: float) -> None:
        self.profile = Deceleration(self.s, self.sd, decel, self.length)
        self.t = 0.0


def step_towards(current: np.ndarray, target: np.ndarray, max_step: float) -> np.ndarray:
    """Move ``current`` towards ``target`` by at most ``max_step`` (vector norm)."""
    delta = target - current
    norm = float(np.linalg.norm(delta))
    if norm <= max_step:
        return target.copy()
    return current + delta * (max_step / norm)
