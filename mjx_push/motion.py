"""Smooth straight robot moves as mocap waypoints, in NumPy (no JAX: C MuJoCo twins and CPU worker processes).

The NumPy twin of ``tap.waypoints``: the same cosine speed profile and the
same normalised linear quaternion blend, so a C MuJoCo scene driven by these
waypoints plays the MJX trial's moves step for step.
"""

from __future__ import annotations

import functools

import mujoco
import numpy as np


def free_body_matrix_mm(qpos, adr: int) -> np.ndarray:
    """^B T (4, 4), translation in mm, of the free joint whose qpos starts at ``adr`` (position m, quat w x y z)."""
    T = np.eye(4)
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, np.asarray(qpos[adr + 3 : adr + 7], np.float64))
    T[:3, :3] = R.reshape(3, 3)
    T[:3, 3] = np.asarray(qpos[adr : adr + 3]) * 1000.0
    return T


def quat_from_matrix(R) -> np.ndarray:
    """Rotation matrix (3, 3) -> unit quaternion (w, x, y, z)."""
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=np.float64).reshape(9))
    return q


@functools.lru_cache(maxsize=64)
def profile(n: int) -> np.ndarray:
    """Fraction of a move done after each of its ``n`` substeps (cosine ramp, read-only)."""
    t = np.arange(1, n + 1) / n
    s = 0.5 - 0.5 * np.cos(np.pi * t)
    s.setflags(write=False)
    return s


def waypoints(T0, T1, n: int):
    """Mocap positions (m) and quaternions for ``n`` substeps of a smooth straight move from T0 to T1 (mm)."""
    s = profile(n)[:, None]
    p0, p1 = T0[:3, 3] / 1000.0, T1[:3, 3] / 1000.0
    q0, q1 = quat_from_matrix(T0[:3, :3]), quat_from_matrix(T1[:3, :3])
    if q0 @ q1 < 0:
        q1 = -q1
    q = (1 - s) * q0 + s * q1
    return (1 - s) * p0 + s * p1, q / np.linalg.norm(q, axis=1, keepdims=True)
