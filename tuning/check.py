"""The estimator check: are the gradient estimators right on *this* objective, before training trusts them?

At several gain settings (``theta = 0`` and random points at distance ``check.radius``), on a fixed batch of
training trials with common random numbers, each estimator is compared with central finite differences of the
batch-mean objective at step ``fd_step`` (the reference; by default the smoothing scale ``estimator.sigma``, the
scale of an optimiser step): cosine similarity and relative error ``|g - g_fd| / |g_fd|``, each one's cost in
trial evaluations and wall time, its signal-to-noise ratio (``|g| / |se|``) and the cosine ceiling its noise and
the reference's allow (:func:`estimators.cosine_ceiling`). FD at a smaller step ``fd_step_small`` against the
reference shows whether the objective is smooth at that scale (contact events and status changes are not).

A derivative estimator (``pathwise``, ``smoothed_pathwise``, in the spec's ``estimator.mode``) passes when at
*every* setting its cosine is ``>= min_cosine`` and its relative error ``<= max_rel_error``; ``smoothed`` when
its cosine is ``>= smoothed_min_cosine``. ``estimator: auto`` tries the candidates in the order the measured
evidence gives (:mod:`mjx_push.tuning.evidence`) and trains with the first that passes; if none does, with the
smoothed estimator, whose target (the gradient of the Gaussian-smoothed objective) is defined for any objective.
Pathwise is always checked (where there are derivatives); ``smoothed_pathwise`` when it is tried or named.
An estimator the spec names that fails its check is *refused* (the tuner stops, naming the check's figures)
unless ``check.fallback`` lets the smoothed estimator train instead.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from mjx_push import trial

from . import estimators as est
from . import evidence
from .problem import execute

DERIVATIVES = ("pathwise", "smoothed_pathwise")


@dataclasses.dataclass
class Check:
    """The check's fixed inputs and what it has measured so far."""

    problem: object
    spec: object
    rows: object
    settings: list
    h: float
    h_small: float
    res: dict = dataclasses.field(default_factory=dict)
    wall: dict = dataclasses.field(default_factory=dict)
    trials: int = 0


def _settings(problem, spec, rng):
    d = problem.param.d
    out = [np.zeros(d)]
    for _ in range(spec.check.settings - 1):
        th = spec.check.radius * rng.standard_normal(d)
        out.append(np.asarray(problem.param.project(np.asarray(th, np.float32)), np.float64))
    return out


def _references(c: Check, log) -> None:
    """FD at both steps, the plain values and the smoothed estimator: the plain rows in one batched call."""
    cs, es = c.spec.check, c.spec.estimator
    rng = np.random.default_rng([c.spec.seed, 11])
    fd_plans = [
        p
        for th in c.settings
        for p in (
            est.fd_plan(c.problem, th, c.rows, c.h),
            est.fd_plan(c.problem, th, c.rows, c.h_small),
            est.value_plan(th, c.rows),
        )
    ]
    sm_plans = [est.smoothed_plan(c.problem, th, c.rows, es.sigma, cs.pairs, rng) for th in c.settings]
    t0 = time.perf_counter()
    out = execute(c.problem, fd_plans + sm_plans, c.spec.primal_via_jvp)
    t_plain = time.perf_counter() - t0
    c.res["fd"], c.res["smoothed"] = out[: len(fd_plans)], out[len(fd_plans) :]
    n_fd, n_sm = sum(p.rows.n for p in fd_plans), sum(p.rows.n for p in sm_plans)
    c.wall["fd"], c.wall["smoothed"] = t_plain * n_fd / (n_fd + n_sm), t_plain * n_sm / (n_fd + n_sm)
    c.trials += n_fd + n_sm
    log(f"check: FD and smoothed at {len(c.settings)} setting(s): {n_fd} + {n_sm} rows, {t_plain:.1f} s")


