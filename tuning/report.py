"""The tuning report (``report.md``): the estimator check, the learning curves, and Table 1's gains against the
tuned ones on the held-out trials (and the report's, which no selection saw), per surface with 95 % intervals,
for each perception the job ran (:mod:`.stats`, :mod:`.figures`)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from . import figures
from .stats import overall

#: The issue's targets: held-out mean y_targ (mm) per surface, every trial reached.
TARGET_MM = {"planar": 1.0, "convex": 3.0, "concave": 3.0}
ESTIMATORS = ("pathwise", "smoothed_pathwise", "smoothed")


def _fmt_y(side) -> str:
    if side["y_targ_mean_mm"] is None:
        return "n/a"
    sd = side["y_targ_sd_mm"]
    s = f"{side['y_targ_mean_mm']:.2f} ± {sd:.2f}" if sd is not None else f"{side['y_targ_mean_mm']:.2f}"
    ci = side["y_targ_ci95_mm"]
    return s + (f" [{ci[0]:.2f}, {ci[1]:.2f}]" if ci else "")


def _fmt_ci(ci, scale=1.0, digits=3) -> str:
    return "n/a" if ci is None else f"[{ci[0] * scale:.{digits}g}, {ci[1] * scale:.{digits}g}]"


def _check_rows(chk: dict) -> list[str]:
    names = [n for n in ESTIMATORS if any(n in e for e in chk["settings"])]
    head = " | ".join(f"{n} cos | {n} rel" for n in names)
    L = [
        f"| setting | objective | reached | {head} | FD h={chk['fd_step_small']:g} vs h={chk['fd_step']:g}: cos "
        "| rel | SNR: FD | smoothed |",
        "| --- | --- | --- | " + " | ".join("--- | ---" for _ in names) + " | --- | --- | --- | --- |",
    ]
    for k, e in enumerate(chk["settings"]):
        cells = []
        for n in names:
            g = e.get(n)
            ceil = f" ({g['cosine_ceiling']:.2f})" if g and "cosine_ceiling" in g else ""
            cells.append(f"{g['cosine']:.3f}{ceil} | {g['rel_error']:.3f}" if g else "n/a | n/a")
        sm = e.get("smoothed", {})
        snrs = f"{e['fd_snr']:.2f} | {sm['snr']:.2f}" if "fd_snr" in e and "snr" in sm else "n/a | n/a"
        L.append(
            f"| {k} (|theta| {np.linalg.norm(e['theta']):.2f}) | {e['objective']:.3f} | {e['reached'] * 100:.0f} %"
            f" | {' | '.join(cells)} | {e['fd_small_cosine']:.3f} | {e['fd_small_rel_error']:.3f} | {snrs} |"
        )
    return L


def check_md(chk: dict) -> list[str]:
    """The estimator check's section."""
    if not chk.get("settings"):
        return [f"No estimator check ({chk.get('reason')}); estimator: **{chk['chosen']}**."]
    L = [
        f"Batch of {chk['trials']} training trials (common random numbers); reference: central differences of "
        f"the batch-mean objective at step h = {chk['fd_step']:g} in theta; smoothed: sigma = {chk['sigma']:g}, "
        f"{chk['pairs']} antithetic pairs per trial. A derivative estimator passes when cos >= "
        f"{chk['min_cosine']:g} and rel <= {chk['max_rel_error']:g} at every setting. Cosines in brackets: the "
        "ceiling the two estimates' noise allows.",
        "",
    ]
    L += _check_rows(chk)
    L.append("")
    cost = [
        f"{n}: {c.get('rows_per_gradient', 0) + c.get('jvp_rows_per_gradient', 0) + c.get('vjp_rows_per_gradient', 0)}"
        f" trials, {c['wall_s_per_gradient']:.1f} s"
        for n, c in chk["cost"].items()
    ]
    L.append("Cost per gradient (wall times include compiling on first use): " + "; ".join(cost) + ".")
    if chk.get("order"):
        L.append(f"`auto` tried {', '.join(chk['order'])} in that order ({chk.get('order_source', '')}).")
    L += ["", f"**Estimator used: {chk['chosen']}** ({chk['reason']})."]
    return L


