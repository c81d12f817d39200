"""The optimiser: Optax on the unconstrained ``theta``, then the projection into its bounds."""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np
import optax

from .settings import OptimizerSpec


def make_optimizer(o: OptimizerSpec, steps: int):
    """``(clip_by_global_norm + Adam/SGD with the spec's learning-rate schedule, the schedule)`` (Optax)."""
    n = max(steps, 1)
    if o.schedule == "constant":
        lr = optax.constant_schedule(o.learning_rate)
    elif o.schedule == "cosine":
        lr = optax.cosine_decay_schedule(o.learning_rate, n, alpha=o.final_fraction)
    else:
        lr = optax.warmup_cosine_decay_schedule(
            0.0, o.learning_rate, o.warmup_steps, n, end_value=o.learning_rate * o.final_fraction
        )
    core = optax.adam(lr, b1=o.b1, b2=o.b2) if o.name == "adam" else optax.sgd(lr)
    parts = ([optax.clip_by_global_norm(o.clip_norm)] if o.clip_norm else []) + [core]
    return optax.chain(*parts), lr


@functools.lru_cache(maxsize=32)
def update_fn(o: OptimizerSpec, steps: int, theta_lo: tuple, theta_hi: tuple, n_sets: int):
    """Jitted ``(grad, opt_state, theta) -> (theta, opt_state)``: the optimiser's step, then the projection."""
    opt, _ = make_optimizer(o, steps)
    lo = np.tile(np.asarray(theta_lo), n_sets)
    hi = np.tile(np.asarray(theta_hi), n_sets)

    def update(grad, opt_state, theta):
        updates, opt_state = opt.update(grad, opt_state, theta)
        th = optax.apply_updates(theta, updates)
        return jnp.clip(th, jnp.asarray(lo, th.dtype), jnp.asarray(hi, th.dtype)).astype(theta.dtype), opt_state

    return jax.jit(update)