def _derivative(c: Check, name: str, log) -> None:
    """Pathwise or smoothed pathwise (forward or reverse mode, as ``estimator.mode``) at every setting."""
    if name in c.res or not c.problem.has_jvp:
        return
    es = c.spec.estimator
    rng = np.random.default_rng(0)
    plans = [est.spec_plan(c.problem, es, name, th, c.rows, rng) for th in c.settings]
    t0 = time.perf_counter()
    c.res[name] = execute(c.problem, plans, c.spec.primal_via_jvp)
    c.wall[name] = time.perf_counter() - t0
    n = sum(p.rows.n for p in plans)
    c.trials += n
    kind = "reverse-mode" if es.mode == "reverse" else "forward-mode"
    log(f"check: {name} at {len(c.settings)} setting(s): {n} {kind} rows, {c.wall[name]:.1f} s")


def passes(c: Check, name: str) -> bool:
    cs = c.spec.check
    if name not in c.res:
        return False
    fd = [c.res["fd"][3 * k] for k in range(len(c.settings))]
    g = c.res[name]
    if name == "smoothed":
        return all(est.cosine(g[k].grad, fd[k].grad) >= cs.smoothed_min_cosine for k in range(len(fd)))
    return all(
        est.cosine(g[k].grad, fd[k].grad) >= cs.min_cosine and est.rel_error(g[k].grad, fd[k].grad) <= cs.max_rel_error
        for k in range(len(fd))
    )


def _setting(c: Check, k: int) -> dict:
    fd, fd_s, value = c.res["fd"][3 * k], c.res["fd"][3 * k + 1], c.res["fd"][3 * k + 2]
    entry = {
        "theta": c.settings[k].tolist(),
        "objective": float(np.mean(value.loss)),
        "reached": float(np.mean(value.metrics["status"] == trial.REACHED)),
        "fd_grad": fd.grad.tolist(),
        "fd_se": fd.se.tolist(),
        "fd_small_grad": fd_s.grad.tolist(),
        "fd_small_cosine": est.cosine(fd_s.grad, fd.grad),
        "fd_small_rel_error": est.rel_error(fd_s.grad, fd.grad),
        "fd_snr": est.snr(fd),
    }
    for name in ("smoothed", *DERIVATIVES):
        if name in c.res:
            g = c.res[name][k]
            entry[name] = {
                "grad": g.grad.tolist(),
                "se": g.se.tolist(),
                "cosine": est.cosine(g.grad, fd.grad),
                "rel_error": est.rel_error(g.grad, fd.grad),
                "n_bad": g.n_bad,
                "snr": est.snr(g),
                "cosine_ceiling": est.cosine_ceiling(g, fd),
            }
    return entry


def _cost(c: Check) -> dict:
    n = len(c.settings)
    cost = {
        "fd": {"rows_per_gradient": c.res["fd"][0].rows, "wall_s_per_gradient": c.wall["fd"] / (2 * n)},
        "smoothed": {"rows_per_gradient": c.res["smoothed"][0].rows, "wall_s_per_gradient": c.wall["smoothed"] / n},
    }
    for name in DERIVATIVES:
        if name in c.res:
            g0 = c.res[name][0]
            cost[name] = {
                "jvp_rows_per_gradient": g0.jvp_rows,
                "vjp_rows_per_gradient": g0.vjp_rows,
                "wall_s_per_gradient": c.wall[name] / n,
            }
    return cost


def _choose(c: Check, order: list[str], log) -> tuple[str, str]:
    """``(estimator, why)``: the first candidate of ``order`` that passes (``auto``), or the spec's."""
    es = c.spec.estimator
    if es.name != "auto":
        if es.name in DERIVATIVES:
            _derivative(c, es.name, log)
        if es.name == "fd" or passes(c, es.name):
            return es.name, "set in the spec; the check supports it"
        if c.spec.check.fallback:
            return "smoothed", f"{es.name}, set in the spec, fails its check; check.fallback: smoothed trains instead"
        return es.name, "set in the spec; the check does NOT support it"
    failed = []
    for name in order:
        if name in DERIVATIVES:
            if not c.problem.has_jvp:
                failed.append(f"{name} (no derivatives)")
                continue
            _derivative(c, name, log)
        if passes(c, name):
            tried = f"; before it {', '.join(failed)} failed" if failed else ""
            return name, f"the first of the evidence's order {order} that passes its check{tried}"
        failed.append(name)
    return "smoothed", (
        f"none of {order} passes its check; smoothed is used anyway (its target, the smoothed "
        "objective's gradient, is well defined)"
    )


