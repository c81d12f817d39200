"""Sample efficiency: held-out loss against simulated trials, for each gradient estimator and a random search.

Each gradient estimator tunes the problem's free gains with the tuner's own steps (fresh training trials a step,
the spec's optimiser) until it has simulated ``budget`` training trials; the random search draws gain vectors
uniformly in ``[-radius, radius]`` of ``theta`` (the paper's gains at 0), scores each on one fixed batch of
training trials (common random numbers) and keeps the best, on the same budget. After every step (or round of
candidates) the current gains are scored on the held-out trials, which do not count against the budget. A
curve's point ``(trials, held-out loss)`` is the held-out loss of the gains that ``trials`` training trials bought.

The figure of merit (:func:`rank`): the trials each estimator needs to reach the random search's final held-out
loss (the sweep's figure); its ranking is the evidence ``estimator: auto`` reads (:mod:`.evidence`).
"""

from __future__ import annotations

import math
import time

import jax.numpy as jnp
import numpy as np

from . import estimators as est
from . import optim
from .problem import execute
from .stats import heldout_stats

GRADIENT_METHODS = ("pathwise", "smoothed_pathwise", "smoothed")


def rows_per_step(problem, es, name: str, batch: int) -> int:
    """Trials one step of ``name`` simulates (forward mode: one per free coordinate a trial)."""
    if name == "smoothed":
        return batch * 2 * es.pairs
    if name in ("pathwise", "smoothed_pathwise"):
        return batch * (1 if es.mode == "reverse" else problem.param.d0)
    return batch * 2 * problem.param.d0


def _point(curve: dict, trials: int, ev, train_loss: float, t0: float) -> None:
    loss, reached, y = heldout_stats(ev)
    for k, v in (
        ("trials", trials),
        ("heldout_loss", loss),
        ("heldout_reached", reached),
        ("heldout_y_targ_mm", y),
        ("train_loss", train_loss),
        ("wall_s", time.perf_counter() - t0),
    ):
        curve[k].append(v)


def _curve() -> dict:
    return {k: [] for k in ("trials", "heldout_loss", "heldout_reached", "heldout_y_targ_mm", "train_loss", "wall_s")}


def run_estimator(problem, name: str, es, opt_spec, batch: int, budget: int, seed: int = 0, log=print) -> dict:
    """Tune with estimator ``name`` until ``budget`` training trials are simulated; the held-out curve."""
    per_step = rows_per_step(problem, es, name, batch)
    steps = max(1, budget // per_step)
    opt, _ = optim.make_optimizer(opt_spec, steps)
    pp = problem.param
    update = optim.update_fn(opt_spec, steps, pp.theta_lo, pp.theta_hi, pp.n_sets)
    theta = jnp.asarray(pp.theta0(), jnp.float32)
    state, ho = opt.init(theta), problem.rows(problem.heldout_ids)
    curve, used, n_bad, t0 = _curve(), 0, 0, time.perf_counter()
    for step in range(steps):
        rows = problem.step_rows(step, batch)
        th = np.asarray(theta, np.float64)
        plan = est.spec_plan(problem, es, name, th, rows, np.random.default_rng([seed, 13, step]))
        g, ev = execute(problem, [plan, est.value_plan(th, ho, "heldout")])
        _point(curve, used, ev, g.value, t0)
        used += g.rows + g.jvp_rows + g.vjp_rows
        n_bad += g.n_bad
        grad = jnp.asarray(np.where(np.isfinite(g.grad), g.grad, 0.0), jnp.float32)
        theta, state = update(grad, state, theta)
        log(
            f"{name}: step {step + 1}/{steps}, {used} trials, train {g.value:.3f}, held-out "
            f"{curve['heldout_loss'][-1]:.3f}"
        )
    ev = problem.evaluate(np.tile(np.asarray(theta, np.float64), (ho.n, 1)), ho)
    _point(curve, used, ev, float("nan"), t0)
    return {
        **curve,
        "steps": steps,
        "trials_per_step": per_step,
        "n_bad": n_bad,
        "theta": np.asarray(theta, np.float64).tolist(),
    }


def run_random_search(
    problem, batch: int, budget: int, radius: float, per_round: int = 8, seed: int = 0, log=print
) -> dict:
    """Random gains in ``[-radius, radius]^d`` (the first at 0) on one fixed training batch, best kept, until
    ``budget`` trials; the held-out curve of the best so far after every round of ``per_round`` candidates."""
    pp = problem.param
    n_cand = max(1, budget // batch)
    rng = np.random.default_rng([seed, 41])
    cands = rng.uniform(-radius, radius, (n_cand, pp.d))
    cands[0] = 0.0
    cands = np.asarray(pp.project(jnp.asarray(cands, jnp.float32)), np.float64)
    rows, ho = problem.step_rows(0, batch), problem.rows(problem.heldout_ids)
    curve, best, best_loss, t0 = _curve(), cands[0], math.inf, time.perf_counter()
    ev_best = None
    for r0 in range(0, n_cand, per_round):
        part = cands[r0 : r0 + per_round]
        plans = [est.value_plan(th, rows, f"candidate {r0 + i}") for i, th in enumerate(part)]
        changed = False
        for th, ev in zip(part, execute(problem, plans), strict=True):
            loss = float(np.mean(ev.loss)) if np.all(np.isfinite(ev.loss)) else math.inf
            if loss < best_loss:
                best, best_loss, changed = th, loss, True
        if changed or ev_best is None:
            ev_best = problem.evaluate(np.tile(best, (ho.n, 1)), ho)
        _point(curve, (r0 + len(part)) * rows.n, ev_best, best_loss, t0)
        log(
            f"random search: {r0 + len(part)}/{n_cand} candidates, best train {best_loss:.3f}, held-out "
            f"{curve['heldout_loss'][-1]:.3f}"
        )
    return {**curve, "candidates": n_cand, "radius": radius, "theta": best.tolist()}


def trials_to(curve: dict, target: float) -> int | None:
    """The fewest training trials after which ``curve``'s held-out loss is at or below ``target``."""
    for n, v in zip(curve["trials"], curve["heldout_loss"], strict=True):
        if np.isfinite(v) and v <= target:
            return int(n)
    return None


def rank(methods: dict) -> dict:
    """The target (random search's final held-out loss), each gradient method's trials to reach it, the speed-up
    over the random search's budget, the ranking (fewest trials first; misses by their best held-out loss) and
    the winner (``random_search`` when it beats every estimator's best held-out loss)."""
    rs = methods.get("random_search")
    grads = [m for m in GRADIENT_METHODS if m in methods]
    target = rs["heldout_loss"][-1] if rs else None
    reach = {m: trials_to(methods[m], target) if target is not None else None for m in grads}
    best = {m: float(np.nanmin(methods[m]["heldout_loss"])) for m in grads}
    ranking = sorted(grads, key=lambda m: (reach[m] is None, reach[m] or 0, best[m]))
    budget = rs["trials"][-1] if rs else None
    speedup = {m: (budget / reach[m] if reach[m] else None) for m in grads} if rs else {}
    winner = ranking[0] if ranking else None
    if rs and ranking and all(best[m] > target for m in grads):
        winner = "random_search"
    return {
        "target_loss": target,
        "trials_to_target": reach,
        "best_heldout_loss": best,
        "speedup_vs_random_search": speedup,
        "ranking": ranking,
        "winner": winner,
    }
