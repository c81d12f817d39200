"""The tuner's compiled programs: the per-trial tuning loss through the MJX closed loop, plain, in forward mode
and in reverse mode, and their compiled-function caches.

Each program is vmapped over a leading trial axis of ``params`` and traced through
:mod:`mjx_push.mjx_adapter`, so its derivatives are finite on the default (elliptic) physics:

* :func:`primal_program` -- loss components and metrics (MJX as shipped; no derivatives).
* :func:`jvp_program` -- forward mode: the components and their tangent along one gains direction per
  trial. A gradient over ``d`` coordinates costs ``d`` such rows a trial.
* :func:`vjp_program` -- reverse mode: the gradient of ``components @ weights`` w.r.t. every gain entry of
  the trial in one backward pass. The solver's ``while_loop`` is traced as a fixed-trip masked scan (the same
  values), each move is rematerialised in the backward pass (``trial.run_trial(remat=True)``) and, with
  ``checkpoint_steps``, each physics step too: memory holds one move's (or one step's) intermediates plus one
  state a move, at the price of one (two) more forward passes.

``smoothing`` (a :class:`mjx_push.mjx_adapter.ContactSmoothing`) gives either derivative program contacts
from distance in its derivatives only; the simulated trial, and so every value, is unchanged.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp

from mjx_push import mjx_adapter, trial
from mjx_push.engine import pool as trial_pool

from . import loss as loss_mod

METRICS = ("status", "moves", "y_targ_mm", "distance_mm")


def trial_outputs(static: trial.SceneStatic, cfg: trial.TrialConfig, scheduled: bool, remat: bool = False):
    """``(model, prisms, params, lp) -> (components (5,), metrics)`` of one trial (``scheduled``: part of the
    programs' cache keys only; the trial dispatches on the gains' type)."""
    del scheduled

    def outputs(model, prisms, p, lp):
        r, rec = trial.run_trial(model, static, prisms, p, cfg, remat=remat)
        comps = loss_mod.trial_components(r, rec, p.gains.stop_radius, cfg.max_moves, lp)
        return comps, {"status": r.status, "moves": r.moves, "y_targ_mm": r.y_targ_mm, "distance_mm": r.distance_mm}

    return outputs


def primal_program(static, cfg, scheduled: bool):
    """``(model, prisms, params, lp) -> (components (N, 5), metrics)``."""
    outputs = trial_outputs(static, cfg, scheduled)
    return lambda model, prisms, p, lp: jax.vmap(lambda q: outputs(model, prisms, q, lp))(p)


def jvp_program(static, cfg, scheduled: bool, smoothing: mjx_adapter.ContactSmoothing | None = None):
    """``(model, prisms, params, gains_tangents, lp) -> (components, metrics, d components)``, forward mode."""
    outputs = trial_outputs(static, cfg, scheduled)

    def with_jvp(model, prisms, p, gt, lp):
        def one(q, t):
            comps, dcomps, met = jax.jvp(
                lambda g: outputs(model, prisms, q.replace(gains=g), lp), (q.gains,), (t,), has_aux=True
            )
            return comps, met, dcomps

        return jax.vmap(one)(p, gt)

    return mjx_adapter.traced_with(with_jvp, smoothing=smoothing)


def vjp_program(
    static, cfg, scheduled: bool, smoothing: mjx_adapter.ContactSmoothing | None = None, checkpoint_steps: bool = False
):
    """``(model, prisms, params, lp, weights (5,)) -> (components, metrics, d(components @ weights)/d gains)``."""
    outputs = trial_outputs(static, cfg, scheduled, remat=True)

    def with_grad(model, prisms, p, lp, w):
        def one(q):
            def scalar(g):
                comps, met = outputs(model, prisms, q.replace(gains=g), lp)
                return comps @ w.astype(comps.dtype), (comps, met)

            (_, (comps, met)), dg = jax.value_and_grad(scalar, has_aux=True)(q.gains)
            return comps, met, dg

        return jax.vmap(one)(p)

    return mjx_adapter.traced_with(
        with_grad, fixed_iterations=True, checkpoint_steps=checkpoint_steps, smoothing=smoothing
    )


# --- compiled, cached ---------------------------------------------------------------------------------------

#: XLA options of ``fast_compile`` (CPU): ~3x quicker compiles of the trial, ~1.5x slower runs.
FAST_COMPILE_OPTIONS = {"xla_backend_optimization_level": 0, "xla_llvm_disable_expensive_passes": True}


class Compiled:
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


def compile_options(fast_compile: bool):
    return FAST_COMPILE_OPTIONS if (fast_compile and jax.default_backend() == "cpu") else None


@functools.lru_cache(maxsize=16)
def compiled_fns(
    static: trial.SceneStatic,
    cfg: trial.TrialConfig,
    scheduled: bool,
    x64: bool,
    fast_compile: bool = False,
    smoothing: mjx_adapter.ContactSmoothing | None = None,
):
    """Jitted ``primal(model, prisms, params, lp)`` and ``jvp(model, prisms, params, gains_tangent, lp)``.

    Both are vmapped over the leading trial axis of ``params`` and return per-trial loss components ``(N, 5)``,
    metrics (status, moves, y_targ_mm, distance_mm) and, for ``jvp``, the components' tangents (with
    ``smoothing`` in the tangents only). Cached: problems with the same scene statics and trial configuration
    share the compiled code (``x64``: part of the key only, as float32 and float64 compile apart).
    """
    del x64
    opts = compile_options(fast_compile)
    return (
        Compiled(primal_program(static, cfg, scheduled), opts),
        Compiled(jvp_program(static, cfg, scheduled, smoothing), opts),
    )


@functools.lru_cache(maxsize=16)
def reverse_fn(
    static: trial.SceneStatic,
    cfg: trial.TrialConfig,
    scheduled: bool,
    x64: bool,
    fast_compile: bool = False,
    smoothing: mjx_adapter.ContactSmoothing | None = None,
    checkpoint_steps: bool = False,
):
    """Jitted ``grad(model, prisms, params, lp, weights) -> (components, metrics, dloss/dgains)``, reverse mode."""
    del x64
    return Compiled(vjp_program(static, cfg, scheduled, smoothing, checkpoint_steps), compile_options(fast_compile))


@functools.lru_cache(maxsize=16)
def pooled_fns(static: trial.SceneStatic, cfg: trial.TrialConfig, slots: int, x64: bool):
    """A trial pool of ``slots`` slots for plain objectives, and the jitted per-trial loss of its records.

    The loss reads only ``active`` records (:func:`loss.components`), so a pool's records, zero after a trial's
    end, give the batch's loss. Cached like :func:`compiled_fns`.
    """
    del x64
    return trial_pool.Pool(static, cfg, slots=slots), records_loss(cfg.max_moves)


@functools.lru_cache(maxsize=16)
def records_loss(max_moves: int):
    """Jitted per-trial loss components ``(N, 5)`` of per-move records ``(N, moves)`` (a pool's or the engine's)."""
    return jax.jit(
        jax.vmap(lambda d, y, a, r, lp: loss_mod.components(d, y, a, r, max_moves, lp), in_axes=(0, 0, 0, 0, None))
    )