def run_check(problem, spec, log=print) -> dict:
    """Run the check; returns a JSON-ready dict with per-setting metrics, costs and the chosen estimator."""
    cs, es = spec.check, spec.estimator
    h = cs.fd_step or es.sigma
    c = Check(problem, spec, problem.check_rows(cs.trials), [], h, cs.fd_step_small or h / 4)
    c.settings = _settings(problem, spec, np.random.default_rng([spec.seed, 11]))
    _references(c, log)
    _derivative(c, "pathwise", log)
    order, source = evidence.candidate_order(es) if es.name == "auto" else ([], "")
    chosen, why = _choose(c, order, log)
    per = [_setting(c, k) for k in range(len(c.settings))]
    noisy = [k for k, e in enumerate(per) if e["fd_snr"] < 1.0]
    if noisy:
        why += (
            f"; the FD reference is mostly noise (SNR < 1) at setting(s) {noisy}: its cosines say little, "
            "more check.trials would"
        )
    out = {
        "trials": c.rows.n,
        "fd_step": h,
        "fd_step_small": c.h_small,
        "sigma": es.sigma,
        "pairs": cs.pairs,
        "min_cosine": cs.min_cosine,
        "max_rel_error": cs.max_rel_error,
        "settings": per,
        "cost": _cost(c),
        "noisy_reference_settings": noisy,
        "pathwise_passes": passes(c, "pathwise"),
        "smoothed_pathwise_passes": passes(c, "smoothed_pathwise") if "smoothed_pathwise" in c.res else None,
        "smoothed_passes": passes(c, "smoothed"),
        "chosen": chosen,
        "reason": why,
        "refused": None,
        "order": order,
        "order_source": source,
        "trials_simulated": c.trials,
        "coordinates": problem.param.names(),
    }
    if es.name not in ("auto", "fd") and chosen == es.name and not passes(c, es.name):
        out["refused"] = refusal(out, es.name)
    log(f"check: {format_check(out)}")
    return out


def refusal(chk: dict, name: str) -> str:
    """The one-line reason a named estimator that failed its check does not train: the check's figures."""
    if name == "smoothed":
        bound = f"cosine >= check.smoothed_min_cosine {chk['smoothed_min_cosine']:g}"
    else:
        bound = f"cosine >= check.min_cosine {chk['min_cosine']:g} and rel error <= check.max_rel_error "
        bound += f"{chk['max_rel_error']:g}"
    got = ", ".join(
        f"setting {k}: cos {e[name]['cosine']:.2f} rel {e[name]['rel_error']:.2f}"
        for k, e in enumerate(chk["settings"])
        if name in e
    )
    return (
        f"estimator {name}: fails its check ({bound} at every setting, against central differences of "
        f"{chk['trials']} trials; got {got}); see check.json, or set check.fallback: true to train with "
        "smoothed, or estimator.name: auto"
    )


def format_check(c: dict) -> str:
    parts = []
    for k, e in enumerate(c["settings"]):
        s = f"setting {k}: F={e['objective']:.3g}"
        for name in ("pathwise", "smoothed_pathwise", "smoothed"):
            if name in e:
                s += f", {name} cos {e[name]['cosine']:.2f} rel {e[name]['rel_error']:.2f}"
        s += f", fd(h/4) cos {e['fd_small_cosine']:.2f}"
        parts.append(s)
    return "; ".join(parts) + f" -> {c['chosen']} ({c['reason']})"


def unchecked(spec) -> dict:
    """The decision without a check (``check.enabled: false``): ``auto`` takes the evidence's first candidate."""
    es = spec.estimator
    order, source = evidence.candidate_order(es) if es.name == "auto" else ([], "")
    chosen = order[0] if es.name == "auto" else es.name
    return {
        "settings": [],
        "chosen": chosen,
        "reason": "check disabled in the spec" + (f"; auto takes the first of {order} ({source})" if order else ""),
        "cost": {},
        "pathwise_passes": None,
        "smoothed_passes": None,
        "coordinates": [],
        "order": order,
        "order_source": source,
        "trials_simulated": 0,
    }
