"""An independent NumPy (float64) reference of SE(3) and of the discriminative filter, for the continuous tests.

Two references of each map: SciPy's matrix exponential of the 4x4 twist matrix (:func:`expm`) and its
Frechet derivative (:func:`right_jacobian_expm`), and the textbook closed forms (:func:`exp`, :func:`log`,
and :func:`right_jacobian` from Barfoot's ``Q`` matrix), which the filter reference uses because they are
fast; the tests check the closed forms against SciPy. None of it shares code with ``mjx_push.continuous``
(whose Jacobian is a series in ``ad``).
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


def expm(xi):
    return sl.expm(hat(np.asarray(xi, np.float64)))


def _so3_jl(phi):
    th = np.linalg.norm(phi)
    K = hat3(phi)
    if th < 1e-5:
        return np.eye(3) + 0.5 * K + K @ K / 6.0
    return np.eye(3) + (1 - np.cos(th)) / th**2 * K + (th - np.sin(th)) / th**3 * K @ K


def exp(xi):
    """Rodrigues' rotation and ``J_l(phi) rho``."""
    xi = np.asarray(xi, np.float64)
    phi = xi[3:]
    th = np.linalg.norm(phi)
    K = hat3(phi)
    R = np.eye(3) + (np.sin(th) / th if th > 1e-12 else 1.0) * K
    R = R + ((1 - np.cos(th)) / th**2 if th > 1e-6 else 0.5) * K @ K
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, _so3_jl(phi) @ xi[:3]
    return T


def log(T):
    """Closed-form SE(3) log (rotation angle below pi)."""
    T = np.asarray(T, np.float64)
    R, t = T[:3, :3], T[:3, 3]
    s = 0.5 * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    th = np.arctan2(np.linalg.norm(s), 0.5 * (np.trace(R) - 1.0))
    phi = s * (th / np.sin(th) if th > 1e-9 else 1.0)
    return np.r_[np.linalg.solve(_so3_jl(phi), t), phi]


def adjoint(T):
    R, t = T[:3, :3], T[:3, 3]
    A = np.zeros((6, 6))
    A[:3, :3] = R
    A[:3, 3:] = hat3(t) @ R
    A[3:, 3:] = R
    return A


def right_jacobian(xi):
    """``J_r(xi) = J_l(-xi) = [[J, Q], [0, J]]`` with Barfoot's (2017, eq. 7.86) closed form of ``Q``."""
    xi = -np.asarray(xi, np.float64)
    rho, phi = hat3(xi[:3]), hat3(xi[3:])
    th = np.linalg.norm(xi[3:])
    if th < 1e-3:  # the coefficients' limits; the terms they multiply are O(th^2) and smaller
        c1, c2, c3 = 1 / 6 - th**2 / 120, 1 / 24 - th**2 / 720, 1 / 120 - th**2 / 2520
    else:
        c1 = (th - np.sin(th)) / th**3
        c2 = (th**2 + 2 * np.cos(th) - 2) / (2 * th**4)
        c3 = (2 * th - 3 * np.sin(th) + th * np.cos(th)) / (2 * th**5)
    Q = 0.5 * rho + c1 * (phi @ rho + rho @ phi + phi @ rho @ phi)
    Q = Q + c2 * (phi @ phi @ rho + rho @ phi @ phi - 3 * phi @ rho @ phi)
    Q = Q + c3 * (phi @ rho @ phi @ phi + phi @ phi @ rho @ phi)
    J = np.zeros((6, 6))
    J[:3, :3] = J[3:, 3:] = _so3_jl(xi[3:])
    J[:3, 3:] = Q
    return J


def right_jacobian_expm(xi):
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
