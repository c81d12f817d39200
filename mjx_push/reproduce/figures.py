"""The figures of ``mjx-push reproduce``, after the paper's Figures 9c/9d, 10 and 11, and the robustness map.

Each function takes finished trials (:class:`mjx_push.reproduce.units.Unit`) and writes
one PNG (matplotlib, Agg backend). Paths are drawn in the work frame's surface
plane, as in :mod:`mjx_push.plots`: work y to the right, work z up the page.
"""

from __future__ import annotations

import textwrap

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

from mjx_push import experiments, paper, plots, trial  # noqa: E402
from mjx_push.reproduce.stats import summarize  # noqa: E402
from mjx_push.reproduce.tables import fmt_mm  # noqa: E402
from mjx_push.reproduce.units import Unit  # noqa: E402
from mjx_push.scenes import catalog
from mjx_push.scenes import surfaces as scene_surfaces  # noqa: E402

TARGET_YZ = (experiments.TARGET_W[1], experiments.TARGET_W[2])
START_COLOURS = {"start1": "tab:blue", "start2": "tab:orange", "start3": "tab:green"}
#: Colours of the failed outcomes on the robustness map (reached points carry their y_targ colour).
FAIL_COLOURS = {
    trial.MAX_MOVES: "0.55",
    trial.LOST_CONTACT: "tab:orange",
    trial.LEFT_SURFACE: "tab:red",
    trial.DIVERGED: "black",
    trial.RUNNING: "white",
}
DPI = 110
#: Object outlines every this many moves on Figure 10's example trials (every 5 crowds a 300-move path).
OUTLINE_EVERY_FIG10 = 15


def _suptitle(fig, text: str, fontsize=10) -> None:
    """A figure title wrapped to the figure's width."""
    width = max(30, int(fig.get_figwidth() * 72 / (0.6 * fontsize)))
    fig.suptitle("\n".join(textwrap.wrap(text, width)), fontsize=fontsize)


def _paths(unit: Unit, i: int):
    act = np.asarray(unit.records["active"][i], bool)
    n = int(act.sum())
    return np.asarray(unit.records["sensor_pos_w"][i, :n]), np.asarray(unit.records["object_pos_w"][i, :n])


def _limits(ax, points_yz, margin=40.0):
    """Equal-aspect limits around ``points_yz`` and the target, inside the foam's extent."""
    ext = scene_surfaces.surface_extent()
    p = np.concatenate([np.asarray(points_yz, np.float64).reshape(-1, 2), np.asarray([TARGET_YZ])])
    p = p[np.all(np.isfinite(p), axis=1)]
    lo = np.maximum(p.min(0) - margin, [ext.y_range_w_mm[0], ext.z_range_w_mm[0]])
    hi = np.minimum(p.max(0) + margin, [ext.y_range_w_mm[1], ext.z_range_w_mm[1]])
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])


def _stats(unit_or_trials) -> str:
    t = unit_or_trials.trials if isinstance(unit_or_trials, Unit) else unit_or_trials
    row = summarize(t)
    return f"{fmt_mm(row['y_targ_mean_mm'], row['y_targ_sd_mm'])} mm ({row['reached']}/{row['trials']})"


def _paper_text(key) -> str:
    m, s = paper.RESULTS_MM[key]
    return f"paper: {m:.2f} ± {s:.2f} mm"


