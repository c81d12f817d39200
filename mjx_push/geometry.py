"""SE(3) geometry in the paper's conventions.

A *pose* is ``(x, y, z [mm], alpha, beta, gamma [deg])`` with the rotation in
extrinsic-xyz Euler angles (transforms3d ``'sxyz'``): ``R = Rz(gamma) @
Ry(beta) @ Rx(alpha)``. A *transform* is the matching 4x4 homogeneous matrix
(translation in mm). Every function takes any leading batch shape and goes
through ``jit``, ``vmap``, ``jvp`` and ``grad``.

Base-frame poses of the right-angle sensor sit at beta ~ -90 deg, the gimbal
lock of this convention, so matrices are the working representation and Euler
angles appear only at the boundary. :func:`matrix_to_pose` recovers gamma from
the residual rotation after alpha and beta are fixed, so ``pose_to_matrix(
matrix_to_pose(T))`` reproduces ``T`` to rounding even at the lock, and every
branch uses guarded ``atan2``/``sqrt`` so that gradients stay finite (no NaN at
the identity or at beta = +-90 deg).

The MuJoCo boundary (metres, quaternions ``w, x, y, z``) and the UR boundary
(rotation vectors) are here too, so that unit changes happen in one place.
"""

from __future__ import annotations

import jax.numpy as jnp

MM_PER_M = 1000.0


def safe_atan2(y, x):
    """``atan2`` whose value and gradient are 0 (not NaN) at ``y = x = 0``."""
    zero = (jnp.abs(x) + jnp.abs(y)) == 0
    return jnp.where(zero, 0.0, jnp.arctan2(y, jnp.where(zero, 1.0, x)))


def safe_sqrt(x):
    """``sqrt`` with a zero (not infinite) gradient at 0."""
    pos = x > 0
    return jnp.where(pos, jnp.sqrt(jnp.where(pos, x, 1.0)), 0.0)


def _lock_threshold(dtype):
    return 16.0 * jnp.finfo(dtype).eps


def rot_x(a):
    """Rotation matrices about x by ``a`` radians, shape ``a.shape + (3, 3)``."""
    c, s = jnp.cos(a), jnp.sin(a)
    o, z = jnp.ones_like(a), jnp.zeros_like(a)
    return jnp.stack([jnp.stack([o, z, z], -1), jnp.stack([z, c, -s], -1), jnp.stack([z, s, c], -1)], -2)


def rot_y(a):
    """Rotation matrices about y by ``a`` radians."""
    c, s = jnp.cos(a), jnp.sin(a)
    o, z = jnp.ones_like(a), jnp.zeros_like(a)
    return jnp.stack([jnp.stack([c, z, s], -1), jnp.stack([z, o, z], -1), jnp.stack([-s, z, c], -1)], -2)


def rot_z(a):
    """Rotation matrices about z by ``a`` radians."""
    c, s = jnp.cos(a), jnp.sin(a)
    o, z = jnp.ones_like(a), jnp.zeros_like(a)
    return jnp.stack([jnp.stack([c, -s, z], -1), jnp.stack([s, c, z], -1), jnp.stack([z, z, o], -1)], -2)


def euler_to_matrix(angles_rad):
    """Extrinsic-xyz Euler angles ``(..., 3)`` in radians to rotation matrices."""
    angles_rad = jnp.asarray(angles_rad)
    a, b, g = angles_rad[..., 0], angles_rad[..., 1], angles_rad[..., 2]
    return rot_z(g) @ rot_y(b) @ rot_x(a)


