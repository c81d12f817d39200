"""UR5 kinematics and UR pose algebra (poses are ``[x, y, z, rx, ry, rz]``, m and rotation vector).

Forward kinematics uses UR's published standard-DH parameters for the UR5, so the
base frame is the one the teach pendant and RTDE ``actual_TCP_pose`` use.  Inverse
kinematics picks, among the closed-form solutions, the one nearest a reference
configuration (the current joints), so the joints stay on one branch as the arm
moves; damped least squares covers the wrist singularity.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

UR5_DH_A = (0.0, -0.425, -0.39225, 0.0, 0.0, 0.0)
UR5_DH_D = (0.089159, 0.0, 0.0, 0.10915, 0.09465, 0.0823)
UR5_DH_ALPHA = (math.pi / 2, 0.0, 0.0, math.pi / 2, -math.pi / 2, 0.0)

UR5_HOME_Q = (0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0)


def skew(v: Sequence[float]) -> np.ndarray:
    """Cross-product matrix of a 3-vector."""
    x, y, z = v
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def rotvec_to_matrix(r: Sequence[float]) -> np.ndarray:
    """Rodrigues: rotation vector -> 3x3 rotation matrix (scalar maths: it runs every cycle)."""
    x, y, z = float(r[0]), float(r[1]), float(r[2])
    angle = math.sqrt(x * x + y * y + z * z)
    if angle < 1e-12:
        return np.array([[1.0, -z, y], [z, 1.0, -x], [-y, x, 1.0]])
    kx, ky, kz = x / angle, y / angle, z / angle
    s, c = math.sin(angle), math.cos(angle)
    v = 1.0 - c
    return np.array(
        [
            [c + kx * kx * v, kx * ky * v - kz * s, kx * kz * v + ky * s],
            [ky * kx * v + kz * s, c + ky * ky * v, ky * kz * v - kx * s],
            [kz * kx * v - ky * s, kz * ky * v + kx * s, c + kz * kz * v],
        ]
    )


def matrix_to_rotvec(m: np.ndarray) -> np.ndarray:
    """3x3 rotation matrix -> rotation vector with angle in [0, pi]."""
    m00, m01, m02 = float(m[0, 0]), float(m[0, 1]), float(m[0, 2])
    m10, m11, m12 = float(m[1, 0]), float(m[1, 1]), float(m[1, 2])
    m20, m21, m22 = float(m[2, 0]), float(m[2, 1]), float(m[2, 2])
    wx, wy, wz = m21 - m12, m02 - m20, m10 - m01
    cos_angle = max(-1.0, min(1.0, (m00 + m11 + m22 - 1.0) / 2.0))
    # atan2 stays well conditioned near 0 and pi, where acos loses half the digits.
    angle = math.atan2(0.5 * math.sqrt(wx * wx + wy * wy + wz * wz), cos_angle)
    if angle < 1e-9:
        return np.array([wx / 2.0, wy / 2.0, wz / 2.0])
    if angle > math.pi - 1e-3:
        # Near pi the antisymmetric part vanishes: the axis comes from the symmetric
        # part, (R + R^T)/2 = cos(angle) I + (1 - cos(angle)) k k^T.
        sym = np.array(
            [
                [m00, (m01 + m10) / 2.0, (m02 + m20) / 2.0],
                [(m01 + m10) / 2.0, m11, (m12 + m21) / 2.0],
                [(m02 + m20) / 2.0, (m12 + m21) / 2.0, m22],
            ]
        )
        kk = (sym - cos_angle * np.eye(3)) / (1.0 - cos_angle)
        i = int(np.argmax(np.diag(kk)))
        axis = kk[:, i] / math.sqrt(max(kk[i, i], 1e-300))
        axis /= np.linalg.norm(axis)
        # Resolve the sign from the (tiny) antisymmetric part when it carries one.
        if wx * axis[0] + wy * axis[1] + wz * axis[2] < 0.0:
            axis = -axis
        return axis * angle
    k = angle / (2.0 * math.sin(angle))
    return np.array([wx * k, wy * k, wz * k])


def closest_rotvec(r: Sequence[float], reference: Sequence[float]) -> np.ndarray:
    """The rotation vector equivalent to ``r`` (angle shifted by 2*pi) closest to ``reference``.

    Keeps a streamed pose continuous, as the controller does, instead of flipping
    sign when the angle passes pi.
    """
    r = np.asarray(r, dtype=float)
    angle = float(np.linalg.norm(r))
    if angle < 1e-12:
        return r
    alternative = r * (1.0 - 2.0 * math.pi / angle)
    ref = np.asarray(reference, dtype=float)
    if np.linalg.norm(alternative - ref) < np.linalg.norm(r - ref):
        return alternative
    return r


def pose_to_matrix(pose: Sequence[float]) -> np.ndarray:
    """UR pose -> 4x4 homogeneous transform."""
    t = np.eye(4)
    t[:3, :3] = rotvec_to_matrix(pose[3:6])
    t[:3, 3] = pose[:3]
    return t


def matrix_to_pose(t: np.ndarray) -> np.ndarray:
    """4x4 homogeneous transform -> UR pose."""
    return np.concatenate([t[:3, 3], matrix_to_rotvec(t[:3, :3])])


def pose_trans(p_from: Sequence[float], p_from_to: Sequence[float]) -> np.ndarray:
    """URScript ``pose_trans``: compose two poses."""
    return matrix_to_pose(pose_to_matrix(p_from) @ pose_to_matrix(p_from_to))


def pose_inv(pose: Sequence[float]) -> np.ndarray:
    """URScript ``pose_inv``."""
    return matrix_to_pose(np.linalg.inv(pose_to_matrix(pose)))


def _dh(theta: float, d: float, a: float, alpha: float) -> np.ndarray:
    ct, st = math.cos(theta), math.sin(theta)
    ca, sa = math.cos(alpha), math.sin(alpha)
    return np.array(
        [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0.0, sa, ca, d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def joint_frames(q: Sequence[float]) -> list[np.ndarray]:
    """Base-frame transforms of frames 0..6 (0 = base, 6 = tool flange)."""
    frames = [np.eye(4)]
    for i in range(6):
        frames.append(frames[-1] @ _dh(q[i], UR5_DH_D[i], UR5_DH_A[i], UR5_DH_ALPHA[i]))
    return frames


def forward_kinematics(q: Sequence[float], tcp_offset: Sequence[float] | None = None) -> np.ndarray:
    """TCP transform (4x4) for joints ``q`` and a TCP offset from the flange."""
    flange = joint_frames(q)[-1]
    if tcp_offset is None:
        return flange
    return flange @ pose_to_matrix(tcp_offset)


def elbow_position(q: Sequence[float]) -> np.ndarray:
    """Base-frame position of the elbow joint (origin of DH frame 2)."""
    return joint_frames(q)[2][:3, 3]


def jacobian(q: Sequence[float], tcp_offset: Sequence[float] | None = None) -> np.ndarray:
    """Geometric 6x6 Jacobian (linear rows first) of the TCP in the base frame."""
    frames = joint_frames(q)
    tip = frames[-1] if tcp_offset is None else frames[-1] @ pose_to_matrix(tcp_offset)
    return _jacobian_from_frames(frames, tip[:3, 3])


def _jacobian_from_frames(frames: list[np.ndarray], p: np.ndarray) -> np.ndarray:
    jac = np.zeros((6, 6))
    for i in range(6):
        z = frames[i][:3, 2]
        o = frames[i][:3, 3]
        jac[:3, i] = np.cross(z, p - o)
        jac[3:, i] = z
    return jac


def pose_error(target: np.ndarray, current: np.ndarray) -> np.ndarray:
    """6-vector (position error, base-frame rotation-vector error) from current to target."""
    dp = target[:3, 3] - current[:3, 3]
    dr = matrix_to_rotvec(target[:3, :3] @ current[:3, :3].T)
    return np.concatenate([dp, dr])


def analytic_ik_solutions(flange: np.ndarray) -> list[tuple[float, ...]]:
    """All closed-form UR5 joint solutions (up to 8) for a 4x4 flange transform.

    The standard UR geometric solution (shoulder, wrist 2, wrist 3, then the
    planar shoulder-elbow-wrist 1 chain); wrist singularities (sin q5 = 0) give
    no q6 and are left out, the caller falls back to damped least squares there.
    """
    d1, d4, d5, d6 = UR5_DH_D[0], UR5_DH_D[3], UR5_DH_D[4], UR5_DH_D[5]
    a2, a3 = UR5_DH_A[1], UR5_DH_A[2]
    t = flange
    nx, ny, nz = t[0, 0], t[1, 0], t[2, 0]
    ox, oy, oz = t[0, 1], t[1, 1], t[2, 1]
    ax, ay, az = t[0, 2], t[1, 2], t[2, 2]
    px, py, pz = t[0, 3], t[1, 3], t[2, 3]
    big_a = d6 * ay - py
    big_b = d6 * ax - px
    r = big_a * big_a + big_b * big_b
    if r < d4 * d4:
        return []
    base = math.atan2(-big_b, big_a)
    spread = math.acos(max(-1.0, min(1.0, d4 / math.sqrt(r))))
    solutions = []
    for q1 in (base + spread, base - spread):
        s1, c1 = math.sin(q1), math.cos(q1)
        c5 = (px * s1 - py * c1 - d4) / d6
        if abs(c5) > 1.0 + 1e-12:
            continue
        acos5 = math.acos(max(-1.0, min(1.0, c5)))
        for q5 in (acos5, -acos5):
            s5 = math.sin(q5)
            if abs(s5) < 1e-10:
                continue
            c5 = math.cos(q5)
            q6 = math.atan2(-(ox * s1 - oy * c1) / s5, (nx * s1 - ny * c1) / s5)
            s6, c6 = math.sin(q6), math.cos(q6)
            x04x = -s5 * (ax * c1 + ay * s1) - c5 * (s6 * (ox * c1 + oy * s1) - c6 * (nx * c1 + ny * s1))
            x04y = c5 * (nz * c6 - oz * s6) - az * s5
            p13x = (
                d5 * (s6 * (nx * c1 + ny * s1) + c6 * (ox * c1 + oy * s1))
                - d6 * (ax * c1 + ay * s1)
                + px * c1
                + py * s1
            )
            p13y = pz - d1 - d6 * az + d5 * (oz * c6 + nz * s6)
            c3 = (p13x * p13x + p13y * p13y - a2 * a2 - a3 * a3) / (2.0 * a2 * a3)
            if abs(c3) > 1.0 + 1e-12:
                continue
            acos3 = math.acos(max(-1.0, min(1.0, c3)))
            for q3 in (acos3, -acos3):
                s3 = math.sin(q3)
                c3 = math.cos(q3)
                denom = a2 * a2 + a3 * a3 + 2.0 * a2 * a3 * c3
                k1, k2 = a2 + a3 * c3, a3 * s3
                q2 = math.atan2((k1 * p13y - k2 * p13x) / denom, (k1 * p13x + k2 * p13y) / denom)
                c23, s23 = math.cos(q2 + q3), math.sin(q2 + q3)
                q4 = math.atan2(c23 * x04y - s23 * x04x, x04x * c23 + x04y * s23)
                solutions.append((q1, q2, q3, q4, q5, q6))
    return solutions


def _unwrap_near(q: Sequence[float], reference: Sequence[float]) -> list[float]:
    """Shift each joint by multiples of 2*pi to lie closest to ``reference``."""
    two_pi = 2.0 * math.pi
    return [r + (v - r + math.pi) % two_pi - math.pi for v, r in zip(q, reference, strict=True)]


def inverse_kinematics(
    target: np.ndarray,
    q_near: Sequence[float],
    tcp_offset: Sequence[float] | None = None,
    max_iterations: int = 100,
    tolerance: float = 1e-10,
    damping: float = 1e-3,
) -> tuple[np.ndarray, bool]:
    """Joints reaching the 4x4 TCP ``target`` nearest ``q_near``; returns ``(q, converged)``.

    The closed-form solutions are tried first (exact, and cheap enough to run
    every control cycle); damped least squares seeded at ``q_near`` covers the
    wrist singularity where the closed form has no answer.
    """
    ref = [float(v) for v in q_near]
    flange = target if tcp_offset is None else target @ np.linalg.inv(pose_to_matrix(tcp_offset))
    candidates = [_unwrap_near(q, ref) for q in analytic_ik_solutions(flange)]
    if candidates:
        best = min(candidates, key=lambda q: sum((a - b) ** 2 for a, b in zip(q, ref, strict=True)))
        return np.array(best), True
    q = np.array(ref)
    lam2 = damping * damping
    for _ in range(max_iterations):
        frames = joint_frames(q)
        err = pose_error(flange, frames[-1])
        if float(err @ err) < tolerance:
            return q, True
        jac = _jacobian_from_frames(frames, frames[-1][:3, 3])
        step = jac.T @ np.linalg.solve(jac @ jac.T + lam2 * np.eye(6), err)
        norm = float(np.linalg.norm(step))
        if norm > 0.5:
            step *= 0.5 / norm
        q = q + step
    err = pose_error(flange, forward_kinematics(q))
    return q, bool(float(err @ err) < tolerance * 100.0)
