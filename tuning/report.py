"""The tuning report: estimator check, objective curves, and the held-out comparison (paper vs tuned gains).

The held-out comparison runs every held-out trial twice, with ``Gains.paper()``
and with the tuned gains, on the same placements, physics draws and perception
noise, so differences are paired: per group (surface x object, surface, all) it
gives, for each gains, mean +- sd y_targ over reached trials with a 95 %
t-interval of the mean, the success rate and the mean moves of reached trials,
and for the pair the mean per-trial loss difference (tuned - paper) with a 95 %
t-interval and a 95 % paired-bootstrap interval, and the success-rate
difference with a paired-bootstrap interval.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from mjx_push import trial

N_BOOT = 4000


def _t975(df: int) -> float:
    try:
        from scipy import stats

        return float(stats.t.ppf(0.975, df))
    except ImportError:  # pragma: no cover
        return 1.96


def t_interval(x) -> tuple[float, float] | None:
    x = np.asarray(x, np.float64)
    if len(x) < 2:
        return None
    m, s = x.mean(), x.std(ddof=1)
    h = _t975(len(x) - 1) * s / math.sqrt(len(x))
    return float(m - h), float(m + h)


def bootstrap_interval(x, rng, n_boot=N_BOOT) -> tuple[float, float] | None:
    """95 % percentile interval of the mean of ``x`` (paired differences: resample trials)."""
    x = np.asarray(x, np.float64)
    if len(x) < 2:
        return None
    idx = rng.integers(0, len(x), (n_boot, len(x)))
    means = x[idx].mean(1)
    return float(np.percentile(means, 2.5)), float(np.percentile(means, 97.5))


def _side(ev, idx) -> dict:
    st = np.asarray(ev.metrics["status"])[idx]
    y = np.asarray(ev.metrics["y_targ_mm"])[idx]
    mv = np.asarray(ev.metrics["moves"])[idx]
    reached = st == trial.REACHED
    yr = y[reached]
    return {
        "n": int(len(idx)),
        "success_rate": float(reached.mean()) if len(idx) else float("nan"),
        "y_targ_mean_mm": float(yr.mean()) if len(yr) else None,
        "y_targ_sd_mm": float(yr.std(ddof=1)) if len(yr) > 1 else None,
        "y_targ_ci95_mm": t_interval(yr),
        "moves_mean": float(mv[reached].mean()) if len(yr) else None,
        "loss_mean": float(np.mean(np.asarray(ev.loss)[idx])),
    }


def heldout_table(cells: list[dict], ev_paper, ev_tuned, seed: int = 0) -> list[dict]:
    """Rows per (surface, object), per surface and overall; see the module docstring.

    Each row's bootstrap draws come from a generator seeded by ``seed`` and the row's trial indices, so rows over
    the same trials (one surface's "all" and the overall row) get the same intervals.
    """
    surf = np.array([c["surface"] for c in cells])
    obj = np.array([c["object"] for c in cells])
    groups = []
    for s in dict.fromkeys(surf):
        for o in dict.fromkeys(obj):
            idx = np.nonzero((surf == s) & (obj == o))[0]
            if len(idx):
                groups.append(({"surface": s, "object": o}, idx))
        if len(set(obj)) > 1:
            groups.append(({"surface": s, "object": "all"}, np.nonzero(surf == s)[0]))
    groups.append(({"surface": "all", "object": "all"}, np.arange(len(cells))))
    rows = []
    for key, idx in groups:
        dl = np.asarray(ev_tuned.loss)[idx] - np.asarray(ev_paper.loss)[idx]
        ds = ((np.asarray(ev_tuned.metrics["status"])[idx] == trial.REACHED).astype(float)
              - (np.asarray(ev_paper.metrics["status"])[idx] == trial.REACHED).astype(float))
        rng = np.random.default_rng([seed, 17, *idx.tolist()])
        rows.append({
            **key,
            "paper": _side(ev_paper, idx),
            "tuned": _side(ev_tuned, idx),
            "loss_diff_mean": float(dl.mean()),
            "loss_diff_ci95_t": t_interval(dl),
            "loss_diff_ci95_bootstrap": bootstrap_interval(dl, rng),
            "success_diff": float(ds.mean()),
            "success_diff_ci95_bootstrap": bootstrap_interval(ds, rng),
        })
    return rows


def _fmt_y(side) -> str:
    if side["y_targ_mean_mm"] is None:
        return "n/a"
    sd = side["y_targ_sd_mm"]
    s = f"{side['y_targ_mean_mm']:.2f} ± {sd:.2f}" if sd is not None else f"{side['y_targ_mean_mm']:.2f}"
    ci = side["y_targ_ci95_mm"]
    return s + (f" [{ci[0]:.2f}, {ci[1]:.2f}]" if ci else "")


def _fmt_ci(ci, scale=1.0, digits=3) -> str:
    return "n/a" if ci is None else f"[{ci[0] * scale:.{digits}g}, {ci[1] * scale:.{digits}g}]"


def curves_png(path, hist: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tv = np.asarray(hist["train_value"], np.float64)
    hv = np.asarray(hist["heldout_value"], np.float64)
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.8))
    ax[0].plot(np.arange(len(tv)), tv, "o-", label="train (estimator's value)")
    k = np.nonzero(np.isfinite(hv))[0]
    ax[0].plot(k, hv[k], "s-", label="held-out")
    ax[0].set_xlabel("step (objective at the gains before the step)")
    ax[0].set_ylabel("batch-mean loss")
    ax[0].legend()
    ax[0].grid(alpha=0.3)
    hr = np.asarray(hist["heldout_reached"], np.float64)
    hy = np.asarray(hist["heldout_y_targ_mm"], np.float64)
    ax[1].plot(k, hr[k] * 100, "s-", color="C2", label="held-out reached (%)")
    ax[1].set_xlabel("step")
    ax[1].set_ylabel("reached (%)")
    ax2 = ax[1].twinx()
    ax2.plot(k, hy[k], "^-", color="C3", label="held-out mean y_targ (mm)")
    ax2.set_ylabel("mean y_targ of reached (mm)")
    ax[1].legend(loc="upper left")
    ax2.legend(loc="upper right")
    fig.tight_layout()
    path = Path(path)
    tmp = path.with_name(path.stem + ".tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    os.replace(tmp, path)


def _check_md(chk: dict) -> list[str]:
    L = []
    if not chk.get("settings"):
        return [f"No estimator check ({chk.get('reason')}); estimator: **{chk['chosen']}**."]
    L.append(f"Batch of {chk['trials']} training trials (common random numbers); reference: central "
             f"differences of the batch-mean objective at step h = {chk['fd_step']:g} in theta; smoothed: "
             f"sigma = {chk['sigma']:g}, {chk['pairs']} antithetic pairs per trial. Pathwise passes when "
             f"cos >= {chk['min_cosine']:g} and rel <= {chk['max_rel_error']:g} at every setting.")
    L.append("")
    L.append("| setting | objective | reached | pathwise cos | pathwise rel | smoothed cos (ceiling) | smoothed rel | "
             f"FD h={chk['fd_step_small']:g} vs h={chk['fd_step']:g}: cos | rel | SNR: FD | smoothed |")
    L.append("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for k, e in enumerate(chk["settings"]):
        pw = e.get("pathwise")
        sm = e["smoothed"]
        ceil = f" ({sm['cosine_ceiling']:.2f})" if "cosine_ceiling" in sm else ""
        snrs = (f"{e['fd_snr']:.2f} | {sm['snr']:.2f}" if "fd_snr" in e else "n/a | n/a")
        L.append(f"| {k} (|theta| {np.linalg.norm(e['theta']):.2f}) | {e['objective']:.3f} | "
                 f"{e['reached'] * 100:.0f} % | "
                 + (f"{pw['cosine']:.3f} | {pw['rel_error']:.3f}" if pw else "n/a | n/a")
                 + f" | {sm['cosine']:.3f}{ceil} | {sm['rel_error']:.3f} | {e['fd_small_cosine']:.3f} | "
                 f"{e['fd_small_rel_error']:.3f} | {snrs} |")
    L.append("")
    L.append("SNR: |gradient| / |standard error| over the check's trials (below about 1: mostly noise). Ceiling: "
             "the cosine two unbiased estimates with these noise levels would have on average if their noise were "
             "independent (the check's common random numbers correlate it, so a measured cosine can exceed it).")
    L.append("")
    c = chk["cost"]
    cost = [f"FD: {c['fd']['rows_per_gradient']} trials, {c['fd']['wall_s_per_gradient']:.1f} s",
            f"smoothed: {c['smoothed']['rows_per_gradient']} trials, {c['smoothed']['wall_s_per_gradient']:.1f} s"]
    if "pathwise" in c:
        cost.append(f"pathwise: {c['pathwise']['jvp_rows_per_gradient']} forward-mode trials, "
                    f"{c['pathwise']['wall_s_per_gradient']:.1f} s")
    L.append("Cost per gradient (wall times include compiling on first use; FD and smoothed rows share one "
             "batched call, whose time is split by rows): " + "; ".join(cost) + ".")
    L.append("")
    L.append(f"**Estimator used: {chk['chosen']}** ({chk['reason']}).")
    return L


def write_report(out, spec, chk: dict, hist: dict, final: dict) -> None:
    out = Path(out)
    curves_png(out / "curves.png", hist)
    L = [f"# Gain tuning: {spec.name}", ""]
    L.append(f"Spec: `{spec.source}`; device {final['device']}; {final['steps_done']} of {final['steps']} steps"
             + (" (stopped by the time budget)" if final["stopped_by_time_budget"] else "")
             + f"; {final['wall_s']:.0f} s wall time; precision {spec.precision}; estimator {final['estimator']}.")
    L.append(f"Curved surfaces bent from a {spec.sheet.length_mm:g} mm foam sheet rising {spec.sheet.rise_mm:g} mm"
             + (" (the calibrated default)." if spec.sheet.is_default else " (set by the spec's `sheet:`)."))
    L.append(f"Free coordinates ({len(final['coordinates'])}): " + ", ".join(f"`{n}`" for n in final["coordinates"]))
    L.append("")
    L.append("## Estimator check")
    L.append("")
    L += _check_md(chk)
    L.append("")
    L.append("## Objective")
    L.append("")
    tv = hist["train_value"]
    hv = hist["heldout_value"]
    if final["steps_done"] == 0:
        start = (f"the schedule that the spec's `schedule:` builds from `base_gains` (`{spec.base_gains}`)"
                 if spec.schedule is not None else f"the spec's `base_gains` (`{spec.base_gains}`)")
        L.append(f"No training steps: the tuned side below is the start, {start}, evaluated as it is.")
    else:
        L.append("![objective curves](curves.png)")
    L.append("")
    if tv:
        L.append(f"Train objective {tv[0]:.3f} -> {tv[-1]:.3f} (estimator's value at each step's gains); held-out "
                 f"{hv[0]:.3f} -> {hv[-1]:.3f}.")
        L.append("")
    L.append("## Held-out: paper gains vs tuned (same trials and seeds)")
    L.append("")
    L.append("| surface | object | n | paper y_targ mm (mean ± sd [95 % CI]) | tuned y_targ mm | paper success | "
             "tuned success | success diff [95 % CI] | paper moves | tuned moves | loss diff tuned - paper "
             "[95 % t] [95 % bootstrap] |")
    L.append("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for r in final["table"]:
        p, t = r["paper"], r["tuned"]
        mv = lambda s: "n/a" if s["moves_mean"] is None else f"{s['moves_mean']:.0f}"  # noqa: E731
        L.append(f"| {r['surface']} | {r['object']} | {p['n']} | {_fmt_y(p)} | {_fmt_y(t)} | "
                 f"{p['success_rate'] * 100:.0f} % | {t['success_rate'] * 100:.0f} % | "
                 f"{r['success_diff'] * 100:+.0f} % {_fmt_ci(r['success_diff_ci95_bootstrap'], 100, 0)} | "
                 f"{mv(p)} | {mv(t)} | {r['loss_diff_mean']:+.3f} {_fmt_ci(r['loss_diff_ci95_t'])} "
                 f"{_fmt_ci(r['loss_diff_ci95_bootstrap'])} |")
    L.append("")
    L += _criteria(final["table"])
    L.append("")
    L.append("## Tuned values")
    L.append("")
    for s, vals in final["values"].items():
        L.append(f"- **{s}**: " + ", ".join(f"`{k}` = {v:.4g}" for k, v in vals.items()))
    L.append("")
    L.append("Files: " + ", ".join(f"`{f}`" for f in final["gains_files"])
             + " (gains or schedules alike: `mjx-push reproduce --gains`, a scenario's `gains: path`, "
               "`mjx-push deploy --gains`; `schedule.load_controller`).")
    L.append("")
    path = out / "report.md"
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text("\n".join(L))
    os.replace(tmp, path)


def _criteria(table) -> list[str]:
    """The issue's done-when tests, evaluated on the held-out table."""
    L = ["Done-when checks (held-out):", ""]
    allrow = [r for r in table if r["surface"] == "all" and r["object"] == "all"][0]
    ci = allrow["loss_diff_ci95_t"]
    ok = ci is not None and ci[1] < 0
    L.append(f"- tuned beats paper on the objective, 95 % CI excluding zero: {'yes' if ok else 'no'} "
             f"(difference {allrow['loss_diff_mean']:+.3f}, t-interval {_fmt_ci(ci)})")
    for s in ("convex", "concave"):
        rows = [r for r in table if r["surface"] == s and r["object"] == "all"] or \
               [r for r in table if r["surface"] == s]
        if rows:
            y = rows[0]["tuned"]["y_targ_mean_mm"]
            L.append(f"- mean y_targ <= 3 mm on {s}: {'yes' if (y is not None and y <= 3.0) else 'no'} "
                     f"({'n/a' if y is None else f'{y:.2f} mm'})")
    rows = [r for r in table if r["surface"] == "planar" and r["object"] == "all"] or \
           [r for r in table if r["surface"] == "planar"]
    if rows:
        r = rows[0]
        ci = r["loss_diff_ci95_t"]
        no_worse = ci is None or ci[0] <= 0
        L.append(f"- no worse on planar (loss difference CI not above zero): {'yes' if no_worse else 'no'} "
                 f"({r['loss_diff_mean']:+.3f} {_fmt_ci(ci)})")
    return L