def matrix_to_euler(R):
    """Rotation matrices ``(..., 3, 3)`` to extrinsic-xyz Euler angles in radians.

    Matches transforms3d ``mat2euler(R, 'sxyz')`` away from the lock; at the
    lock (cos beta ~ 0) it sets gamma to the residual rotation, so the angles
    always reconstruct ``R``.
    """
    R = jnp.asarray(R)
    cy = safe_sqrt(R[..., 0, 0] ** 2 + R[..., 1, 0] ** 2)
    beta = safe_atan2(-R[..., 2, 0], cy)
    locked = cy <= _lock_threshold(R.dtype)
    alpha = jnp.where(
        locked,
        safe_atan2(-R[..., 1, 2], R[..., 1, 1]),
        safe_atan2(R[..., 2, 1], R[..., 2, 2]),
    )
    # Residual Rz(gamma) = R Rx(alpha)^T Ry(beta)^T: exact whatever alpha is.
    resid = R @ jnp.swapaxes(rot_x(alpha), -1, -2) @ jnp.swapaxes(rot_y(beta), -1, -2)
    gamma = safe_atan2(resid[..., 1, 0], resid[..., 0, 0])
    return jnp.stack([alpha, beta, gamma], -1)


def make_transform(R, t):
    """Assemble ``(..., 4, 4)`` transforms from rotations ``(..., 3, 3)`` and translations ``(..., 3)``."""
    R = jnp.asarray(R)
    t = jnp.asarray(t, dtype=R.dtype)
    batch = jnp.broadcast_shapes(R.shape[:-2], t.shape[:-1])
    R = jnp.broadcast_to(R, batch + (3, 3))
    t = jnp.broadcast_to(t, batch + (3,))
    top = jnp.concatenate([R, t[..., None]], -1)
    bottom = jnp.broadcast_to(jnp.array([0.0, 0.0, 0.0, 1.0], dtype=R.dtype), batch + (1, 4))
    return jnp.concatenate([top, bottom], -2)


def pose_to_matrix(p):
    """Poses ``(..., 6)`` (mm, deg, extrinsic xyz) to transforms ``(..., 4, 4)`` (mm)."""
    p = jnp.asarray(p)
    if not jnp.issubdtype(p.dtype, jnp.floating):
        p = p.astype(jnp.float32)
    return make_transform(euler_to_matrix(jnp.deg2rad(p[..., 3:])), p[..., :3])


def matrix_to_pose(T):
    """Transforms ``(..., 4, 4)`` (mm) to poses ``(..., 6)`` (mm, deg, extrinsic xyz)."""
    T = jnp.asarray(T)
    return jnp.concatenate([T[..., :3, 3], jnp.rad2deg(matrix_to_euler(T[..., :3, :3]))], -1)


def inverse(T):
    """Inverse of rigid transforms ``(..., 4, 4)`` (exact: uses ``R^T``)."""
    T = jnp.asarray(T)
    Rt = jnp.swapaxes(T[..., :3, :3], -1, -2)
    return make_transform(Rt, -(Rt @ T[..., :3, 3:4])[..., 0])


def compose(*Ts):
    """Matrix product ``T1 @ T2 @ ...`` of transforms, broadcasting batch shapes."""
    out = jnp.asarray(Ts[0])
    for T in Ts[1:]:
        out = out @ jnp.asarray(T)
    return out


def pose_inverse(p):
    """Inverse of poses, as a pose."""
    return matrix_to_pose(inverse(pose_to_matrix(p)))


def pose_compose(*ps):
    """Composition ``p1 . p2 . ...`` of poses, as a pose."""
    return matrix_to_pose(compose(*[pose_to_matrix(p) for p in ps]))


def transform_points(T, pts):
    """Apply transforms ``(..., 4, 4)`` to points ``(..., 3)``."""
    T = jnp.asarray(T)
    return (T[..., :3, :3] @ jnp.asarray(pts)[..., None])[..., 0] + T[..., :3, 3]


# --- MuJoCo boundary: metres and unit quaternions (w, x, y, z) -----------------