def fig9(path, unit: Unit, title_suffix: str = "") -> None:
    """Figure 9c/9d: converging sensor (left) and object (right) paths of every Experiment 1 trial, by offset."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 6), dpi=DPI, sharex=True, sharey=True)
    t, n = unit.trials, len(unit)
    offsets = sorted(set(np.asarray(t["offset_mm"]).tolist()))
    cmap = plt.get_cmap("coolwarm")
    colour = {o: cmap(0.5 if len(offsets) == 1 else k / (len(offsets) - 1)) for k, o in enumerate(offsets)}
    style = {-20.0: ":", 0.0: "-", 20.0: "--"}
    pts = []
    for i in range(n):
        s, o = _paths(unit, i)
        ok = int(t["status"][i]) == trial.REACHED
        c = colour[float(t["offset_mm"][i])] if ok else "0.6"
        ls = style.get(float(t["angle_deg"][i]), "-")
        axes[0].plot(s[:, 1], s[:, 2], ls, color=c, lw=0.9 if ok else 0.6, alpha=0.85)
        axes[1].plot(o[:, 1], o[:, 2], ls, color=c, lw=0.9 if ok else 0.6, alpha=0.85)
        pts += [s[:, 1:3], o[:, 1:3]]
    for ax, what in zip(axes, ("(c) sensor paths", "(d) object paths"), strict=True):
        plots.finish_axes(ax, TARGET_YZ, title=what)
    _limits(axes[0], np.concatenate(pts) if pts else np.zeros((0, 2)))
    handles = [plt.Line2D([], [], color=colour[o], label=f"offset {o:+.0f} mm") for o in offsets]
    handles += [
        plt.Line2D([], [], color="k", ls=style.get(a, "-"), label=f"angle {a:+.0f} deg")
        for a in sorted(set(np.asarray(t["angle_deg"]).tolist()))
    ]
    handles.append(plt.Line2D([], [], color="0.6", label="not reached"))
    axes[1].legend(handles=handles, fontsize=7, loc="lower right")
    _suptitle(fig, f"Experiment 1{title_suffix}: y_targ {_stats(unit)}; {_paper_text('exp1')} (210 trials)")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _example(unit: Unit, idx: np.ndarray) -> int:
    """The first reached trial among ``idx`` (else the first)."""
    st = np.asarray(unit.trials["status"])[idx]
    ok = np.nonzero(st == trial.REACHED)[0]
    return int(idx[ok[0]] if len(ok) else idx[0])


def fig10(path, units: list[Unit], title_suffix: str = "") -> None:
    """Figure 10: one panel per surface (rows) and object (columns): every start's paths, one example with outlines."""
    objs = [u.meta["object"] for u in units]
    present = {s for u in units for s in np.asarray(u.trials["surface"]).tolist()}
    surfaces = [s for s in experiments.SURFACES if s in present]
    size = (max(7.0, 3.2 * len(objs) + 0.6), 3.6 * len(surfaces) + 1.0)
    fig, axes = plt.subplots(len(surfaces), len(objs), figsize=size, dpi=DPI, squeeze=False, sharex=True, sharey=True)
    pts = []
    for c, u in enumerate(units):
        spec = catalog.BUILTIN_OBJECTS[u.meta["object"]]
        surf = np.asarray(u.trials["surface"])
        start = np.asarray(u.trials["start"])
        for r, s in enumerate(surfaces):
            ax = axes[r, c]
            lines = []
            for st, col in START_COLOURS.items():
                idx = np.nonzero((surf == s) & (start == st))[0]
                if not len(idx):
                    continue
                for i in idx:
                    sp, op = _paths(u, i)
                    ax.plot(sp[:, 1], sp[:, 2], "-", color=col, lw=0.5, alpha=0.35)
                    pts.append(sp[:, 1:3])
                k = _example(u, idx)
                plots.draw_trial(ax, u.records, k, spec, TARGET_YZ, every=OUTLINE_EVERY_FIG10, colour=col)
                sub = {key: np.asarray(v)[idx] for key, v in u.trials.items()}
                lines.append(f"{st}: {_stats(sub)}")
            m, sd = paper.RESULTS_MM[f"exp2_{s}"]
            plots.finish_axes(ax, TARGET_YZ, title=f"{u.meta['object']} / {s}")
            ax.text(
                0.02,
                0.98,
                "\n".join(lines),
                transform=ax.transAxes,
                va="top",
                fontsize=6,
                bbox=dict(facecolor="white", alpha=0.7, lw=0),
            )
            if c == 0:
                ax.set_ylabel(f"{s} (paper {m:.2f} ± {sd:.2f} mm)\nwork z (mm)", fontsize=8)
    _limits(axes[0, 0], np.concatenate(pts) if pts else np.zeros((0, 2)))
    handles = [plt.Line2D([], [], color=col, label=st) for st, col in START_COLOURS.items()]
    axes[0, -1].legend(handles=handles, loc="lower right", fontsize=7)
    _suptitle(
        fig,
        f"Experiment 2{title_suffix}: sensor (solid) and object (dashed) paths of every trial; outlines "
        f"every {OUTLINE_EVERY_FIG10} moves for one example per start (the first reached); "
        "y_targ mean ± sd (reached/trials) per start",
    )
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def fig11(path, units: list[Unit], per_object: int = 5, title_suffix: str = "") -> None:
    """Figure 11: per irregular object (rows), up to ``per_object`` trials with outlines and the orientation notch."""
    cols = max(1, min(per_object, max(len(u) for u in units)))
    fig, axes = plt.subplots(
        len(units),
        cols,
        figsize=(max(7.0, 2.8 * cols + 0.6), 2.9 * len(units) + 1.2),
        dpi=DPI,
        squeeze=False,
        sharex=True,
        sharey=True,
    )
    pts = []
    for r, u in enumerate(units):
        spec = catalog.BUILTIN_OBJECTS[u.meta["object"]]
        for c in range(cols):
            ax = axes[r, c]
            if c >= len(u):
                ax.axis("off")
                continue
            st = int(u.trials["status"][c])
            plots.draw_trial(ax, u.records, c, spec, TARGET_YZ, every=5, colour=plots.STATUS_COLOURS.get(st, "grey"))
            sp, op = _paths(u, c)
            pts += [sp[:, 1:3], op[:, 1:3]]
            title = f"yaw {float(u.trials['yaw_deg'][c]):+.0f} deg: {trial.STATUS_NAMES[st]}"
            plots.finish_axes(ax, TARGET_YZ, title=title)
            ax.xaxis.label.set_size(7)
            ax.yaxis.label.set_size(7)
        axes[r, 0].set_ylabel(f"{u.meta['object']}\n{_stats(u)}\nwork z (mm)", fontsize=7)
    _limits(axes[0, 0], np.concatenate(pts) if pts else np.zeros((0, 2)))
    _suptitle(
        fig,
        f"Experiment 3{title_suffix}: irregular objects from start 2, random orientations; outlines and "
        f"notch every 5 moves; {_paper_text('exp3')} over all objects",
    )
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def map_grid(unit: Unit):
    """``(offsets, angles, y_targ (n_angles, n_offsets) nan where not reached, status (same shape))``."""
    t = unit.trials
    off = np.asarray(t["offset_mm"], np.float64)
    ang = np.asarray(t["angle_deg"], np.float64)
    offsets, angles = np.unique(off), np.unique(ang)
    y = np.full((len(angles), len(offsets)), np.nan)
    st = np.full((len(angles), len(offsets)), trial.RUNNING, np.int64)
    for i in range(len(off)):
        a, o = np.searchsorted(angles, ang[i]), np.searchsorted(offsets, off[i])
        st[a, o] = int(t["status"][i])
        if st[a, o] == trial.REACHED:
            y[a, o] = float(t["y_targ_mm"][i])
    return offsets, angles, y, st


