"""Tuning problems: pools of trials and the batched functions that score gains on them.

A problem owns a *pool* of trials (training and held-out, fixed at set-up),
and evaluates *rows*: each row is one trial of the pool with its own ``theta``
(so one call scores perturbed, finite-difference and held-out gains at once),
its own perception-noise key and its gain-set index. :class:`MJXProblem` runs
the MJX closed loop (one compiled function per object, fixed chunk size, so
nothing recompiles; compiled functions are cached across problems with the
same scene and trial configuration); :class:`ToyProblem` is a cheap analytic
stand-in with the same interface for checking the estimators and the tuner.

:func:`execute` runs several estimator *plans* (rows plus what to do with their
losses) as one primal call and one forward-mode (jvp) call, the unit of cost
on an accelerator.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np

from mjx_push import engine, mjx_adapter, randomize, trial
from mjx_push.engine import pool as trial_pool
from mjx_push.scenes import surfaces as scene_surfaces

from . import grad_engine
from . import loss as loss_mod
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

    def take(self, idx) -> "Rows":
        idx = np.asarray(idx)
        return Rows(self.trial[idx], self.key[idx], self.set_idx[idx])

    def repeat(self, k: int) -> "Rows":
        """Each row ``k`` times in a row (row-major: i0, i0, ..., i1, ...)."""
        return self.take(np.repeat(np.arange(self.n), k))

    @staticmethod
    def concat(rows: list["Rows"]) -> "Rows":
        return Rows(np.concatenate([r.trial for r in rows]), np.concatenate([r.key for r in rows]),
                    np.concatenate([r.set_idx for r in rows]))


@dataclasses.dataclass
class Eval:
    """Scores of evaluated rows: loss components ``(N, K)``, loss ``(N,)`` and trial metrics."""

    comps: np.ndarray
    loss: np.ndarray
    metrics: dict

    def take(self, sl) -> "Eval":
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
            tan = np.concatenate([plans[i].tangent if plans[i].tangent is not None
                                  else np.zeros_like(plans[i].theta) for i in idx])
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
        return self.evaluate(np.broadcast_to(np.asarray(theta), (rows.n, self.param.d)), rows), \
            self.evaluate_gains(gains, rows)

    def cell_info(self, ids) -> list[dict]:
        raise NotImplementedError


# --- MJX ---------------------------------------------------------------------------------


#: XLA options of ``fast_compile`` (CPU): ~3x quicker compiles of the trial, ~1.5x slower runs.
FAST_COMPILE_OPTIONS = {"xla_backend_optimization_level": 0, "xla_llvm_disable_expensive_passes": True}


class _Compiled:
    """A jitted function compiled ahead of time per argument signature, with XLA ``compiler_options``."""

    def __init__(self, fn, options: dict | None):
        self.jit = jax.jit(fn)
        self.options = options
        self._cache = {}

    def __call__(self, *args):
        if not self.options:
            return self.jit(*args)
        leaves, tree = jax.tree.flatten(args)
        sig = (tree, tuple((jnp.shape(x), jnp.result_type(x)) for x in leaves))
        c = self._cache.get(sig)
        if c is None:
            c = self._cache[sig] = self.jit.lower(*args).compile(compiler_options=self.options)
        return c(*args)


def _compile_options(fast_compile: bool):
    return FAST_COMPILE_OPTIONS if (fast_compile and jax.default_backend() == "cpu") else None


@functools.lru_cache(maxsize=16)
def compiled_fns(static: trial.SceneStatic, cfg: trial.TrialConfig, scheduled: bool, x64: bool,
                 fast_compile: bool = False, smoothing: mjx_adapter.ContactSmoothing | None = None):
    """Jitted ``primal(model, prisms, params, lp)`` and ``jvp(model, prisms, params, gains_tangent, lp)``.

    Both are vmapped over the leading trial axis of ``params`` and return per-trial
    loss components ``(N, 5)``, metrics (status, moves, y_targ_mm, distance_mm) and,
    for ``jvp``, the components' tangents (:mod:`~mjx_push.tuning.grad_engine`, with ``smoothing`` in the
    tangents only). Cached: problems with the same scene statics and trial configuration share the compiled code.
    """
    del x64  # part of the cache key only: float32 and float64 compile separately
    opts = _compile_options(fast_compile)
    return (_Compiled(grad_engine.primal_program(static, cfg, scheduled), opts),
            _Compiled(grad_engine.jvp_program(static, cfg, scheduled, smoothing), opts))


@functools.lru_cache(maxsize=16)
def reverse_fn(static: trial.SceneStatic, cfg: trial.TrialConfig, scheduled: bool, x64: bool,
               fast_compile: bool = False, smoothing: mjx_adapter.ContactSmoothing | None = None,
               checkpoint_steps: bool = False):
    """Jitted ``grad(model, prisms, params, lp, weights) -> (components, metrics, dloss/dgains)``, reverse mode."""
    del x64
    return _Compiled(grad_engine.vjp_program(static, cfg, scheduled, smoothing, checkpoint_steps),
                     _compile_options(fast_compile))


@functools.lru_cache(maxsize=16)
def pooled_fns(static: trial.SceneStatic, cfg: trial.TrialConfig, scheduled: bool, slots: int, x64: bool):
    """A trial pool of ``slots`` slots for plain objectives, and the jitted per-trial loss of its records.

    The loss reads only ``active`` records (:func:`loss.components`), so a pool's records, zero after a
    trial's end, give the batch's loss. Cached like :func:`compiled_fns`.
    """
    del x64
    del scheduled
    p = trial_pool.Pool(static, cfg, slots=slots)
    comps = jax.jit(jax.vmap(lambda d, y, a, r, lp: loss_mod.components(d, y, a, r, cfg.max_moves, lp),
                             in_axes=(0, 0, 0, 0, None)))
    return p, comps


@functools.lru_cache(maxsize=16)
def _scene(obj, physics, x64: bool):
    del x64  # the MJX model's dtype follows jax_enable_x64 at build time
    return engine.build_scene(obj, physics)


def _seed(*parts) -> int:
    return int(np.random.SeedSequence([int(p) for p in parts]).generate_state(1)[0] % (2**31 - 1))


class MJXProblem(Problem):
    """The training and held-out trials of a :class:`~mjx_push.tuning.spec.TuneSpec`, on MJX."""

    def __init__(self, spec, log=print):
        t0 = time.perf_counter()
        self.spec = spec
        self.seed = spec.seed
        self.param = params_mod.Parametrization.from_spec(spec)
        self.weights = loss_mod.weights(spec.loss)
        self.x64 = bool(jax.config.jax_enable_x64)
        if spec.precision == "float64" and not self.x64:
            raise RuntimeError("precision float64 needs jax_enable_x64 (run the job inside jax.enable_x64(True))")
        self.dtype = jnp.float64 if self.x64 else jnp.float32
        self.cfg = dataclasses.replace(trial.TrialConfig(), max_moves=spec.max_moves)
        self.chunk = spec.chunk
        self.jvp_chunk = spec.jvp_chunk
        self.primal_via_jvp = spec.primal_via_jvp
        self.pool_slots = spec.pool_slots
        #: Derivatives trace through mjx_adapter (finite on either cone), which needs the MJX it was written for.
        self.has_jvp = self.has_vjp = mjx_adapter.supported()
        self.checkpoint_steps = False  # reverse mode: also rematerialise each physics step (less memory)
        self.objects = spec.objects()
        self.scenes = [_scene(o, spec.physics, self.x64) for o in self.objects]
        self.lp = loss_mod.LossParams.from_spec(spec.loss, self.dtype)
        self.arrays = self.param.arrays(self.dtype)
        base = spec.load_base_gains(self.dtype)
        cells, split, obj_of, local, pools, keys = [], [], [], [], [[] for _ in self.objects], []
        counts = [0] * len(self.objects)
        names = [o.name for o in self.objects]
        surfaces = spec.sheet.surfaces()
        for part, groups in (("train", spec.train), ("heldout", spec.heldout)):
            for g in groups:
                gc = g.cells()
                for oi_g, obj in enumerate(g.objects):
                    oi = names.index(obj.name)
                    mine = [c for c in gc if c.object.name == obj.name]
                    specs = [randomize.TrialSpec(c.surface, c.start, c.target, c.placement) for c in mine]
                    try:
                        p = randomize.draw_params(self.scenes[oi], specs, base, g.randomization, _seed(g.seed, oi_g),
                                               surfaces=surfaces)
                    except ValueError as e:
                        raise ValueError(f"{part}: placing {obj.name}: {e}") from None
                    pools[oi].append(p)
                    keys.append(np.asarray(p.key, np.uint32))
                    for c in mine:
                        cells.append(c)
                        split.append(part)
                        obj_of.append(oi)
                        local.append(counts[oi])
                        counts[oi] += 1
        cast = lambda x: x.astype(self.dtype) if jnp.issubdtype(x.dtype, jnp.floating) else x  # noqa: E731
        self.pool = [jax.tree.map(cast, jax.tree.map(lambda *xs: jnp.concatenate(xs), *ps)) if ps else None
                     for ps in pools]
        self.cells = cells
        self.split = np.array(split)
        self.obj_of = np.array(obj_of)
        self.local = np.array(local)
        self.pool_keys = np.concatenate(keys).reshape(len(cells), -1)[:, :2].astype(np.uint32)
        if self.param.sets == ("all",):
            self.pool_set_idx = np.zeros(len(cells), np.int32)
        else:
            self.pool_set_idx = np.array([self.param.set_index(c.surface) for c in cells], np.int32)
        self.train_ids = np.nonzero(self.split == "train")[0]
        self.heldout_ids = np.nonzero(self.split == "heldout")[0]
        self.fns = [compiled_fns(s.static, self.cfg, self.param.scheduled, self.x64, spec.fast_compile)
                    for s in self.scenes]
        gfn = self.param.gains_fn()
        self._gains_rows = jax.jit(jax.vmap(gfn, in_axes=(None, 0, 0)))
        self._gains_rows_jvp = jax.jit(jax.vmap(
            lambda a, th, t, s: jax.jvp(lambda x: gfn(a, x, s), (th,), (t,)), in_axes=(None, 0, 0, 0)))
        self._gains_rows_vjp = jax.jit(jax.vmap(
            lambda a, th, s, ct: jax.vjp(lambda x: gfn(a, x, s), th)[1](ct)[0], in_axes=(None, 0, 0, 0)))
        self.setup_s = time.perf_counter() - t0
        log(f"pool: {len(self.train_ids)} train + {len(self.heldout_ids)} held-out trials of "
            f"{', '.join(names)} placed in {self.setup_s:.1f} s; theta has {self.param.d} coordinates")

    # --- evaluation ---------------------------------------------------------------

    def _run(self, gains_rows, rows: Rows, tangents=None, smoothing=None, reverse: bool = False):
        """Score ``rows`` with per-row gains: chunked calls, one compiled fn per object. With ``tangents`` also
        the components' tangents ``(N, K)``; with ``reverse`` each row's dloss/dgains (a gains pytree of rows)."""
        want_tangents = tangents is not None
        if not want_tangents and not reverse and self.primal_via_jvp:
            tangents = jax.tree.map(jnp.zeros_like, gains_rows)
        N = rows.n
        C = self.chunk if (tangents is None and not reverse) else self.jvp_chunk
        pending = []
        for oi in range(len(self.objects)):
            sel = np.nonzero(self.obj_of[rows.trial] == oi)[0]
            for s0 in range(0, len(sel), C):
                part = sel[s0 : s0 + C]
                pad = np.concatenate([part, np.full(C - len(part), part[-1])])
                p = jax.tree.map(lambda x: x[self.local[rows.trial[pad]]], self.pool[oi])
                g = jax.tree.map(lambda x: x[pad], gains_rows)
                p = p.replace(gains=g, key=jnp.asarray(rows.key[pad], jnp.uint32))
                gt = None if tangents is None else jax.tree.map(lambda x: x[pad], tangents)
                pending.append((part, self._call(oi, p, gt, smoothing, reverse)))
        K = len(loss_mod.COMPONENTS)
        comps = np.zeros((N, K))
        met = {k: np.zeros(N, np.float64) for k in grad_engine.METRICS}
        deriv = None
        if reverse:
            deriv = jax.tree.map(lambda x: np.zeros((N,) + np.shape(x)[1:]), gains_rows)
        elif tangents is not None:
            deriv = np.zeros((N, K))
        for part, res in pending:
            n = len(part)
            comps[part] = np.asarray(res[0], np.float64)[:n]
            for k in met:
                met[k][part] = np.asarray(res[1][k], np.float64)[:n]
            if reverse:
                jax.tree.map(lambda out, r: out.__setitem__(part, np.asarray(r, np.float64)[:n]), deriv, res[2])
            elif tangents is not None:
                deriv[part] = np.asarray(res[2], np.float64)[:n]
        met["status"] = met["status"].astype(int)
        met["moves"] = met["moves"].astype(int)
        ev = Eval(comps, comps @ self.weights, met)
        return (ev, deriv) if (want_tangents or reverse) else ev

    def _call(self, oi: int, p: trial.TrialParams, gt, smoothing, reverse: bool):
        """One chunk through object ``oi``'s compiled function of the right kind."""
        scene, spec = self.scenes[oi], self.spec
        if reverse:
            fn = reverse_fn(scene.static, self.cfg, self.param.scheduled, self.x64, spec.fast_compile, smoothing,
                            self.checkpoint_steps)
            return fn(scene.mjx_model, scene.prisms, p, self.lp, jnp.asarray(self.weights, self.dtype))
        if gt is None:
            if self.pool_slots:
                return self._run_pool(oi, p)
            return self.fns[oi][0](scene.mjx_model, scene.prisms, p, self.lp)
        fns = self.fns[oi] if smoothing is None else \
            compiled_fns(scene.static, self.cfg, self.param.scheduled, self.x64, spec.fast_compile, smoothing)
        return fns[1](scene.mjx_model, scene.prisms, p, gt, self.lp)

    def _run_pool(self, oi: int, p: trial.TrialParams):
        """One chunk's plain objective through the trial pool: ``(components, metrics)`` like the batch's."""
        scene = self.scenes[oi]
        # the spec keeps pool_slots <= chunk: each chunk of trials is one pool run
        pool, comps_fn = pooled_fns(scene.static, self.cfg, self.param.scheduled, self.pool_slots, self.x64)
        res, rec, _ = trial_pool.run(pool, scene.mjx_model, scene.prisms, p, progress=False)
        comps = comps_fn(rec["distance_mm"], rec["y_targ_mm"], rec["active"], p.gains.stop_radius, self.lp)
        met = {k: res[k] for k in ("status", "moves", "y_targ_mm", "distance_mm")}
        return comps, met

    def evaluate(self, theta_rows, rows: Rows) -> Eval:
        th = jnp.asarray(np.asarray(theta_rows), self.dtype)
        g = self._gains_rows(self.arrays, th, jnp.asarray(rows.set_idx, jnp.int32))
        return self._run(g, rows)

    def evaluate_jvp(self, theta_rows, tangent_rows, rows: Rows, smoothing=None):
        th = jnp.asarray(np.asarray(theta_rows), self.dtype)
        tn = jnp.asarray(np.asarray(tangent_rows), self.dtype)
        g, gt = self._gains_rows_jvp(self.arrays, th, tn, jnp.asarray(rows.set_idx, jnp.int32))
        return self._run(g, rows, gt, smoothing=smoothing)

    def evaluate_grad(self, theta_rows, rows: Rows, smoothing=None):
        """``(Eval, dloss/dtheta (N, d))`` by reverse mode: one backward pass a row, for every coordinate."""
        th = jnp.asarray(np.asarray(theta_rows), self.dtype)
        s = jnp.asarray(rows.set_idx, jnp.int32)
        ev, dg = self._run(self._gains_rows(self.arrays, th, s), rows, smoothing=smoothing, reverse=True)
        dg = jax.tree.map(lambda x: jnp.asarray(x, self.dtype), dg)
        return ev, np.asarray(self._gains_rows_vjp(self.arrays, th, s, dg), np.float64)

    def evaluate_gains(self, gains, rows: Rows) -> Eval:
        """Every row with the same ``gains`` (a ``control.Gains``; scheduled problems: near = far = it)."""
        g = self.param.paper_like(jax.tree.map(lambda x: jnp.asarray(x, self.dtype), gains))
        g = jax.tree.map(lambda x: jnp.broadcast_to(x, (rows.n,) + jnp.shape(x)), g)
        return self._run(g, rows)

    def compare(self, theta, gains, rows: Rows):
        """``rows`` scored at ``theta`` and with fixed ``gains`` (e.g. the paper's), in the same calls."""
        n = rows.n
        th = jnp.asarray(np.broadcast_to(np.asarray(theta), (n, self.param.d)), self.dtype)
        g1 = self._gains_rows(self.arrays, th, jnp.asarray(rows.set_idx, jnp.int32))
        g2 = self.param.paper_like(jax.tree.map(lambda x: jnp.asarray(x, self.dtype), gains))
        g2 = randomize.batch_gains(g2, n)
        g = jax.tree.map(lambda a, b: jnp.concatenate([a, b]), g1, g2)
        ev = self._run(g, Rows.concat([rows, rows]))
        return ev.take(slice(0, n)), ev.take(slice(n, 2 * n))

    def cell_info(self, ids) -> list[dict]:
        return [{"object": self.cells[i].object.name, "surface": self.cells[i].surface,
                 "start": self.cells[i].start_name, "cell": self.cells[i].label()} for i in np.asarray(ids)]


