"""The smooth per-trial loss that the tuner minimises (batch mean over trials); see ``docs/tuning.md``.

From a trial's per-move records (``trial.MoveRecord``: distance to target
``d_k`` and y_targ ``y_k`` after move ``k``, and whether the trial was still
running, ``active_k``), with ``r`` = ``stop_radius``, ``M`` = ``max_moves``,
``tau`` = ``softmin_mm``, ``s`` = ``soft_mm``, ``lam`` = ``fail_scale_mm``::

    d_soft = -tau * log sum_k active_k exp(-d_k / tau)      soft closest approach (<= min_k d_k)
    w_k    = active_k exp(-d_k / tau) / sum(...)             where the closest approach was
    y_close = sum_k w_k y_k                                   y_targ there (reached: the final y_targ)
    n_close = sum_k w_k (k + 1)                               moves until then (reached: the moves)
    hinge  = huber_relu(d_soft - r, s)                        mm short of the stop radius (0 if reached)
             (0 for x <= 0, x^2 / 2s for x < s, x - s/2 beyond: C1-smooth)
    fail   = 1 - exp(-hinge / lam)                            soft "did not reach" (0 reached, -> 1 far)
    y_term = (1 - fail) * y_close + fail * r                  unreached trials count y_targ = r
    moves  = (n_close + fail * (M - n_close)) / M             unreached trials count all M moves

    loss = y_weight * y_term + miss_weight * hinge + moves_weight * moves + fail_weight * fail

A trial reaches the target exactly when ``min_k d_k < r`` (then ``d_soft < r``,
so ``hinge = fail = 0`` and the loss is exactly y_targ and moves), and ``hinge``
and ``fail`` are continuous where a trial switches between just reaching and
just missing; every unreached status (``max_moves``, ``lost_contact``,
``left_surface``, ``diverged``) is scored by how close it came. Non-finite
record entries (a diverged trial) are masked out before use (``where``, so
neither values nor tangents carry NaN). The pathwise derivative sees the
continuous parts; status changes and integer move counts are seen only by the
smoothed and finite-difference estimators, which is why the estimators are
checked (:mod:`mjx_push.tuning.check`).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct
from jax.scipy.special import logsumexp

#: Per-trial loss components, in the order :func:`components` returns them.
COMPONENTS = ("y_term", "hinge", "moves", "fail", "d_soft")
#: Finite stand-in (mm) for masked distances.
FAR_MM = 1.0e4


@struct.dataclass
class LossParams:
    """Softness of the surrogates (mm); ``jax.Array`` leaves so that changing them does not recompile."""

    softmin_mm: jax.Array
    soft_mm: jax.Array
    fail_scale_mm: jax.Array

    @classmethod
    def from_spec(cls, ls, dtype=jnp.float32) -> LossParams:
        return cls(
            jnp.asarray(ls.softmin_mm, dtype), jnp.asarray(ls.soft_mm, dtype), jnp.asarray(ls.fail_scale_mm, dtype)
        )


def weights(ls) -> np.ndarray:
    """Weights of :data:`COMPONENTS` (``d_soft`` is a diagnostic: weight 0)."""
    return np.array([ls.y_weight, ls.miss_weight, ls.moves_weight, ls.fail_weight, 0.0], np.float64)


def components(distance_mm, y_targ_mm, active, stop_radius, max_moves: int, lp: LossParams) -> jax.Array:
    """``(5,)`` loss components of one trial from its ``(moves,)`` records (see the module docstring)."""
    dtype = distance_mm.dtype
    ok = active & jnp.isfinite(distance_mm) & jnp.isfinite(y_targ_mm)
    d = jnp.where(ok, distance_mm, FAR_MM)
    y = jnp.where(ok, y_targ_mm, 0.0)
    tau = lp.softmin_mm.astype(dtype)
    okf = ok.astype(dtype)
    lse = logsumexp(-d / tau, b=okf)
    d_soft = jnp.where(jnp.any(ok), -tau * lse, FAR_MM)
    w = okf * jnp.exp(-d / tau - lse)
    w = jnp.where(jnp.any(ok), w, 0.0)
    k = jnp.arange(1, d.shape[0] + 1, dtype=dtype)
    y_close = jnp.sum(w * y)
    n_close = jnp.sum(w * k)
    r = stop_radius.astype(dtype)
    s = lp.soft_mm.astype(dtype)
    x = d_soft - r
    hinge = jnp.where(x <= 0, 0.0, jnp.where(x < s, 0.5 * x * x / s, x - 0.5 * s))
    fail = -jnp.expm1(-hinge / lp.fail_scale_mm.astype(dtype))
    y_term = (1 - fail) * y_close + fail * r
    M = jnp.asarray(max_moves, dtype)
    moves = (n_close + fail * (M - n_close)) / M
    return jnp.stack([y_term, hinge, moves, fail, d_soft])


def trial_components(result, records, stop_radius, max_moves: int, lp: LossParams) -> jax.Array:
    """:func:`components` from a ``trial.TrialResult`` and its stacked ``trial.MoveRecord``."""
    del result
    return components(records.distance_mm, records.y_targ_mm, records.active, stop_radius, max_moves, lp)


def total(comps, w) -> np.ndarray:
    """Per-trial loss ``comps @ w`` (NumPy)."""
    return np.asarray(comps, np.float64) @ np.asarray(w, np.float64)
