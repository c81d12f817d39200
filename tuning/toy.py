"""A cheap analytic tuning problem with the MJX problem's interface, for checking the estimators and the tuner."""

from __future__ import annotations

import dataclasses
import math
import time

import jax
import jax.numpy as jnp
import numpy as np

from mjx_push import trial
from mjx_push.scenes import surfaces as scene_surfaces

from . import loss as loss_mod
from . import params as params_mod
from .problem import Eval, Problem


class ToyProblem(Problem):
    """Per-trial loss ``sum_j a_j (theta_j - c_ij)^2 + b sin(theta . u_i)`` (+ optional jumps), for tests.

    ``jump > 0`` adds ``jump * sum_j floor(steps * (theta_j - c_ij)) / steps``: piecewise
    constant, so its pathwise derivative is 0 while finite differences and the
    smoothed estimator see its slope (``jump``) -- a stand-in for contact events.
    Status is "reached" when the loss is below ``reach_below``.
    """

    def __init__(
        self,
        d=3,
        n_train=32,
        n_heldout=16,
        n_sets=1,
        seed=0,
        wobble=0.2,
        jump=0.0,
        steps=20.0,
        reach_below=1.0,
        eval_delay_s=0.0,
        n_report=0,
    ):
        rng = np.random.default_rng(seed)
        self.seed = seed
        sets = ("all",) if n_sets == 1 else tuple(scene_surfaces.SURFACE_KINDS[:n_sets])
        entries = tuple(params_mod.Entry(f"g{j}", j, "identity", 0.0, -math.inf, math.inf, 1.0) for j in range(d))
        self.param = params_mod.Parametrization(
            sets, entries, False, tuple([0.0] * params_mod.F), tuple([-math.inf] * d), tuple([math.inf] * d)
        )
        self.weights = loss_mod.weights(_ToyLoss())
        P = n_train + n_heldout + n_report
        self.n_pool, self.n_report = P, n_report
        self.c = jnp.asarray(rng.normal(0.5, 0.3, (P, d)), jnp.float32)
        self.u = jnp.asarray(rng.normal(0, 1.0, (P, d)), jnp.float32)
        self.a = jnp.asarray(np.linspace(1.0, 2.0, d), jnp.float32)
        self.wobble, self.jump, self.steps, self.reach_below = wobble, jump, steps, reach_below
        self.train_ids = np.arange(n_train)
        self.heldout_ids = np.arange(n_train, n_train + n_heldout)
        self.report_ids = np.arange(n_train + n_heldout, P)
        self.pool_keys = np.zeros((P, 2), np.uint32)
        self.pool_set_idx = (np.arange(P) % n_sets).astype(np.int32)
        self.eval_delay_s = eval_delay_s
        self.calls = 0
        S, d0 = len(sets), d

        def one(theta, set_idx, c, u):
            t = jnp.reshape(theta, (S, d0))[set_idx]
            val = jnp.sum(self.a * (t - c) ** 2) + self.wobble * jnp.sin(t @ u)
            if self.jump:
                val = val + self.jump * jnp.sum(jnp.floor(self.steps * (t - c))) / self.steps
            return jnp.stack([val, 0.0 * val, 0.0 * val, 0.0 * val, val])

        self._f = jax.jit(jax.vmap(one))
        self._jvp = jax.jit(jax.vmap(lambda th, tn, s, c, u: jax.jvp(lambda x: one(x, s, c, u), (th,), (tn,))))
        w = jnp.asarray(self.weights, jnp.float32)
        self._grad = jax.jit(
            jax.vmap(
                lambda th, s, c, u: jax.value_and_grad(lambda x: (lambda v: (v @ w, v))(one(x, s, c, u)), has_aux=True)(
                    th
                )
            )
        )

    def _metrics(self, comps):
        val = comps[:, 0]
        reached = val < self.reach_below
        return {
            "status": np.where(reached, trial.REACHED, trial.MAX_MOVES),
            "moves": np.full(len(val), 10),
            "y_targ_mm": np.abs(val),
            "distance_mm": np.abs(val),
        }

    @staticmethod
    def _pad(n):
        """Rows are padded to a power of two (>= 64), so a few compiles serve every call."""
        return max(64, 1 << (n - 1).bit_length())

    def _inputs(self, theta_rows, rows, tangent_rows=None):
        n = rows.n
        idx = np.concatenate([np.arange(n), np.full(self._pad(n) - n, n - 1)])
        ids = rows.trial[idx]
        out = [jnp.asarray(np.asarray(theta_rows)[idx], jnp.float32)]
        if tangent_rows is not None:
            out.append(jnp.asarray(np.asarray(tangent_rows)[idx], jnp.float32))
        return out + [jnp.asarray(rows.set_idx[idx]), self.c[ids], self.u[ids]]

    def evaluate(self, theta_rows, rows):
        self.calls += 1
        time.sleep(self.eval_delay_s)
        comps = np.asarray(self._f(*self._inputs(theta_rows, rows)), np.float64)[: rows.n]
        return Eval(comps, comps @ self.weights, self._metrics(comps))

    def evaluate_jvp(self, theta_rows, tangent_rows, rows, smoothing=None):
        """Forward mode (the toy has no contacts: ``smoothing`` changes nothing)."""
        self.calls += 1
        c, dc = self._jvp(*self._inputs(theta_rows, rows, tangent_rows))
        comps = np.asarray(c, np.float64)[: rows.n]
        return Eval(comps, comps @ self.weights, self._metrics(comps)), np.asarray(dc, np.float64)[: rows.n]

    def evaluate_grad(self, theta_rows, rows, smoothing=None):
        """Reverse mode (``smoothing`` changes nothing here either)."""
        self.calls += 1
        (_, c), g = self._grad(*self._inputs(theta_rows, rows))
        comps = np.asarray(c, np.float64)[: rows.n]
        return Eval(comps, comps @ self.weights, self._metrics(comps)), np.asarray(g, np.float64)[: rows.n]

    def evaluate_gains(self, gains, rows):
        # "paper" gains of the toy problem: theta = 0.
        return self.evaluate(np.zeros((rows.n, self.param.d)), rows)

    def cell_info(self, ids):
        ids = np.asarray(ids)
        return [
            {
                "object": "toy",
                "object_group": "toy",
                "part": self.part_of(i),
                "surface": self.param.sets[self.pool_set_idx[i]] if self.param.n_sets > 1 else "planar",
                "start": "toy",
                "cell": f"toy {i}",
            }
            for i in ids
        ]

    def part_of(self, i) -> str:
        return (
            "train" if i < len(self.train_ids) else ("heldout" if i < self.n_pool - self.n_report else "report_heldout")
        )


@dataclasses.dataclass(frozen=True)
class _ToyLoss:
    y_weight: float = 1.0
    miss_weight: float = 0.0
    moves_weight: float = 0.0
    fail_weight: float = 0.0
