"""The tuning report's figures: learning curves (``curves.png``) and the held-out y_targ histogram
(``y_targ_hist.png``), each written to a temporary name and renamed."""

from __future__ import annotations

import os
from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402 - after the headless backend is chosen

from mjx_push import trial  # noqa: E402

SET_TITLES = {"heldout": "held-out", "report_heldout": "report (not selected on)"}


def _save(fig, path) -> None:
    path = Path(path)
    tmp = path.with_name(path.stem + ".tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    os.replace(tmp, path)


def trials_before(hist: dict) -> np.ndarray:
    """Training trials simulated before each step (and after the last): the x axis of the sample-efficiency view."""
    n = np.nan_to_num(np.asarray(hist.get("train_trials", []), np.float64))
    return np.concatenate([[0.0], np.cumsum(n)])


def curves_png(path, hist: dict) -> None:
    """Train and held-out loss against the step and against training trials simulated; held-out reached and
    y_targ against the step."""
    tv = np.asarray(hist["train_value"], np.float64)
    hv = np.asarray(hist["heldout_value"], np.float64)
    x_tr = trials_before(hist)
    k = np.nonzero(np.isfinite(hv))[0]
    fig, ax = plt.subplots(1, 3, figsize=(15, 3.8))
    for a, xs, label in (
        (ax[0], np.arange(len(hv)), "step (loss at the gains before the step)"),
        (ax[1], x_tr if len(x_tr) == len(hv) else np.arange(len(hv)), "training trials simulated"),
    ):
        a.plot(xs[: len(tv)], tv, "o-", label="train (estimator's value)")
        a.plot(xs[k], hv[k], "s-", label="held-out")
        a.set_xlabel(label)
        a.set_ylabel("batch-mean loss")
        a.legend()
        a.grid(alpha=0.3)
    hr = np.asarray(hist["heldout_reached"], np.float64)
    hy = np.asarray(hist["heldout_y_targ_mm"], np.float64)
    ax[2].plot(k, hr[k] * 100, "s-", color="C2", label="held-out reached (%)")
    ax[2].set_xlabel("step")
    ax[2].set_ylabel("reached (%)")
    a2 = ax[2].twinx()
    a2.plot(k, hy[k], "^-", color="C3", label="held-out mean y_targ (mm)")
    a2.set_ylabel("mean y_targ of reached (mm)")
    ax[2].legend(loc="upper left")
    a2.legend(loc="upper right")
    fig.tight_layout()
    _save(fig, path)


def _reached_y(ev: dict) -> np.ndarray:
    st = np.array([s == trial.STATUS_NAMES[trial.REACHED] for s in ev["status"]])
    return np.asarray(ev["y_targ_mm"], np.float64)[st]


def y_targ_histogram_png(path, evaluations: dict, bins: int = 30) -> None:
    """One panel per (trial set, perception): y_targ of the reached trials with Table 1's gains and the tuned
    ones, on the same trials."""
    panels = [(name, perc, ev) for name, by_p in evaluations.items() for perc, ev in by_p.items()]
    fig, axes = plt.subplots(1, len(panels), figsize=(5.5 * len(panels), 3.8), squeeze=False)
    for a, (name, perc, ev) in zip(axes[0], panels, strict=True):
        yp, yt = _reached_y(ev["paper"]), _reached_y(ev["tuned"])
        hi = max([1.0, *(float(y.max()) for y in (yp, yt) if len(y))])
        edges = np.linspace(0.0, hi, bins + 1)
        n = len(ev["paper"]["status"])
        for y, label, c in ((yp, "Table 1's gains", "C0"), (yt, "tuned gains", "C1")):
            mean = f"{y.mean():.2f} mm" if len(y) else "n/a"
            a.hist(y, edges, alpha=0.55, color=c, label=f"{label}: {len(y)}/{n} reached, mean {mean}")
        a.set_title(f"{SET_TITLES.get(name, name)}, {perc}")
        a.set_xlabel("y_targ of reached trials (mm)")
        a.set_ylabel("trials")
        a.legend(fontsize=8)
    fig.tight_layout()
    _save(fig, path)
