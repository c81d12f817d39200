"""The robot abstraction of the paper (Section III.C): move the sensor, then tap.

Every pose here is a 4x4 homogeneous transform ``^B T_S`` of the sensor frame
S (origin at the centre of the hemispherical tip, z along the central axis) in
the robot base frame B, translation in mm. Matrices, not Euler poses, are the
working representation because base-frame sensor poses sit at beta ~ -90 deg,
the gimbal lock of the paper's Euler convention.
"""

from __future__ import annotations

import abc
import contextlib
from collections.abc import Callable

import jax
import numpy as np

from mjx_push import geometry

#: Tolerance on ``|R^T R - I|`` and ``|det R - 1|`` for a commanded rotation
#: (float32 controller output is accepted; anything worse is refused).
ORTHONORMAL_TOL = 1e-4


class RobotError(RuntimeError):
    """The robot refused or failed a command."""


class ProtectiveStop(RobotError):
    """The controller is in (or went into) a protective or emergency stop."""


class RobotDisconnected(RobotError):
    """The connection to the controller is lost."""


_pose_to_matrix = jax.jit(geometry.pose_to_matrix)
_inverse = jax.jit(geometry.inverse)
_matrix_to_rotvec = jax.jit(geometry.matrix_to_rotvec)
_rotvec_to_matrix = jax.jit(geometry.rotvec_to_matrix)


def pose_to_matrix_np(pose) -> np.ndarray:
    """:func:`mjx_push.geometry.pose_to_matrix` (mm, deg) as a float64 NumPy array (jitted)."""
    return np.asarray(_pose_to_matrix(np.asarray(pose, dtype=np.float32)), dtype=np.float64)


def inverse_np(T) -> np.ndarray:
    """:func:`mjx_push.geometry.inverse` of rigid transforms, in NumPy float64 (jitted)."""
    return np.asarray(_inverse(np.asarray(T, dtype=np.float32)), dtype=np.float64)


def matrix_to_rotvec_np(R) -> np.ndarray:
    """:func:`mjx_push.geometry.matrix_to_rotvec` (angle in [0, pi], rad), in NumPy float64 (jitted)."""
    return np.asarray(_matrix_to_rotvec(np.asarray(R, dtype=np.float32)), dtype=np.float64)


def rotvec_to_matrix_np(rv) -> np.ndarray:
    """:func:`mjx_push.geometry.rotvec_to_matrix` (rad), in NumPy float64 (jitted)."""
    return np.asarray(_rotvec_to_matrix(np.asarray(rv, dtype=np.float32)), dtype=np.float64)


def as_transform(T, name: str = "T") -> np.ndarray:
    """Validate a rigid transform and return it as a float64 ``(4, 4)`` array.

    Raises ``ValueError`` naming ``name`` when the entries are not real numbers
    (bools, complex numbers, strings, ``None`` and other objects are refused),
    the shape is wrong, an entry is not finite, the last row is not
    ``(0, 0, 0, 1)`` or the rotation block is not a proper rotation (to
    :data:`ORTHONORMAL_TOL`).
    """
    try:
        raw = np.asarray(T)
    except (ValueError, TypeError) as e:  # ragged nesting
        raise ValueError(f"{name} must be a 4x4 transform of real numbers, got {type(T).__name__}: {e}") from None
    if raw.dtype.kind not in "iuf":
        raise ValueError(f"{name} must be a 4x4 transform of real numbers, got dtype {raw.dtype} of shape {raw.shape}")
    T = raw.astype(np.float64, copy=False)
    if T.shape != (4, 4):
        raise ValueError(f"{name} must be a 4x4 transform, got shape {T.shape}")
    if not np.all(np.isfinite(T)):
        raise ValueError(f"{name} has non-finite entries:\n{T}")
    if not np.allclose(T[3], (0.0, 0.0, 0.0, 1.0), atol=ORTHONORMAL_TOL):
        raise ValueError(f"{name} last row must be (0, 0, 0, 1), got {T[3]}")
    R = T[:3, :3]
    ortho_err = float(np.max(np.abs(R.T @ R - np.eye(3))))
    det = float(np.linalg.det(R))
    if ortho_err > ORTHONORMAL_TOL or abs(det - 1.0) > ORTHONORMAL_TOL:
        raise ValueError(
            f"{name} rotation is not a proper rotation (|R^T R - I| = {ortho_err:.2e}, det = {det:.6f}; "
            f"allowed: within {ORTHONORMAL_TOL:g} of orthonormal with det +1)"
        )
    return T


