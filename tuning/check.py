"""The estimator check: are the gradient estimators right on *this* objective, before training trusts them?

At several gain settings (``theta = 0`` and random points at distance
``check.radius``), on a fixed batch of training trials with common random
numbers, each estimator is compared with central finite differences of the
batch-mean objective at step ``fd_step`` (the reference; by default the
smoothing scale ``estimator.sigma``, the scale of an optimiser step): cosine
similarity and relative error ``|g - g_fd| / |g_fd|``, plus each one's cost in
trial evaluations and wall time. Each also gets its signal-to-noise ratio (``|g| / |se|``) and
the cosine ceiling its noise and the reference's allow (:func:`estimators.cosine_ceiling`): with a
reference whose SNR is below 1 a low cosine says little, and the check says so. FD at a smaller step
``fd_step_small`` is compared with the reference too: when the two disagree the objective is not
smooth at that scale (contact events, status changes), which is when pathwise
derivatives cannot be trusted.

Decision (``estimator: auto``): pathwise if at *every* setting its cosine is
``>= min_cosine`` and its relative error ``<= max_rel_error``; otherwise the
smoothed estimator (whose target, the gradient of the Gaussian-smoothed
objective, is well defined for any objective). The report flags the smoothed
estimator when its cosine falls below ``smoothed_min_cosine``. Pathwise derivatives are taken in the spec's
``estimator.mode`` (forward or reverse); a spec that trains with ``smoothed_pathwise`` has it checked too, by
the pathwise criteria.
"""

from __future__ import annotations

import time

import numpy as np

from mjx_push import trial

from . import estimators as est
from .problem import execute


def _settings(problem, spec, rng):
    d = problem.param.d
    out = [np.zeros(d)]
    for _ in range(spec.check.settings - 1):
        th = spec.check.radius * rng.standard_normal(d)
        out.append(np.asarray(problem.param.project(np.asarray(th, np.float32)), np.float64))
    return out


