"""Gradient estimators of the batch-mean objective ``F(theta) = mean_i L_i(theta)`` over a batch of trials.

Every estimator evaluates the *same* trials (same placements, physics draws and
perception-noise keys: common random numbers), so their differences are the
estimators', not the batch's:

* :func:`pathwise_plan` -- forward mode: one ``jax.jvp`` row per (trial, free
  coordinate that trial depends on), i.e. ``jacfwd`` spread over rows so that one
  compiled function serves any number of coordinates. Exact derivative of the
  simulated (piecewise smooth) objective; blind to status changes and jumps.
* :func:`smoothed_plan` -- antithetic Gaussian perturbations: ``pairs`` draws
  ``eps ~ N(0, I)`` per trial, rows at ``theta +- sigma eps``, and
  ``g = mean (L(theta + sigma eps) - L(theta - sigma eps)) / (2 sigma) * eps``: an
  unbiased estimate of the gradient of the *smoothed* objective
  ``E_eps F(theta + sigma eps)`` (vmapped: all rows in one call).
* :func:`fd_plan` -- central finite differences, ``(F(theta + h e_j) - F(theta - h e_j)) / 2h``
  per coordinate: the reference of the estimator check (and usable for training when
  there are few coordinates).

With per-surface gain sets a trial depends only on its set's block of ``theta``;
rows are made only for the coordinates a trial depends on (and perturbations are
zero elsewhere), which is exact and saves rows. Each plan's ``finish`` turns the
scores into a :class:`GradResult`; :func:`~mjx_push.tuning.problem.execute` runs
several plans in one primal and one jvp call.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .problem import Eval, Plan, Rows, execute

ESTIMATOR_NAMES = ("pathwise", "smoothed", "fd")


@dataclasses.dataclass
class GradResult:
    name: str
    value: float  # estimate of F(theta) (pathwise: exact; smoothed: mean of the +- rows; fd: mean of all rows)
    grad: np.ndarray  # (d,)
    se: np.ndarray  # (d,) standard error of each coordinate over trials / perturbations
    rows: int  # plain trial evaluations
    jvp_rows: int  # forward-mode trial evaluations
    n_bad: int  # rows dropped for non-finite scores or tangents
    per_trial: np.ndarray | None = None  # (B, d) per-trial contributions (pathwise / fd), for diagnostics
    eval: Eval | None = None

    def summary(self) -> dict:
        return {"name": self.name, "value": float(self.value), "grad": self.grad.tolist(),
                "se": self.se.tolist(), "rows": self.rows, "jvp_rows": self.jvp_rows, "n_bad": self.n_bad}


def _tile(theta, n):
    return np.broadcast_to(np.asarray(theta, np.float64), (n, len(theta))).copy()


def value_plan(theta, rows: Rows, label="value") -> Plan:
    """Score ``rows`` at ``theta``; ``finish`` returns the :class:`Eval`."""
    return Plan(_tile(theta, rows.n), rows, None, lambda ev, d: ev, label)


def pathwise_plan(problem, theta, rows: Rows) -> Plan:
    """Forward-mode rows: trial ``i`` x coordinate ``j`` (where ``i`` depends on ``j``), tangent ``e_j``."""
    d = len(theta)
    aff = problem.param.affects(rows.set_idx)  # (B, d)
    ti, tj = np.nonzero(aff)
    tang = np.zeros((len(ti), d))
    tang[np.arange(len(ti)), tj] = 1.0
    B = rows.n

    def finish(ev: Eval, dloss):
        J = np.zeros((B, d))
        ok = np.isfinite(dloss)
        J[ti[ok], tj[ok]] = dloss[ok]
        first = np.unique(ti, return_index=True)[1]
        vals = ev.loss[first]
        good = np.isfinite(vals)
        return GradResult("pathwise", float(np.mean(vals[good])), J.mean(0), J.std(0, ddof=1) / np.sqrt(B)
                          if B > 1 else np.zeros(d), 0, len(ti), int((~ok).sum()), J, ev.take(first))

    return Plan(_tile(theta, len(ti)), rows.take(ti), tang, finish, "pathwise")


def smoothed_plan(problem, theta, rows: Rows, sigma: float, pairs: int, rng: np.random.Generator) -> Plan:
    """Antithetic rows ``theta +- sigma eps`` (``pairs`` per trial); ``finish`` gives the smoothed gradient."""
    d = len(theta)
    B = rows.n
    aff = problem.param.affects(rows.set_idx).astype(np.float64)  # (B, d)
    eps = rng.standard_normal((B, pairs, d)) * aff[:, None, :]
    th = np.asarray(theta, np.float64)
    plus = th + sigma * eps
    minus = th - sigma * eps
    thetas = np.stack([plus, minus], 2).reshape(B * pairs * 2, d)  # trial-major, then pair, then sign
    r = rows.repeat(pairs * 2)

    def finish(ev: Eval, _):
        L = ev.loss.reshape(B, pairs, 2)
        ok = np.all(np.isfinite(L), -1)
        diff = np.where(ok, (L[..., 0] - L[..., 1]) / (2 * sigma), 0.0)
        g_s = diff[..., None] * eps  # (B, pairs, d)
        n = max(int(ok.sum()), 1)
        grad = g_s.sum((0, 1)) / n
        flat = g_s[ok]
        se = flat.std(0, ddof=1) / np.sqrt(n) if n > 1 else np.zeros(d)
        val = float(np.mean(L[ok])) if ok.any() else float("nan")
        return GradResult("smoothed", val, grad, se, B * pairs * 2, 0, int((~ok).sum()) * 2)

    return Plan(thetas, r, None, finish, "smoothed")


def fd_plan(problem, theta, rows: Rows, h: float) -> Plan:
    """Central differences along each coordinate, on the trials that depend on it."""
    d = len(theta)
    B = rows.n
    aff = problem.param.affects(rows.set_idx)
    ti, tj = np.nonzero(aff)
    th = np.asarray(theta, np.float64)
    n = len(ti)
    thetas = np.repeat(th[None], 2 * n, 0)
    thetas[2 * np.arange(n), tj] += h
    thetas[2 * np.arange(n) + 1, tj] -= h
    r = rows.take(np.repeat(ti, 2))

    def finish(ev: Eval, _):
        L = ev.loss.reshape(n, 2)
        ok = np.all(np.isfinite(L), -1)
        D = np.zeros((B, d))
        D[ti[ok], tj[ok]] = (L[ok, 0] - L[ok, 1]) / (2 * h)
        val = float(np.mean(L[ok])) if ok.any() else float("nan")
        return GradResult(f"fd(h={h:g})", val, D.mean(0), D.std(0, ddof=1) / np.sqrt(B) if B > 1 else np.zeros(d),
                          2 * n, 0, int((~ok).sum()) * 2, D)

    return Plan(thetas, r, None, finish, f"fd(h={h:g})")


def make_plan(problem, name: str, theta, rows: Rows, sigma: float, pairs: int, rng) -> Plan:
    """The training estimator ``name`` (``pathwise`` | ``smoothed`` | ``fd``, step ``sigma``) as a plan."""
    if name == "pathwise":
        return pathwise_plan(problem, theta, rows)
    if name == "smoothed":
        return smoothed_plan(problem, theta, rows, sigma, pairs, rng)
    if name == "fd":
        return fd_plan(problem, theta, rows, sigma)
    raise ValueError(f"estimator: {name!r} is not one of {list(ESTIMATOR_NAMES)}")


def estimate(problem, name: str, theta, rows: Rows, sigma: float = 0.1, pairs: int = 2, rng=None,
             primal_via_jvp: bool = False) -> GradResult:
    """One gradient estimate (a convenience around :func:`make_plan` and ``execute``)."""
    rng = rng if rng is not None else np.random.default_rng(0)
    return execute(problem, [make_plan(problem, name, theta, rows, sigma, pairs, rng)], primal_via_jvp)[0]


def cosine(a, b) -> float:
    na, nb = np.linalg.norm(a), np.linalg.norm(b)
    if na == 0 or nb == 0:
        return 1.0 if na == nb else 0.0
    return float(np.dot(a, b) / (na * nb))


def snr(g: GradResult) -> float:
    """Signal-to-noise ratio of an estimate, ``|grad| / |se|``: below about 1 it is mostly noise."""
    n, e = np.linalg.norm(g.grad), np.linalg.norm(g.se)
    return float(n / e) if e > 0 else float("inf")


def cosine_ceiling(a: GradResult, b: GradResult) -> float:
    """The cosine two unbiased estimates of one gradient would have on average, given their noise alone.

    ``E[g_a . g_b] = |g|^2`` for independent noise, and ``|g|^2`` is estimated from each as
    ``|g_x|^2 - |se_x|^2`` (their geometric mean). A measured cosine near this ceiling is as good as
    the batch allows; far below it, the estimators disagree.
    """
    na2, nb2 = float(np.sum(a.grad ** 2)), float(np.sum(b.grad ** 2))
    if na2 == 0 or nb2 == 0:
        return 1.0 if na2 == nb2 else 0.0
    s2 = np.sqrt(max(na2 - float(np.sum(a.se ** 2)), 0.0) * max(nb2 - float(np.sum(b.se ** 2)), 0.0))
    return float(s2 / np.sqrt(na2 * nb2))


def rel_error(a, ref) -> float:
    """``|a - ref| / |ref|`` (inf when the reference is 0 and ``a`` is not)."""
    n = np.linalg.norm(ref)
    e = np.linalg.norm(np.asarray(a) - np.asarray(ref))
    return float(e / n) if n > 0 else (0.0 if e == 0 else float("inf"))
