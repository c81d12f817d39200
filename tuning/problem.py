"""Tuning problems: pools of trials, the rows that score gains on them, and plans of rows.

A problem owns a *pool* of trials (training, held-out and report trials, fixed at set-up) and evaluates *rows*:
each row is one trial of the pool with its own ``theta`` (so one call scores perturbed, finite-difference and
held-out gains at once), its own perception-noise key and its gain-set index.
:class:`~mjx_push.tuning.mjx_problem.MJXProblem` runs the MJX closed loop;
:class:`~mjx_push.tuning.toy.ToyProblem` is a cheap analytic stand-in with the same interface for checking the
estimators and the tuner.

:func:`execute` runs several estimator *plans* (rows plus what to do with their losses) as one call per kind
(primal, forward mode, reverse mode), the unit of cost on an accelerator.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np

from mjx_push import mjx_adapter

from . import params as params_mod


@dataclasses.dataclass
class Rows:
    """Rows of one evaluation: pooled trial ids, perception-noise keys ``(N, 2)`` uint32, gain-set indices."""

    trial: np.ndarray
    key: np.ndarray
    set_idx: np.ndarray

    @property
    def n(self) -> int:
        return int(len(self.trial))

    def take(self, idx) -> Rows:
        idx = np.asarray(idx)
        return Rows(self.trial[idx], self.key[idx], self.set_idx[idx])

    def repeat(self, k: int) -> Rows:
        """Each row ``k`` times in a row (row-major: i0, i0, ..., i1, ...)."""
        return self.take(np.repeat(np.arange(self.n), k))

    @staticmethod
    def concat(rows: list[Rows]) -> Rows:
        return Rows(
            np.concatenate([r.trial for r in rows]),
            np.concatenate([r.key for r in rows]),
            np.concatenate([r.set_idx for r in rows]),
        )


@dataclasses.dataclass
class Eval:
    """Scores of evaluated rows: loss components ``(N, K)``, loss ``(N,)`` and trial metrics."""

    comps: np.ndarray
    loss: np.ndarray
    metrics: dict

    def take(self, sl) -> Eval:
        return Eval(self.comps[sl], self.loss[sl], {k: v[sl] for k, v in self.metrics.items()})


@dataclasses.dataclass
class Plan:
    """Rows an estimator needs evaluated, and how to turn their scores into its result."""

    theta: np.ndarray  # (N, d)
    rows: Rows
    tangent: np.ndarray | None  # (N, d) for forward-mode rows, None for plain ones
    finish: Callable  # (Eval, dloss (N,) | dloss/dtheta (N, d) | None) -> result
    label: str = ""
    grad: bool = False  # reverse-mode rows: finish gets each row's dloss/dtheta (N, d)
    smoothing: mjx_adapter.ContactSmoothing | None = None  # contacts from distance in the derivatives only


def _kind(p: Plan, primal_via_jvp: bool) -> str:
    if p.grad:
        return "vjp"
    return "jvp" if (p.tangent is not None or primal_via_jvp) else "primal"


def execute(problem, plans: list[Plan], primal_via_jvp: bool = False) -> list:
    """Evaluate every plan's rows in one call per kind (primal, jvp, vjp) and smoothing; returns each plan's
    ``finish`` result."""
    groups = {}
    for i, p in enumerate(plans):
        groups.setdefault((_kind(p, primal_via_jvp), p.smoothing), []).append(i)
    out = [None] * len(plans)
    for (kind, smoothing), idx in groups.items():
        theta = np.concatenate([plans[i].theta for i in idx])
        rows = Rows.concat([plans[i].rows for i in idx])
        if kind == "vjp":
            ev, deriv = problem.evaluate_grad(theta, rows, smoothing=smoothing)
        elif kind == "jvp":
            tan = np.concatenate(
                [plans[i].tangent if plans[i].tangent is not None else np.zeros_like(plans[i].theta) for i in idx]
            )
            ev, dcomps = problem.evaluate_jvp(theta, tan, rows, smoothing=smoothing)
            deriv = dcomps @ problem.weights
        else:
            ev, deriv = problem.evaluate(theta, rows), None
        o = 0
        for i in idx:
            n = plans[i].rows.n
            sl = slice(o, o + n)
            d = None if (deriv is None or (kind == "jvp" and plans[i].tangent is None)) else deriv[sl]
            out[i] = plans[i].finish(ev.take(sl), d)
            o += n
    return out


def step_keys(seed: int, step: int, n: int) -> np.ndarray:
    """``(n, 2)`` uint32 perception-noise keys for the rows of training step ``step``."""
    k = jax.random.split(jax.random.fold_in(jax.random.PRNGKey(seed), step), n)
    if jnp.issubdtype(k.dtype, jax.dtypes.prng_key):
        k = jax.random.key_data(k)
    return np.asarray(k, np.uint32).reshape(n, -1)[:, :2]


class Problem:
    """Interface shared by :class:`MJXProblem` and :class:`ToyProblem`."""

    param: params_mod.Parametrization
    weights: np.ndarray
    train_ids: np.ndarray
    heldout_ids: np.ndarray
    report_ids: np.ndarray = np.zeros(0, np.int64)
    pool_keys: np.ndarray  # (P, 2) uint32
    pool_set_idx: np.ndarray  # (P,)
    seed: int = 0
    has_jvp: bool = True

    def rows(self, ids, keys=None) -> Rows:
        ids = np.asarray(ids, np.int64)
        keys = self.pool_keys[ids] if keys is None else np.asarray(keys, np.uint32)
        return Rows(ids, keys, self.pool_set_idx[ids])

    def step_rows(self, step: int, n: int) -> Rows:
        """The training minibatch of ``step``: ``n`` pool trials (all if fewer) with fresh noise keys, deterministic."""
        rng = np.random.default_rng([self.seed, 7, step])
        n = min(n, len(self.train_ids))
        ids = np.sort(rng.choice(self.train_ids, size=n, replace=False))
        return self.rows(ids, step_keys(self.seed, step, n))

    def check_rows(self, n: int) -> Rows:
        """A fixed set of ``n`` training trials for the estimator check (spread over the pool)."""
        ids = self.train_ids
        take = np.unique(np.linspace(0, len(ids) - 1, min(n, len(ids))).round().astype(int))
        return self.rows(ids[take])

    def evaluate(self, theta_rows, rows: Rows) -> Eval:
        raise NotImplementedError

    def evaluate_jvp(self, theta_rows, tangent_rows, rows: Rows, smoothing=None):
        raise NotImplementedError

    def evaluate_grad(self, theta_rows, rows: Rows, smoothing=None):
        """``(Eval, dloss/dtheta (N, d))``: each row's loss gradient by reverse mode."""
        raise NotImplementedError

    def evaluate_gains(self, gains, rows: Rows) -> Eval:
        raise NotImplementedError

    def compare(self, theta, gains, rows: Rows):
        """``(Eval at theta, Eval with fixed gains)`` on the same rows."""
        return self.evaluate(np.broadcast_to(np.asarray(theta), (rows.n, self.param.d)), rows), self.evaluate_gains(
            gains, rows
        )

    def cell_info(self, ids) -> list[dict]:
        """Per row: ``object``, ``object_group`` (its name, or ``generated``), ``surface``, ``start``, ``cell``."""
        raise NotImplementedError
