"""An independent NumPy (float64) reference of SE(3) and of the discriminative filter, for the continuous tests.

Exp is SciPy's matrix exponential of the 4x4 twist matrix, the right Jacobian comes from SciPy's Frechet
derivative of that exponential, Log is the closed form through the rotation's axis and angle: none of
these share code with ``mjx_push.continuous``.
"""

import numpy as np
import scipy.linalg as sl


def hat3(w):
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def hat(xi):
    X = np.zeros((4, 4))
    X[:3, :3] = hat3(xi[3:])
    X[:3, 3] = xi[:3]
    return X


def vee(X):
    return np.array([X[0, 3], X[1, 3], X[2, 3], X[2, 1], X[0, 2], X[1, 0]])


def exp(xi):
    return sl.expm(hat(np.asarray(xi, np.float64)))


def log(T):
    """Closed-form SE(3) log (rotation angle below pi)."""
    T = np.asarray(T, np.float64)
    R, t = T[:3, :3], T[:3, 3]
    s = 0.5 * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    th = np.arctan2(np.linalg.norm(s), 0.5 * (np.trace(R) - 1.0))
    phi = s * (th / np.sin(th) if th > 1e-9 else 1.0)
    K = hat3(phi)
    if th > 1e-6:
        V = np.eye(3) + (1 - np.cos(th)) / th**2 * K + (th - np.sin(th)) / th**3 * K @ K
    else:
        V = np.eye(3) + 0.5 * K
    return np.r_[np.linalg.solve(V, t), phi]


def adjoint(T):
    R, t = T[:3, :3], T[:3, 3]
    A = np.zeros((6, 6))
    A[:3, :3] = R
    A[:3, 3:] = hat3(t) @ R
    A[3:, 3:] = R
    return A


def right_jacobian(xi):
    """``J_r`` column by column: ``Exp(xi)^-1 dExp(xi + h e_k)/dh`` (SciPy's exact Frechet derivative)."""
    H = hat(np.asarray(xi, np.float64))
    E = sl.expm(H)
    cols = [vee(np.linalg.solve(E, sl.expm_frechet(H, hat(np.eye(6)[k]), compute_expm=False))) for k in range(6)]
    return np.stack(cols, 1)


def predict(process_cov, mean, cov, twist, dt):
    s = np.asarray(twist, np.float64) * dt
    dT = exp(s)
    A = adjoint(np.linalg.inv(dT))
    J = right_jacobian(s)
    return mean @ dT, A @ cov @ A.T + dt * J @ process_cov @ J.T


def update(prior_mean, prior_prec, mean, cov, Z, R, branches=None):
    """The discriminative update; ``branches`` (a list) collects whether the prior fallback was taken."""
    r = log(np.linalg.inv(mean) @ Z)
    Jr = right_jacobian(r)
    L = Jr.T @ np.linalg.inv(R) @ Jr
    rp = log(np.linalg.inv(mean) @ prior_mean)
    Jp = right_jacobian(rp)
    Sp = Jp.T @ prior_prec @ Jp
    ev = np.linalg.eigvalsh(0.5 * (L - Sp + (L - Sp).T))
    fallback = not ev[0] > 1e-6 * np.abs(ev).max()
    if fallback:
        L = L + Sp
    if branches is not None:
        branches.append(fallback)
    P = np.linalg.inv(np.linalg.inv(cov) + L - Sp)
    d = P @ (L @ r - Sp @ rp)
    Jd = right_jacobian(d)
    return mean @ exp(d), Jd @ P @ Jd.T


def run(params, mean, cov, twists, dts, Zs, Rs, branches=None):
    """``params``: ``(process_cov, prior_mean, prior_prec)`` as NumPy arrays; returns the list of beliefs."""
    proc, pm, pp = (np.asarray(a, np.float64) for a in params)
    mean, cov = np.asarray(mean, np.float64), np.asarray(cov, np.float64)
    out = []
    for tw, dt, Z, R in zip(twists, dts, Zs, Rs, strict=True):
        mean, cov = predict(proc, mean, cov, tw, dt)
        mean, cov = update(pm, pp, mean, cov, np.asarray(Z, np.float64), np.asarray(R, np.float64), branches)
        out.append((mean, cov))
    return out