def robustness_map(path, unit: Unit, title_suffix: str = "") -> None:
    """Heat map of y_targ over contact offset x angle; failed trials as flat colours by outcome (not averaged in)."""
    offsets, angles, y, st = map_grid(unit)
    fig, ax = plt.subplots(figsize=(7.5, 5.5), dpi=DPI)

    def edges(v):
        if len(v) == 1:
            return np.array([v[0] - 0.5, v[0] + 0.5])
        mid = 0.5 * (v[1:] + v[:-1])
        return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])

    ex, ey = edges(offsets), edges(angles)
    fail = np.zeros(st.shape + (4,))
    for s, col in FAIL_COLOURS.items():
        fail[st == s] = matplotlib.colors.to_rgba(col)
    ax.pcolormesh(ex, ey, fail, shading="flat")
    fin = np.isfinite(y)
    vmax = float(np.nanmax(y)) if fin.any() else 1.0
    mesh = ax.pcolormesh(
        ex, ey, np.ma.masked_invalid(y), cmap="viridis", vmin=0.0, vmax=max(vmax, 1e-3), shading="flat"
    )
    fig.colorbar(mesh, ax=ax, label="y_targ (mm), reached trials")
    if len(offsets) * len(angles) <= 100:
        for a in range(len(angles)):
            for o in range(len(offsets)):
                txt = f"{y[a, o]:.1f}" if np.isfinite(y[a, o]) else trial.STATUS_NAMES[st[a, o]].replace("_", "\n")
                light = np.isfinite(y[a, o]) and y[a, o] < 0.6 * vmax
                ax.text(
                    offsets[o], angles[a], txt, ha="center", va="center", fontsize=6, color="white" if light else "k"
                )
    present = sorted(set(st[~fin].tolist()))
    handles = [Patch(facecolor=FAIL_COLOURS[s], edgecolor="k", label=trial.STATUS_NAMES[s]) for s in present]
    if handles:
        ax.legend(handles=handles, fontsize=7, loc="upper left", bbox_to_anchor=(0, -0.12), ncol=len(handles))
    ax.set_xlabel("contact offset (mm)")
    ax.set_ylabel("contact angle (deg)")
    surf = ",".join(sorted(set(np.asarray(unit.trials["surface"]).tolist())))
    ax.set_title(
        f"Robustness map{title_suffix}: {unit.meta['object']} on {surf}, start 1, "
        f"{len(offsets)} x {len(angles)} points\ny_targ {_stats(unit)} over reached points",
        fontsize=9,
    )
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def ready() -> None:
    """Nothing: a figure process runs it first, so that its imports (matplotlib, this module) are done before
    the report asks for a figure."""
