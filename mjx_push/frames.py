"""The paper's fixed frames: robot base B and work frame W.

The MuJoCo world frame *is* the robot base frame B (z up, gravity -z), so a
simulated pose and a UR5 pose mean the same thing. Scenario poses (sensor
start, target) are given in the work frame W, which sits at
``(-85, -330, 70, 180, -90, 0)`` in B (Section III.E): its x axis points up,
so the supporting surface is W's yz-plane and base-frame sensor poses sit at
beta ~ -90 deg.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from mjx_push import geometry

#: ^B p_W in mm / deg (extrinsic xyz).
WORK_FRAME_POSE = (-85.0, -330.0, 70.0, 180.0, -90.0, 0.0)


def work_frame_matrix(work_frame_pose=WORK_FRAME_POSE):
    """^B T_W as a 4x4 transform (mm)."""
    return geometry.pose_to_matrix(jnp.asarray(work_frame_pose, dtype=jnp.float32))


def work_frame_np(work_frame_pose=WORK_FRAME_POSE) -> np.ndarray:
    """^B T_W as a read-only float64 NumPy array, computed once per pose (set-up code calls it per point)."""
    return _work_frame_np(tuple(float(v) for v in np.ravel(work_frame_pose)))


_pose_to_matrix = jax.jit(geometry.pose_to_matrix)


@functools.lru_cache(maxsize=16)
def _work_frame_np(pose: tuple) -> np.ndarray:
    # One jitted call on the host CPU, not ~20 eager ops (each compiled on first use, on an accelerator too):
    # 0.05 s against 0.8 s in a fresh process, the same float32 values bit for bit.
    with jax.default_device(jax.devices("cpu")[0]):
        T = np.asarray(_pose_to_matrix(np.asarray(pose, np.float32)), dtype=np.float64)
    T.flags.writeable = False
    return T


def work_to_base(T_w, work_frame_pose=WORK_FRAME_POSE):
    """^W T_X -> ^B T_X for transforms ``(..., 4, 4)``."""
    return geometry.compose(work_frame_matrix(work_frame_pose), T_w)


def base_to_work(T_b, work_frame_pose=WORK_FRAME_POSE):
    """^B T_X -> ^W T_X for transforms ``(..., 4, 4)``."""
    return geometry.compose(geometry.inverse(work_frame_matrix(work_frame_pose)), T_b)


def work_pose_to_base_matrix(p_w, work_frame_pose=WORK_FRAME_POSE):
    """A work-frame pose (mm, deg) to a base-frame transform (mm)."""
    return work_to_base(geometry.pose_to_matrix(p_w), work_frame_pose)


def work_point_to_base_np(yz_or_xyz, work_frame_pose=WORK_FRAME_POSE):
    """Work-frame points ``(..., 3)`` (x up, mm) to base-frame points (mm), in NumPy."""
    T = work_frame_np(work_frame_pose)
    p = np.asarray(yz_or_xyz, dtype=np.float64)
    return p @ T[:3, :3].T + T[:3, 3]


def base_point_to_work_np(p_b, work_frame_pose=WORK_FRAME_POSE):
    """Base-frame points ``(..., 3)`` (mm) to work-frame points (mm), in NumPy."""
    T = work_frame_np(work_frame_pose)
    return (np.asarray(p_b, dtype=np.float64) - T[:3, 3]) @ T[:3, :3]
