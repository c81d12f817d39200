"""The Lie group SE(3) for the filter: exp and log, hat and vee, adjoints and the right Jacobian, in pure JAX.

Tangent vectors are ``xi = (rho, phi)`` (6,): the translation part ``rho`` first (mm), the rotation part
``phi`` (rad) second, so a body twist ``(v mm/s, omega rad/s)`` times ``dt`` is a tangent vector. Group
elements are 4x4 homogeneous transforms in mm. Perturbations are on the right, ``X = Xbar Exp(xi)``: ``xi``
lives in the body frame of ``Xbar``. Every function takes one element (``vmap`` for batches) and goes
through ``jit``, ``jvp`` and ``grad`` without NaN at the identity (Taylor branches near zero angle); the
SO(3) exp is :func:`mjx_push.geometry.rotvec_to_matrix`, the log :func:`so3_log` (rotations up to ~3 rad).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from mjx_push import geometry

#: Terms of the series that gives the SE(3) Jacobian (``sum ad^n / (n + 1)!``): below 1e-9 relative
#: for rotations up to pi, so float32 and float64 both get it to rounding.
JACOBIAN_TERMS = 20
#: Below this squared angle (rad^2) the closed forms switch to their Taylor series: no 0 / 0, and no float32
#: cancellation in ``1 - cos``; the series' first dropped term is below 1e-8 relative there.
SMALL_ANGLE2 = 0.04
#: Below this squared sine the rotation log uses the series of ``asin(x) / x`` (dropped term < 1e-12).
SMALL_SIN2 = 1e-4


def skew(w):
    """The 3x3 cross-product matrix ``w^`` of ``w (3,)``: ``skew(w) @ v == cross(w, v)``."""
    w = jnp.asarray(w)
    z = jnp.zeros_like(w[0])
    return jnp.stack(
        [jnp.stack([z, -w[2], w[1]]), jnp.stack([w[2], z, -w[0]]), jnp.stack([-w[1], w[0], z])],
    )


def hat(xi):
    """The 4x4 twist matrix of ``xi = (rho, phi)``: ``[[phi^, rho], [0, 0]]``; ``expm(hat(xi)) == exp(xi)``."""
    xi = jnp.asarray(xi)
    top = jnp.concatenate([skew(xi[3:]), xi[:3, None]], -1)
    return jnp.concatenate([top, jnp.zeros((1, 4), xi.dtype)], 0)


def vee(Xi):
    """Inverse of :func:`hat`: ``(rho, phi)`` of a 4x4 twist matrix."""
    Xi = jnp.asarray(Xi)
    return jnp.stack([Xi[0, 3], Xi[1, 3], Xi[2, 3], Xi[2, 1], Xi[0, 2], Xi[1, 0]])


def _so3_left_jacobian(phi):
    """``J_l(phi) = I + (1 - cos t) / t^2 phi^ + (t - sin t) / t^3 phi^^2`` (Taylor series near ``t = 0``)."""
    t2 = jnp.sum(phi * phi)
    small = t2 < SMALL_ANGLE2
    t2s = jnp.where(small, 1.0, t2)
    t = jnp.sqrt(t2s)
    b = jnp.where(small, 0.5 - t2 / 24.0 + t2 * t2 / 720.0, (1.0 - jnp.cos(t)) / t2s)
    c = jnp.where(small, 1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0, (t - jnp.sin(t)) / (t2s * t))
    K = skew(phi)
    return jnp.eye(3, dtype=phi.dtype) + b * K + c * (K @ K)


def _so3_left_jacobian_inv(phi):
    """``J_l(phi)^-1 = I - phi^ / 2 + (1 - (t / 2) cot(t / 2)) / t^2 phi^^2``, finite up to ``t = pi``."""
    t2 = jnp.sum(phi * phi)
    small = t2 < SMALL_ANGLE2
    t2s = jnp.where(small, 1.0, t2)
    h = 0.5 * jnp.sqrt(t2s)
    c = jnp.where(small, 1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30240.0, (1.0 - h * jnp.cos(h) / jnp.sin(h)) / t2s)
    K = skew(phi)
    return jnp.eye(3, dtype=phi.dtype) - 0.5 * K + c * (K @ K)


def exp(xi):
    """``Exp: R^6 -> SE(3)``: ``[[R, J_l(phi) rho], [0, 1]]`` with ``R = Exp(phi)`` (Rodrigues)."""
    xi = jnp.asarray(xi)
    if not jnp.issubdtype(xi.dtype, jnp.floating):
        xi = xi.astype(jnp.float32)
    R = geometry.rotvec_to_matrix(xi[3:])
    return geometry.make_transform(R, _so3_left_jacobian(xi[3:]) @ xi[:3])


def so3_log(R):
    """Rotation vector of ``R``: ``axis * angle`` from ``(R - R^T) / 2 = sin(angle) axis^``.

    Accurate to rounding times ``1 / sin(angle)``, so for angles up to ~3 rad (contact poses turn far less;
    :func:`mjx_push.geometry.matrix_to_rotvec` is the slower form that is exact at pi too).
    """
    s = 0.5 * jnp.stack([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    n2 = jnp.sum(s * s)
    c = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)
    small = (n2 < SMALL_SIN2) & (c > 0)
    n2s = jnp.where(small, 1.0, n2)
    n = jnp.sqrt(n2s)
    factor = jnp.where(small, 1.0 + n2 / 6.0 + 0.075 * n2 * n2, jnp.arctan2(n, c) / n)  # angle / sin(angle)
    return factor * s


def log(T):
    """``Log: SE(3) -> R^6``, the inverse of :func:`exp`: ``(J_l(phi)^-1 t, phi)``, ``phi = so3_log(R)``."""
    T = jnp.asarray(T)
    phi = so3_log(T[:3, :3])
    return jnp.concatenate([_so3_left_jacobian_inv(phi) @ T[:3, 3], phi])


def inverse(T):
    """The inverse transform (exact: ``R^T``)."""
    return geometry.inverse(T)


def between(A, B):
    """``Log(A^-1 B)``: ``B`` seen from ``A`` in ``A``'s tangent space (``B = A Exp(between(A, B))``)."""
    return log(geometry.compose(geometry.inverse(A), B))


