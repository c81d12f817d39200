"""The paper's controller on robot poses: the jitted steps and the work-frame geometry of a push.

The deploy loop and ``mjx-push replay`` call the same :func:`controller_step`
(``control.step``, or ``schedule.scheduled_step`` for a gain schedule, jitted
once per process, float32 as in the simulator) and the same stop test
(:func:`target_offset`). Poses are 4x4 base-frame transforms in mm; the work
frame W has its x axis along the planar surface's normal.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from mjx_push import control, frames, geometry, schedule
from mjx_push.hardware.deploy_config import DeployConfig
from mjx_push.hardware.robot import inverse_np, pose_to_matrix_np

_JIT: dict = {}


def _jitted():
    """``(step, scheduled step, target_offset)``: the controller's steps (plain gains, a gain schedule) and the
    stop test, jitted once per process."""
    if not _JIT:
        _JIT["step"] = jax.jit(control.step)
        _JIT["scheduled"] = jax.jit(schedule.scheduled_step)
        _JIT["offset"] = jax.jit(control.target_offset)
    return _JIT["step"], _JIT["scheduled"], _JIT["offset"]


def controller_step(gains, state, T_base_sensor, prediction, T_base_target):
    """One jitted ``control.step`` from a perceived ``(z, alpha, beta)``; returns ``(state, out, T_cmd float64)``.

    ``gains``: a ``control.Gains`` or a ``ScheduledGains`` (then ``schedule.scheduled_step``, as in the simulator).
    The same call in :func:`mjx_push.hardware.deploy.run_deploy` and in ``mjx-push replay`` (float32, as in the
    simulator).
    """
    plain, scheduled, _ = _jitted()
    step = scheduled if schedule.is_scheduled(gains) else plain
    z, a, b = (float(v) for v in prediction)
    contact = jnp.asarray([0.0, 0.0, z, a, b, 0.0], jnp.float32)
    state, out = step(
        gains, state, jnp.asarray(T_base_sensor, jnp.float32), contact, jnp.asarray(T_base_target, jnp.float32)
    )
    return state, out, np.asarray(out.matrix, np.float64)


def hold_work_height(T_cmd, T_start, work_frame) -> np.ndarray:
    """``T_cmd`` moved along the work x axis (the surface normal) to the height of ``T_start`` (base frame, mm)."""
    n = np.asarray(work_frame, np.float64)[:3, 0]
    T = np.array(T_cmd, np.float64)
    T[:3, 3] += float((np.asarray(T_start, np.float64)[:3, 3] - T[:3, 3]) @ n) * n
    return T


def warm_up_controller(gains) -> None:
    """Compile the controller step and the stop test (the first calls are slow) before the robot moves."""
    T = np.eye(4)
    controller_step(gains, control.init_state(), T, np.asarray(schedule.reference_contact(gains))[2:5], T)
    target_offset(T, T)


def target_offset(T_base_sensor, T_base_target) -> tuple[float, float]:
    """``(distance, y_targ)`` (mm) as ``control.target_offset`` computes them (jitted, float32)."""
    _, _, offset = _jitted()
    d, y = offset(jnp.asarray(T_base_sensor, jnp.float32), jnp.asarray(T_base_target, jnp.float32))
    return float(d), float(y)


def work_pose(T_base, work_frame) -> list[float]:
    """A base-frame transform as a work-frame pose (mm, deg), for messages and logs."""
    T_w = inverse_np(work_frame) @ np.asarray(T_base, np.float64)
    return [round(float(v), 4) for v in np.asarray(geometry.matrix_to_pose(jnp.asarray(T_w, jnp.float32)))]


def resolve_work_frame(work_frame=None) -> np.ndarray:
    """^B T_W (4x4, mm): ``work_frame``, or the paper's when None."""
    return np.asarray(pose_to_matrix_np(frames.WORK_FRAME_POSE) if work_frame is None else work_frame, np.float64)


def lifted(T, lift_mm, work_frame) -> np.ndarray:
    """``T`` moved ``lift_mm`` along the work x axis (away from the surface), orientation kept."""
    T = np.asarray(T, np.float64).copy()
    T[:3, 3] += float(lift_mm) * np.asarray(work_frame, np.float64)[:3, 0]
    return T


def approach_targets(T_start, config: DeployConfig, work_frame) -> list[np.ndarray]:
    """The poses the sensor approaches the start through: from ``config.approach_lift_mm`` above it, then onto it."""
    if config.approach_lift_mm > 0:
        return [lifted(T_start, config.approach_lift_mm, work_frame), np.asarray(T_start, np.float64)]
    return [np.asarray(T_start, np.float64)]
