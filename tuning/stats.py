"""Statistics of the held-out comparison: Table 1's gains against the tuned ones on the same trials.

Every held-out trial runs twice, with ``Gains.paper()`` and with the tuned gains, on the same placements, physics
draws and perception noise, so differences are paired: per group (surface x object, surface, all) the table
gives, for each gains, mean +- sd y_targ over reached trials with a 95 % t-interval of the mean, the success
rate and the mean moves of reached trials, and for the pair the mean per-trial loss difference (tuned - paper)
with a 95 % t-interval and a 95 % paired-bootstrap interval, and the success-rate difference with a
paired-bootstrap interval. Generated objects are grouped as one object, ``generated``.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import stats as scipy_stats

from mjx_push import trial

N_BOOT = 4000


def t_interval(x) -> tuple[float, float] | None:
    """95 % Student-t interval of the mean of ``x`` (None for fewer than two values)."""
    x = np.asarray(x, np.float64)
    if len(x) < 2:
        return None
    m, s = x.mean(), x.std(ddof=1)
    h = float(scipy_stats.t.ppf(0.975, len(x) - 1)) * s / math.sqrt(len(x))
    return float(m - h), float(m + h)


def bootstrap_interval(x, rng, n_boot=N_BOOT) -> tuple[float, float] | None:
    """95 % percentile interval of the mean of ``x`` (paired differences: resample trials)."""
    x = np.asarray(x, np.float64)
    if len(x) < 2:
        return None
    idx = rng.integers(0, len(x), (n_boot, len(x)))
    means = x[idx].mean(1)
    return float(np.percentile(means, 2.5)), float(np.percentile(means, 97.5))


def heldout_stats(ev) -> tuple[float, float, float]:
    """Mean loss, share reached and mean y_targ of the reached trials of an evaluation."""
    reached = ev.metrics["status"] == trial.REACHED
    y = ev.metrics["y_targ_mm"][reached]
    return float(np.mean(ev.loss)), float(np.mean(reached)), float(np.mean(y)) if len(y) else float("nan")


def side(ev, idx) -> dict:
    """One gains' figures over the trials ``idx``."""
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


def _groups(cells: list[dict]) -> list[tuple[dict, np.ndarray]]:
    surf = np.array([c["surface"] for c in cells])
    obj = np.array([c.get("object_group", c["object"]) for c in cells])
    out = []
    for s in dict.fromkeys(surf):
        for o in dict.fromkeys(obj):
            idx = np.nonzero((surf == s) & (obj == o))[0]
            if len(idx):
                out.append(({"surface": s, "object": o}, idx))
        if len(set(obj)) > 1:
            out.append(({"surface": s, "object": "all"}, np.nonzero(surf == s)[0]))
    out.append(({"surface": "all", "object": "all"}, np.arange(len(cells))))
    return out


def heldout_table(cells: list[dict], ev_paper, ev_tuned, seed: int = 0) -> list[dict]:
    """Rows per (surface, object), per surface and overall; see the module docstring.

    Each row's bootstrap draws come from a generator seeded by ``seed`` and the row's trial indices, so rows over
    the same trials (one surface's "all" and the overall row) get the same intervals.
    """
    rows = []
    for key, idx in _groups(cells):
        dl = np.asarray(ev_tuned.loss)[idx] - np.asarray(ev_paper.loss)[idx]
        ds = (np.asarray(ev_tuned.metrics["status"])[idx] == trial.REACHED).astype(float) - (
            np.asarray(ev_paper.metrics["status"])[idx] == trial.REACHED
        ).astype(float)
        rng = np.random.default_rng([seed, 17, *idx.tolist()])
        rows.append(
            {
                **key,
                "paper": side(ev_paper, idx),
                "tuned": side(ev_tuned, idx),
                "loss_diff_mean": float(dl.mean()),
                "loss_diff_ci95_t": t_interval(dl),
                "loss_diff_ci95_bootstrap": bootstrap_interval(dl, rng),
                "success_diff": float(ds.mean()),
                "success_diff_ci95_bootstrap": bootstrap_interval(ds, rng),
            }
        )
    return rows


def overall(table: list[dict]) -> dict:
    """The table's row over every trial."""
    return [r for r in table if r["surface"] == "all" and r["object"] == "all"][0]