def table_md(table: list[dict]) -> list[str]:
    L = [
        "| surface | object | n | Table 1 y_targ mm (mean ± sd [95 % CI]) | tuned y_targ mm | Table 1 success | "
        "tuned success | success diff [95 % CI] | Table 1 moves | tuned moves | loss diff tuned - Table 1 "
        "[95 % t] [95 % bootstrap] |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in table:
        p, t = r["paper"], r["tuned"]
        mv = lambda s: "n/a" if s["moves_mean"] is None else f"{s['moves_mean']:.0f}"  # noqa: E731
        L.append(
            f"| {r['surface']} | {r['object']} | {p['n']} | {_fmt_y(p)} | {_fmt_y(t)} | "
            f"{p['success_rate'] * 100:.0f} % | {t['success_rate'] * 100:.0f} % | "
            f"{r['success_diff'] * 100:+.0f} % {_fmt_ci(r['success_diff_ci95_bootstrap'], 100, 0)} | "
            f"{mv(p)} | {mv(t)} | {r['loss_diff_mean']:+.3f} {_fmt_ci(r['loss_diff_ci95_t'])} "
            f"{_fmt_ci(r['loss_diff_ci95_bootstrap'])} |"
        )
    return L


def criteria_md(table: list[dict]) -> list[str]:
    """The targets on one table: beats Table 1's loss (CI below 0); per surface the mean y_targ target, all reached."""
    allrow = overall(table)
    ci = allrow["loss_diff_ci95_t"]
    L = [
        f"- tuned beats Table 1's gains on the objective, 95 % CI excluding zero: "
        f"{'yes' if ci is not None and ci[1] < 0 else 'no'} (difference {allrow['loss_diff_mean']:+.3f}, t-interval "
        f"{_fmt_ci(ci)})"
    ]
    for s, target in TARGET_MM.items():
        rows = [r for r in table if r["surface"] == s and r["object"] == "all"] or [
            r for r in table if r["surface"] == s
        ]
        if rows:
            t = rows[0]["tuned"]
            y, ok_all = t["y_targ_mean_mm"], t["success_rate"] == 1.0
            met = y is not None and y <= target and ok_all
            L.append(
                f"- {s}: mean y_targ <= {target:g} mm with every trial reached: {'yes' if met else 'no'} "
                f"({'n/a' if y is None else f'{y:.2f} mm'} {_fmt_ci(t['y_targ_ci95_mm'])}, "
                f"{t['success_rate'] * 100:.0f} % reached)"
            )
    return L


def _sets_md(final: dict) -> list[str]:
    L = []
    titles = {
        "heldout": "Held-out: paper gains vs tuned (Table 1's and the tuned gains on the same trials and seeds)",
        "report_heldout": "Report set, which no step or selection saw: paper gains vs tuned (same trials)",
    }
    for name, by_p in final["tables"].items():
        for perc, table in by_p.items():
            L += [f"## {titles[name]}, {perc} perception", ""] + table_md(table) + [""]
            L += ["Targets:", ""] + criteria_md(table) + [""]
    return L


#: The physics config's fields the report's header names (final.json records them all).
HEADER_PHYSICS = ("timestep_s", "cone", "iterations", "ls_iterations")


def _header(spec, final: dict) -> list[str]:
    t = final["trials_simulated"]
    physics = ", ".join(f"{k} {final['physics'][k]}" for k in HEADER_PHYSICS)
    return [
        f"# Gain tuning: {spec.name}",
        "",
        f"Spec: `{spec.source}`; device {final['device']}; {final['steps_done']} of {final['steps']} steps"
        + (" (stopped by the time budget)" if final["stopped_by_time_budget"] else "")
        + f"; {final['wall_s']:.0f} s wall time; precision {spec.precision}; estimator {final['estimator']}; "
        f"gains of step {final['selected_step']} (select: {final['select']}).",
        f"Trials simulated: {t['check']} in the check, {t['train']} in training, {t['heldout_during_training']} "
        f"held-out during training, {t['final']} in the final comparison.",
        f"Physics: {physics}; "
        f"curved surfaces bent from a {spec.sheet.length_mm:g} mm foam sheet rising {spec.sheet.rise_mm:g} mm"
        + (" (the calibrated default)." if spec.sheet.is_default else " (set by the spec's `sheet:`)."),
        f"Free coordinates ({len(final['coordinates'])}): " + ", ".join(f"`{n}`" for n in final["coordinates"]),
        "",
    ]


def _objective_md(spec, hist: dict, final: dict) -> list[str]:
    L = ["## Learning curves", ""]
    if final["steps_done"] == 0:
        start = (
            f"the schedule that the spec's `schedule:` builds from `base_gains` (`{spec.base_gains}`)"
            if spec.schedule is not None
            else f"the spec's `base_gains` (`{spec.base_gains}`)"
        )
        L.append(f"No training steps: the tuned side below is the start, {start}, evaluated as it is.")
    else:
        L.append("![learning curves](curves.png)")
    tv, hv = hist["train_value"], hist["heldout_value"]
    if tv:
        L += [
            "",
            f"Train objective {tv[0]:.3f} -> {tv[-1]:.3f} (estimator's value at each step's gains); held-out "
            f"{hv[0]:.3f} -> {hv[-1]:.3f}.",
        ]
    return L + ["", "![y_targ histogram](y_targ_hist.png)", ""]


def write_report(out, spec, chk: dict, hist: dict, final: dict) -> None:
    """``report.md``, ``curves.png`` and ``y_targ_hist.png`` in ``out``."""
    out = Path(out)
    figures.curves_png(out / "curves.png", hist)
    figures.y_targ_histogram_png(out / "y_targ_hist.png", final["evaluations"], spec.report.histogram_bins)
    L = _header(spec, final) + ["## Estimator check", ""] + check_md(chk) + [""] + _objective_md(spec, hist, final)
    L += _sets_md(final)
    L += ["## Tuned values", ""]
    for s, vals in final["values"].items():
        L.append(f"- **{s}**: " + ", ".join(f"`{k}` = {v:.4g}" for k, v in vals.items()))
    L += [
        "",
        "Files: "
        + ", ".join(f"`{f}`" for f in final["gains_files"])
        + " (gains or schedules alike: `mjx-push reproduce --gains`, a scenario's `gains: path`, "
        "`mjx-push deploy --gains`; `schedule.load_controller`).",
        "",
    ]
    path = out / "report.md"
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text("\n".join(L))
    os.replace(tmp, path)