def run_check(problem, spec, log=print) -> dict:
    """Run the check; returns a JSON-ready dict with per-setting metrics, costs and the chosen estimator."""
    cs, es = spec.check, spec.estimator
    h = cs.fd_step or es.sigma
    h_small = cs.fd_step_small or h / 4
    rows = problem.check_rows(cs.trials)
    rng = np.random.default_rng([spec.seed, 11])
    settings = _settings(problem, spec, rng)
    fd_plans = [p for th in settings for p in (est.fd_plan(problem, th, rows, h),
                                               est.fd_plan(problem, th, rows, h_small), est.value_plan(th, rows))]
    sm_plans = [est.smoothed_plan(problem, th, rows, es.sigma, cs.pairs, rng) for th in settings]
    # The plain rows of FD and smoothed share one batched call; forward-mode rows another.
    t0 = time.perf_counter()
    out = execute(problem, fd_plans + sm_plans, spec.primal_via_jvp)
    t_plain = time.perf_counter() - t0
    res = {"fd": out[: len(fd_plans)], "smoothed": out[len(fd_plans):]}
    n_fd, n_sm = sum(p.rows.n for p in fd_plans), sum(p.rows.n for p in sm_plans)
    wall = {"fd": t_plain * n_fd / (n_fd + n_sm), "smoothed": t_plain * n_sm / (n_fd + n_sm)}
    log(f"check: FD and smoothed at {len(settings)} setting(s): {n_fd} + {n_sm} rows, {t_plain:.1f} s")
    if problem.has_jvp:
        _derivative_checks(problem, es, settings, rows, spec.primal_via_jvp, res, wall, log)
    per = []
    for k, th in enumerate(settings):
        fd, fd_s, value = res["fd"][3 * k], res["fd"][3 * k + 1], res["fd"][3 * k + 2]
        entry = {
            "theta": th.tolist(),
            "objective": float(np.mean(value.loss)),
            "reached": float(np.mean(value.metrics["status"] == trial.REACHED)),
            "fd_grad": fd.grad.tolist(),
            "fd_se": fd.se.tolist(),
            "fd_small_grad": fd_s.grad.tolist(),
            "fd_small_cosine": est.cosine(fd_s.grad, fd.grad),
            "fd_small_rel_error": est.rel_error(fd_s.grad, fd.grad),
            "fd_snr": est.snr(fd),
        }
        for name in ("smoothed", "pathwise", "smoothed_pathwise"):
            if name not in res:
                continue
            g = res[name][k]
            entry[name] = {"grad": g.grad.tolist(), "se": g.se.tolist(), "cosine": est.cosine(g.grad, fd.grad),
                           "rel_error": est.rel_error(g.grad, fd.grad), "n_bad": g.n_bad,
                           "snr": est.snr(g), "cosine_ceiling": est.cosine_ceiling(g, fd)}
        per.append(entry)
    n_set = len(settings)
    cost = {
        "fd": {"rows_per_gradient": res["fd"][0].rows, "wall_s_per_gradient": wall["fd"] / (2 * n_set)},
        "smoothed": {"rows_per_gradient": res["smoothed"][0].rows, "wall_s_per_gradient": wall["smoothed"] / n_set},
    }
    for name in ("pathwise", "smoothed_pathwise"):
        if name in res:
            g0 = res[name][0]
            cost[name] = {"jvp_rows_per_gradient": g0.jvp_rows, "vjp_rows_per_gradient": g0.vjp_rows,
                          "wall_s_per_gradient": wall[name] / n_set}
    passes = {name: name in res and all(e[name]["cosine"] >= cs.min_cosine and e[name]["rel_error"] <= cs.max_rel_error
                                        for e in per) for name in ("pathwise", "smoothed_pathwise")}
    pw_ok = passes["pathwise"]
    sm_ok = all(e["smoothed"]["cosine"] >= cs.smoothed_min_cosine for e in per)
    if es.name == "auto":
        chosen = "pathwise" if pw_ok else "smoothed"
        sm_note = "passes" if sm_ok else "is below smoothed_min_cosine (used anyway: its target is well defined)"
        why = ("pathwise agrees with central differences at every setting" if pw_ok else
               ("pathwise fails the check" if "pathwise" in res else "no forward mode") + f"; smoothed {sm_note}")
    else:
        chosen = es.name
        ok = {**passes, "smoothed": sm_ok, "fd": True}[chosen]
        why = f"set in the spec; the check {'supports' if ok else 'does NOT support'} it"
    noisy = [k for k, e in enumerate(per) if e["fd_snr"] < 1.0]
    if noisy:
        why += (f"; the FD reference is mostly noise (SNR < 1) at setting(s) {noisy}: its cosines say little, "
                "more check.trials would")
    out = {
        "trials": rows.n,
        "fd_step": h,
        "fd_step_small": h_small,
        "sigma": es.sigma,
        "pairs": cs.pairs,
        "min_cosine": cs.min_cosine,
        "max_rel_error": cs.max_rel_error,
        "settings": per,
        "cost": cost,
        "noisy_reference_settings": noisy,
        "pathwise_passes": bool(pw_ok),
        "smoothed_pathwise_passes": bool(passes["smoothed_pathwise"]) if "smoothed_pathwise" in res else None,
        "smoothed_passes": bool(sm_ok),
        "chosen": chosen,
        "reason": why,
        "coordinates": problem.param.names(),
    }
    log(f"check: {format_check(out)}")
    return out


def _derivative_checks(problem, es, settings, rows, primal_via_jvp, res, wall, log):
    """Pathwise (forward or reverse mode, as ``es.mode``) and, when the spec trains with it, smoothed pathwise."""
    names = ["pathwise"] + (["smoothed_pathwise"] if es.name == "smoothed_pathwise" else [])
    rng = np.random.default_rng(0)
    for name in names:
        plans = [est.spec_plan(problem, es, name, th, rows, rng) for th in settings]
        t0 = time.perf_counter()
        res[name] = execute(problem, plans, primal_via_jvp)
        wall[name] = time.perf_counter() - t0
        kind = "reverse-mode" if es.mode == "reverse" else "forward-mode"
        log(f"check: {name} at {len(settings)} setting(s): {sum(p.rows.n for p in plans)} {kind} rows, "
            f"{wall[name]:.1f} s")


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
    """The decision without a check (``check.enabled: false``): ``auto`` means smoothed."""
    chosen = "smoothed" if spec.estimator.name == "auto" else spec.estimator.name
    return {"settings": [], "chosen": chosen, "reason": "check disabled in the spec", "cost": {},
            "pathwise_passes": None, "smoothed_passes": None, "coordinates": []}
