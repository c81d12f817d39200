"""Gradient programs of the per-trial tuning loss through the MJX closed loop (pure functions to compile).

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

import jax

from mjx_push import mjx_adapter, trial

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
            comps, dcomps, met = jax.jvp(lambda g: outputs(model, prisms, q.replace(gains=g), lp), (q.gains,), (t,),
                                         has_aux=True)
            return comps, met, dcomps

        return jax.vmap(one)(p, gt)

    return mjx_adapter.traced_with(with_jvp, smoothing=smoothing)


def vjp_program(static, cfg, scheduled: bool, smoothing: mjx_adapter.ContactSmoothing | None = None,
                checkpoint_steps: bool = False):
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

    return mjx_adapter.traced_with(with_grad, fixed_iterations=True, checkpoint_steps=checkpoint_steps,
                                   smoothing=smoothing)
