"""Gradient estimators of the batch-mean objective ``F(theta) = mean_i L_i(theta)`` over a batch of trials.

Every estimator evaluates the *same* trials (same placements, physics draws and
perception-noise keys: common random numbers), so their differences are the
estimators', not the batch's:

* :func:`pathwise_plan` -- the exact derivative of the simulated (piecewise smooth) objective, blind to
  status changes and jumps. Forward mode: one ``jax.jvp`` row per (trial, free coordinate that trial
  depends on), i.e. ``jacfwd`` spread over rows so that one compiled function serves any number of
  coordinates. Reverse mode (``reverse=True``): one backward pass per trial for every coordinate.
  ``smoothing`` (the ``smoothed_pathwise`` estimator): contacts from distance in the derivatives only
  (:class:`mjx_push.mjx_adapter.ContactSmoothing`), so separated tip-object pairs carry a gradient too;
  the simulated trials, and the objective's value, are unchanged.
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
several plans in one primal, one jvp and one vjp call. Rows whose loss or derivative is not finite
are dropped from the mean and counted (``n_bad``), so no NaN reaches the optimiser.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from mjx_push import mjx_adapter

from .problem import Eval, Plan, Rows, execute

ESTIMATOR_NAMES = ("pathwise", "smoothed_pathwise", "smoothed", "fd")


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
    vjp_rows: int = 0  # reverse-mode trial evaluations

    def summary(self) -> dict:
        return {
            "name": self.name,
            "value": float(self.value),
            "grad": self.grad.tolist(),
            "se": self.se.tolist(),
            "rows": self.rows,
            "jvp_rows": self.jvp_rows,
            "vjp_rows": self.vjp_rows,
            "n_bad": self.n_bad,
        }


def _tile(theta, n):
    return np.broadcast_to(np.asarray(theta, np.float64), (n, len(theta))).copy()


def value_plan(theta, rows: Rows, label="value") -> Plan:
    """Score ``rows`` at ``theta``; ``finish`` returns the :class:`Eval`."""
    return Plan(_tile(theta, rows.n), rows, None, lambda ev, d: ev, label)


def _masked_mean(name, J, vals, ok, ev, rows=0, jvp_rows=0, vjp_rows=0) -> GradResult:
    """The mean of the per-trial derivatives ``J`` (B, d) over the trials ``ok`` (finite loss and derivative)."""
    B, d = J.shape
    J = np.where(ok[:, None], J, 0.0)
    n = int(ok.sum())
    grad = J.sum(0) / max(n, 1)
    se = J[ok].std(0, ddof=1) / np.sqrt(n) if n > 1 else np.zeros(d)
    val = float(np.mean(vals[ok])) if n else float("nan")
    return GradResult(name, val, grad, se, rows, jvp_rows, B - n, J, ev, vjp_rows)


def pathwise_plan(
    problem, theta, rows: Rows, reverse: bool = False, smoothing: mjx_adapter.ContactSmoothing | None = None
) -> Plan:
    """Exact derivatives of each trial's loss: forward-mode rows (trial ``i`` x coordinate ``j`` that ``i``
    depends on, tangent ``e_j``) or, with ``reverse``, one reverse-mode row per trial."""
    d = len(theta)
    aff = problem.param.affects(rows.set_idx)  # (B, d)
    B = rows.n
    name = "pathwise" if smoothing is None else "smoothed_pathwise"
    if reverse:

        def finish_rev(ev: Eval, dtheta):
            J = np.where(aff, dtheta, 0.0)
            ok = np.all(np.isfinite(J), 1) & np.isfinite(ev.loss)
            return _masked_mean(name, J, ev.loss, ok, ev, vjp_rows=B)

        return Plan(_tile(theta, B), rows, None, finish_rev, name, grad=True, smoothing=smoothing)
    ti, tj = np.nonzero(aff)
    tang = np.zeros((len(ti), d))
    tang[np.arange(len(ti)), tj] = 1.0

    def finish(ev: Eval, dloss):
        J = np.zeros((B, d))
        J[ti, tj] = dloss
        ok = np.isfinite(J).all(1)
        first = np.unique(ti, return_index=True)[1]
        vals = np.full(B, np.nan)
        vals[ti[first]] = ev.loss[first]
        return _masked_mean(name, J, vals, ok & np.isfinite(vals), ev.take(first), jvp_rows=len(ti))

    return Plan(_tile(theta, len(ti)), rows.take(ti), tang, finish, name, smoothing=smoothing)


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
        return GradResult(
            f"fd(h={h:g})",
            val,
            D.mean(0),
            D.std(0, ddof=1) / np.sqrt(B) if B > 1 else np.zeros(d),
            2 * n,
            0,
            int((~ok).sum()) * 2,
            D,
        )

    return Plan(thetas, r, None, finish, f"fd(h={h:g})")


def smoothing_of(es) -> mjx_adapter.ContactSmoothing:
    """The contact smoothing an :class:`~mjx_push.tuning.spec.EstimatorSpec` asks for."""
    return mjx_adapter.ContactSmoothing(es.smoothing_mm, es.smoothing_strength)


def spec_plan(problem, es, name: str, theta, rows: Rows, rng) -> Plan:
    """The training estimator ``name`` with the settings of ``es`` (an ``EstimatorSpec``) as a plan."""
    smoothing = smoothing_of(es) if name == "smoothed_pathwise" else None
    return make_plan(problem, name, theta, rows, es.sigma, es.pairs, rng, es.mode == "reverse", smoothing)


def make_plan(
    problem,
    name: str,
    theta,
    rows: Rows,
    sigma: float,
    pairs: int,
    rng,
    reverse: bool = False,
    smoothing: mjx_adapter.ContactSmoothing | None = None,
) -> Plan:
    """The training estimator ``name`` (one of :data:`ESTIMATOR_NAMES`, step ``sigma``) as a plan."""
    if name == "pathwise":
        return pathwise_plan(problem, theta, rows, reverse)
    if name == "smoothed_pathwise":
        return pathwise_plan(problem, theta, rows, reverse, smoothing or mjx_adapter.ContactSmoothing(2.0))
    if name == "smoothed":
        return smoothed_plan(problem, theta, rows, sigma, pairs, rng)
    if name == "fd":
        return fd_plan(problem, theta, rows, sigma)
    raise ValueError(f"estimator: {name!r} is not one of {list(ESTIMATOR_NAMES)}")


def estimate(
    problem,
    name: str,
    theta,
    rows: Rows,
    sigma: float = 0.1,
    pairs: int = 2,
    rng=None,
    primal_via_jvp: bool = False,
    reverse: bool = False,
    smoothing: mjx_adapter.ContactSmoothing | None = None,
) -> GradResult:
    """One gradient estimate (a convenience around :func:`make_plan` and ``execute``)."""
    rng = rng if rng is not None else np.random.default_rng(0)
    plan = make_plan(problem, name, theta, rows, sigma, pairs, rng, reverse, smoothing)
    return execute(problem, [plan], primal_via_jvp)[0]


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
    na2, nb2 = float(np.sum(a.grad**2)), float(np.sum(b.grad**2))
    if na2 == 0 or nb2 == 0:
        return 1.0 if na2 == nb2 else 0.0
    s2 = np.sqrt(max(na2 - float(np.sum(a.se**2)), 0.0) * max(nb2 - float(np.sum(b.se**2)), 0.0))
    return float(s2 / np.sqrt(na2 * nb2))


def rel_error(a, ref) -> float:
    """``|a - ref| / |ref|`` (inf when the reference is 0 and ``a`` is not)."""
    n = np.linalg.norm(ref)
    e = np.linalg.norm(np.asarray(a) - np.asarray(ref))
    return float(e / n) if n > 0 else (0.0 if e == 0 else float("inf"))