# --- a cheap analytic problem --------------------------------------------------------------


class ToyProblem(Problem):
    """Per-trial loss ``sum_j a_j (theta_j - c_ij)^2 + b sin(theta . u_i)`` (+ optional jumps), for tests.

    ``jump > 0`` adds ``jump * sum_j floor(steps * (theta_j - c_ij)) / steps``: piecewise
    constant, so its pathwise derivative is 0 while finite differences and the
    smoothed estimator see its slope (``jump``) -- a stand-in for contact events.
    Status is "reached" when the loss is below ``reach_below``.
    """

    def __init__(self, d=3, n_train=32, n_heldout=16, n_sets=1, seed=0, wobble=0.2, jump=0.0, steps=20.0,
                 reach_below=1.0, eval_delay_s=0.0):
        rng = np.random.default_rng(seed)
        self.seed = seed
        sets = ("all",) if n_sets == 1 else tuple(scene_surfaces.SURFACE_KINDS[:n_sets])
        entries = tuple(params_mod.Entry(f"g{j}", j, "identity", 0.0, -math.inf, math.inf, 1.0) for j in range(d))
        self.param = params_mod.Parametrization(sets, entries, False, tuple([0.0] * params_mod.F),
                                                tuple([-math.inf] * d), tuple([math.inf] * d))
        self.weights = loss_mod.weights(_ToyLoss())
        P = n_train + n_heldout
        self.c = jnp.asarray(rng.normal(0.5, 0.3, (P, d)), jnp.float32)
        self.u = jnp.asarray(rng.normal(0, 1.0, (P, d)), jnp.float32)
        self.a = jnp.asarray(np.linspace(1.0, 2.0, d), jnp.float32)
        self.wobble, self.jump, self.steps, self.reach_below = wobble, jump, steps, reach_below
        self.train_ids = np.arange(n_train)
        self.heldout_ids = np.arange(n_train, P)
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
        self._grad = jax.jit(jax.vmap(lambda th, s, c, u: jax.value_and_grad(
            lambda x: (lambda v: (v @ w, v))(one(x, s, c, u)), has_aux=True)(th)))

    def _metrics(self, comps):
        val = comps[:, 0]
        reached = val < self.reach_below
        return {"status": np.where(reached, trial.REACHED, trial.MAX_MOVES), "moves": np.full(len(val), 10),
                "y_targ_mm": np.abs(val), "distance_mm": np.abs(val)}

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
        return [{"object": "toy", "surface": self.param.sets[self.pool_set_idx[i]] if self.param.n_sets > 1
                 else "planar", "start": "toy", "cell": f"toy {i}"} for i in ids]


@dataclasses.dataclass(frozen=True)
class _ToyLoss:
    y_weight: float = 1.0
    miss_weight: float = 0.0
    moves_weight: float = 0.0
    fail_weight: float = 0.0
