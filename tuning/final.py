"""The job's end: the selected gains, Table 1's against them on the held-out (and report) trials, the files.

``select: last`` keeps the gains the last step left; ``best_heldout`` the step's gains with the lowest held-out
loss (the final evaluation included), which makes the held-out trials part of the selection: the spec's
``report_heldout`` trials, which no step or selection saw, are then the unbiased figure. Each set runs with the
oracle's perception (the tuner's programs) and, with ``report.perception: [oracle, cnn]``, with the tactile CNN
in the loop (the engine's programs).
"""

from __future__ import annotations

import time

import jax
import numpy as np

from mjx_push import control, determinism

from . import report as report_mod
from . import stats
from .outputs import eval_json, history_json, write_gains_files, write_json

#: The sets of trials the final comparison reports, with their problem attribute.
SETS = (("heldout", "heldout_ids"), ("report_heldout", "report_ids"))


def select_step(spec, hist: dict, n_done: int) -> int:
    """The step whose gains the job ends with (``spec.select``)."""
    if spec.select == "last":
        return n_done
    hv = np.asarray(hist["heldout_value"][: n_done + 1], np.float64)
    ok = np.isfinite(hv)
    return int(np.nonzero(ok)[0][np.argmin(hv[ok])]) if ok.any() else n_done


def compare_sets(spec, problem, theta, log) -> dict:
    """``{set: {perception: (cells, Eval with Table 1's gains, Eval with theta)}}`` for each non-empty set."""
    out = {}
    for name, attr in SETS:
        ids = getattr(problem, attr)
        if not len(ids):
            continue
        rows = problem.rows(ids)
        out[name] = {}
        for perception in spec.report.perception:
            if perception == "cnn" and not hasattr(problem, "compare_with_cnn"):
                log(f"final {name}: this problem has no CNN in the loop; oracle only")
                continue
            t0 = time.perf_counter()
            fn = problem.compare if perception == "oracle" else problem.compare_with_cnn
            ev_t, ev_p = fn(theta, control.Gains.paper(), rows)
            log(f"final {name} evaluation ({perception}): {2 * rows.n} trials in {time.perf_counter() - t0:.1f} s")
            out[name][perception] = (problem.cell_info(rows.trial), ev_p, ev_t)
    return out


def _trials(hist: dict, chk: dict, evals: dict) -> dict:
    final_n = sum(2 * len(ev_p.loss) for by_p in evals.values() for _, ev_p, _ in by_p.values())
    return {
        "check": int(chk.get("trials_simulated", 0)),
        "train": int(np.nansum(hist["train_trials"])),
        "heldout_during_training": int(np.nansum(hist["eval_trials"])),
        "final": int(final_n),
    }


def finish(spec, problem, chk: dict, hist: dict, n_done: int, stopped: bool, out, log, t_start: float) -> dict:
    """Evaluate, select, write every file of the job's end; returns ``final.json``'s contents."""
    evals = compare_sets(spec, problem, hist["theta"][n_done], log)
    if "heldout" in evals:
        hist["heldout_value"][n_done], hist["heldout_reached"][n_done], hist["heldout_y_targ_mm"][n_done] = (
            stats.heldout_stats(evals["heldout"]["oracle"][2])
        )
    chosen = select_step(spec, hist, n_done)
    theta_f = np.asarray(hist["theta"][chosen], np.float64)
    if chosen != n_done:
        log(
            f"select: best_heldout picks the gains of step {chosen} (held-out loss "
            f"{hist['heldout_value'][chosen]:.3f} against {hist['heldout_value'][n_done]:.3f} at the end)"
        )
        evals = compare_sets(spec, problem, theta_f, log)
    history = history_json(hist, n_done, problem.param.names())
    write_json(out / "history.json", history)
    files = write_gains_files(problem.param, theta_f, out, spec, n_done)
    tables = {
        name: {
            perc: stats.heldout_table(cells, ev_p, ev_t, seed=spec.seed) for perc, (cells, ev_p, ev_t) in by_p.items()
        }
        for name, by_p in evals.items()
    }
    ho_cells, ho_p, ho_t = evals["heldout"]["oracle"]
    final = {
        "steps_done": n_done,
        "steps": spec.steps,
        "stopped_by_time_budget": stopped,
        "estimator": chk["chosen"],
        "select": spec.select,
        "selected_step": chosen,
        "theta": theta_f.tolist(),
        "coordinates": problem.param.names(),
        "values": {
            s: dict(zip([e.name for e in problem.param.entries], v.tolist(), strict=True))
            for s, v in zip(problem.param.sets, problem.param.values(theta_f), strict=True)
        },
        "gains_files": files,
        "table": tables["heldout"]["oracle"],
        "tables": tables,
        "heldout": {"cells": ho_cells, "paper": eval_json(ho_p), "tuned": eval_json(ho_t)},
        "evaluations": {
            name: {
                perc: {"cells": cells, "paper": eval_json(ev_p), "tuned": eval_json(ev_t)}
                for perc, (cells, ev_p, ev_t) in by_p.items()
            }
            for name, by_p in evals.items()
        },
        "trials_simulated": _trials(hist, chk, evals),
        "physics": spec.physics.to_dict(),
        "wall_s": time.perf_counter() - t_start,
        "device": str(jax.devices()[0].device_kind),
        "xla_deterministic_ops": determinism.active(),
    }
    write_json(out / "final.json", final)
    report_mod.write_report(out, spec, chk, history, final)
    log(f"wrote {out}/report.md; tuned gains: {', '.join(files)}")
    return final