def matrix_to_quat(R):
    """Rotation matrices ``(..., 3, 3)`` to unit quaternions ``(w, x, y, z)`` with ``w >= 0``.

    Uses the largest-diagonal branch (Shepperd), so it is accurate for every
    rotation, including 180 deg turns.
    """
    R = jnp.asarray(R)
    m00, m11, m22 = R[..., 0, 0], R[..., 1, 1], R[..., 2, 2]
    tr = m00 + m11 + m22
    cands = jnp.stack(
        [
            jnp.stack(
                [1 + tr, R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]], -1
            ),
            jnp.stack(
                [
                    R[..., 2, 1] - R[..., 1, 2],
                    1 + m00 - m11 - m22,
                    R[..., 0, 1] + R[..., 1, 0],
                    R[..., 0, 2] + R[..., 2, 0],
                ],
                -1,
            ),
            jnp.stack(
                [
                    R[..., 0, 2] - R[..., 2, 0],
                    R[..., 0, 1] + R[..., 1, 0],
                    1 - m00 + m11 - m22,
                    R[..., 1, 2] + R[..., 2, 1],
                ],
                -1,
            ),
            jnp.stack(
                [
                    R[..., 1, 0] - R[..., 0, 1],
                    R[..., 0, 2] + R[..., 2, 0],
                    R[..., 1, 2] + R[..., 2, 1],
                    1 - m00 - m11 + m22,
                ],
                -1,
            ),
        ],
        -2,
    )
    idx = jnp.argmax(jnp.stack([tr, m00, m11, m22], -1), -1)
    q = jnp.take_along_axis(cands, idx[..., None, None], -2)[..., 0, :]
    q = q / safe_sqrt(jnp.sum(q * q, -1, keepdims=True))
    return jnp.where(q[..., :1] < 0, -q, q)


def quat_to_matrix(q):
    """Quaternions ``(w, x, y, z)`` (normalised here) to rotation matrices."""
    q = jnp.asarray(q)
    q = q / jnp.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return jnp.stack(
        [
            jnp.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            jnp.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            jnp.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def matrix_mm_to_mujoco(T):
    """Transform in mm to MuJoCo ``(pos [m], quat (w, x, y, z))``."""
    T = jnp.asarray(T)
    return T[..., :3, 3] / MM_PER_M, matrix_to_quat(T[..., :3, :3])


def mujoco_to_matrix_mm(pos_m, quat):
    """MuJoCo ``(pos [m], quat (w, x, y, z))`` to a transform in mm."""
    return make_transform(quat_to_matrix(quat), jnp.asarray(pos_m) * MM_PER_M)


# --- UR boundary: rotation vectors ---------------------------------------------


def rotvec_to_matrix(rv):
    """Rotation vectors ``(..., 3)`` (axis * angle, radians) to rotation matrices (Rodrigues)."""
    rv = jnp.asarray(rv)
    th2 = jnp.sum(rv * rv, -1)
    th = safe_sqrt(th2)
    small = th2 < 1e-8
    th_s = jnp.where(small, 1.0, th)
    a = jnp.where(small, 1 - th2 / 6, jnp.sin(th_s) / th_s)
    b = jnp.where(small, 0.5 - th2 / 24, (1 - jnp.cos(th_s)) / (th_s * th_s))
    x, y, z = rv[..., 0], rv[..., 1], rv[..., 2]
    zero = jnp.zeros_like(x)
    K = jnp.stack([jnp.stack([zero, -z, y], -1), jnp.stack([z, zero, -x], -1), jnp.stack([-y, x, zero], -1)], -2)
    eye = jnp.broadcast_to(jnp.eye(3, dtype=rv.dtype), K.shape)
    return eye + a[..., None, None] * K + b[..., None, None] * (K @ K)


def matrix_to_rotvec(R):
    """Rotation matrices to rotation vectors with angle in ``[0, pi]`` (via quaternions, stable at pi)."""
    q = matrix_to_quat(R)
    w, v = q[..., 0], q[..., 1:]
    s = safe_sqrt(jnp.sum(v * v, -1))
    angle = 2 * safe_atan2(s, w)
    small = s < 1e-7
    scale = jnp.where(small, 2.0 / jnp.where(small, jnp.maximum(w, 1e-30), 1.0), angle / jnp.where(small, 1.0, s))
    return v * scale[..., None]
