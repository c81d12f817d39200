"""Figures like the paper's: sensor and object paths seen from above, object outlines, the target circle.

Axes are the work frame's surface plane: work y to the right, work z up the
page (the start at the bottom, the target at (200, 400) top right).
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from mjx_push.scenes import footprint
from mjx_push.scenes import polygons as scene_polygons  # noqa: E402

STATUS_COLOURS = {1: "tab:blue", 2: "tab:orange", 3: "tab:red", 4: "tab:purple", 5: "black"}


def _outline_at(outline, pos_yz, heading_deg):
    h = np.deg2rad(heading_deg)
    R = np.array([[np.cos(h), -np.sin(h)], [np.sin(h), np.cos(h)]])
    return outline @ R.T + pos_yz


def draw_trial(ax, rec: dict, i: int, obj, target_yz, every: int = 5, colour="tab:blue", outlines=True, label=None):
    """One trial's sensor path (solid), object path (dashed) and object outlines every ``every`` moves."""
    act = np.asarray(rec["active"][i], bool)
    n = int(act.sum())
    s = np.asarray(rec["sensor_pos_w"][i, :n])
    o = np.asarray(rec["object_pos_w"][i, :n])
    ax.plot(s[:, 1], s[:, 2], "-", color=colour, lw=1.2, label=label)
    ax.plot(o[:, 1], o[:, 2], "--", color=colour, lw=0.8, alpha=0.8)
    if outlines:
        rings = scene_polygons.top_view_outlines_mm(obj)  # the true outline: a T block as a T
        notch = footprint.object_notch_mm(obj)
        head = np.asarray(rec["object_heading_deg"][i, :n])
        for k in range(0, n, every):
            for ring in rings:
                poly = _outline_at(ring, o[k, 1:3], head[k])
                ax.fill(poly[:, 0], poly[:, 1], facecolor=colour, alpha=0.06, edgecolor=colour, lw=0.5)
            nt = _outline_at(notch, o[k, 1:3], head[k])
            ax.plot(nt[:, 0], nt[:, 1], "-", color=colour, lw=0.8)
    return n


def finish_axes(ax, target_yz, stop_radius_mm=20.0, title=None):
    ax.add_patch(plt.Circle(target_yz, stop_radius_mm, color="tab:green", alpha=0.35))
    ax.plot(*target_yz, "+", color="tab:green")
    ax.set_aspect("equal")
    ax.set_xlabel("work y (mm)")
    ax.set_ylabel("work z (mm)")
    ax.grid(alpha=0.3)
    if title:
        ax.set_title(title, fontsize=9)


def trajectory_figure(path, rec: dict, obj, target_yz, status, y_targ, title: str, max_trials: int = 30):
    """Figure 9b-like PNG: every trial's paths (up to ``max_trials``), outlines for the first."""
    fig, ax = plt.subplots(figsize=(6, 6.5), dpi=120)
    n = len(status)
    for i in range(min(n, max_trials)):
        draw_trial(ax, rec, i, obj, target_yz, colour=STATUS_COLOURS.get(int(status[i]), "grey"), outlines=(i == 0))
    ok = np.asarray(status) == 1
    sd = np.std(y_targ[ok], ddof=1) if ok.sum() > 1 else 0.0
    stats = f"y_targ {np.mean(y_targ[ok]):.2f} ± {sd:.2f} mm, {ok.sum()}/{n} reached" if ok.any() else f"0/{n} reached"
    finish_axes(ax, target_yz, title=f"{title}\n{stats}")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