def translate_along_z(T, distance_mm: float) -> np.ndarray:
    """``T @ Trans(0, 0, d)``: move a frame ``distance_mm`` along its own z axis."""
    D = np.eye(4)
    D[2, 3] = distance_mm
    return np.asarray(T, dtype=np.float64) @ D


def tap_poses(T_base_sensor, forward_mm: float, back_mm: float) -> tuple[np.ndarray, np.ndarray]:
    """The two targets of a tap from ``T_base_sensor``: forward along +z, then back.

    Returns ``(T_forward, T_back)`` (mm); the tactile image is taken at
    ``T_forward``.
    """
    if forward_mm < 0 or back_mm < 0:
        raise ValueError(f"tap distances must be >= 0 mm, got forward={forward_mm}, back={back_mm}")
    T_fwd = translate_along_z(T_base_sensor, forward_mm)
    return T_fwd, translate_along_z(T_fwd, -back_mm)


def rotation_angle_deg(R_a, R_b) -> float:
    """Angle (deg, in [0, 180]) of the relative rotation ``R_a^T R_b``."""
    R = np.asarray(R_a, dtype=np.float64).T @ np.asarray(R_b, dtype=np.float64)
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return float(np.degrees(np.arctan2(0.5 * np.linalg.norm(w), 0.5 * (np.trace(R) - 1.0))))


class Robot(abc.ABC):
    """A robot that moves the tactile sensor frame linearly in the base frame.

    Subclasses implement :meth:`move_to`, :meth:`sensor_pose`, :meth:`stop`
    and :meth:`close`; :meth:`tap` is built from them. As a context manager
    the robot is stopped (on an exception) and closed on exit.
    """

    @abc.abstractmethod
    def move_to(self, T_base_sensor_mm, *, speed_mm_s: float | None = None, accel_mm_s2: float | None = None) -> None:
        """Move the sensor frame in a straight line to ``^B T_S`` (4x4, mm); blocks until there.

        ``speed_mm_s`` / ``accel_mm_s2`` override the configured tool speed and
        acceleration for this move.
        """

    @abc.abstractmethod
    def sensor_pose(self) -> np.ndarray:
        """The measured sensor pose ``^B T_S`` (4x4, mm)."""

    @abc.abstractmethod
    def stop(self) -> None:
        """Decelerate to rest now."""

    @abc.abstractmethod
    def close(self) -> None:
        """Release the connection (idempotent)."""

    def tap(
        self,
        forward_mm: float = 10.0,
        back_mm: float = 5.0,
        on_contact: Callable[[np.ndarray], None] | None = None,
    ) -> np.ndarray:
        """Tap along the sensor's central axis: ``forward_mm`` forward, then ``back_mm`` back.

        ``on_contact(T_forward)`` is called while the sensor rests at the
        forward end (e.g. to grab the tactile image). Returns the measured
        sensor pose ``^B T_S`` (4x4, mm) at the forward end.
        """
        T_fwd, T_back = tap_poses(self.sensor_pose(), forward_mm, back_mm)
        self.move_to(T_fwd)
        T_contact = self.sensor_pose()
        if on_contact is not None:
            on_contact(T_contact)
        self.move_to(T_back)
        return T_contact

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        try:
            if exc_type is not None:
                # The exception in flight says more than a failed stop would.
                with contextlib.suppress(RobotError):
                    self.stop()
        finally:
            self.close()
        return False