def adjoint(T):
    """The 6x6 adjoint ``Ad(T) = [[R, t^ R], [0, R]]``: ``T Exp(xi) T^-1 == Exp(Ad(T) xi)``."""
    T = jnp.asarray(T)
    R, t = T[:3, :3], T[:3, 3]
    top = jnp.concatenate([R, skew(t) @ R], -1)
    bottom = jnp.concatenate([jnp.zeros_like(R), R], -1)
    return jnp.concatenate([top, bottom], 0)


def ad(xi):
    """The 6x6 small adjoint ``ad(xi) = [[phi^, rho^], [0, phi^]]`` (the Lie bracket ``[xi, .]``)."""
    xi = jnp.asarray(xi)
    P, Rh = skew(xi[3:]), skew(xi[:3])
    top = jnp.concatenate([P, Rh], -1)
    bottom = jnp.concatenate([jnp.zeros_like(P), P], -1)
    return jnp.concatenate([top, bottom], 0)


def left_jacobian(xi):
    """``J_l(xi) = sum_n ad(xi)^n / (n + 1)!``: ``Exp(xi + d) ~ Exp(J_l(xi) d) Exp(xi)`` for small ``d``."""
    A = ad(jnp.asarray(xi))
    eye = jnp.eye(6, dtype=A.dtype)

    def horner(acc, n):  # acc <- I + A acc / (n + 1), from the innermost term out
        return eye + (A @ acc) / (n + 1.0), None

    ns = jnp.arange(JACOBIAN_TERMS, 0, -1, dtype=A.dtype)
    acc, _ = jax.lax.scan(horner, eye, ns)
    return acc


def right_jacobian(xi):
    """``J_r(xi) = J_l(-xi)``: ``Exp(xi + d) ~ Exp(xi) Exp(J_r(xi) d)`` for small ``d``."""
    return left_jacobian(-jnp.asarray(xi))
