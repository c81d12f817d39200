"""Calibrate the bent sheet's length: the half-span at which Table 1's gains give the paper's curved results.

The paper gives the curved surfaces' 45 mm rise but not the length of the foam sheet bent over the former
(``scenes.surfaces.DEFAULT_HALF_SPAN_MM``). The real robot's Experiment 2 with Table 1's gains is the one
measurement of the real sheet there is: this script reads ``gain_sweep.py --half-spans ...`` runs, pools each
variant's trials over the objects by surface and half-span, and finds the half-span where the reference
variant's (default ``paper``) mean y_targ meets the paper's on each curved surface (linear interpolation
between the measured spans) and on both at once (least squares in units of each mean's standard error)::

    python benchmarks/gain_sweep.py --out DIR --experiment exp2 --surfaces convex concave --trials 10 \\
        --together --half-spans 340 370 400 --variant paper: ...
    python benchmarks/sheet_calibration.py DIR/gain_sweep.json --out DIR/calibration

Writes ``calibration.json`` and ``sheet_calibration.png`` (mean ± se against the half-span, one panel a
surface, every variant, the paper's mean ± se as a band).
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import sys
from pathlib import Path

import gain_sweep
import matplotlib
import matplotlib.pyplot as plt
import numpy as np

from mjx_push import paper as paper_mod

matplotlib.use("Agg")  # PNG files only, whatever the display

CURVED = ("convex", "concave")


def table(rows: list[dict]) -> dict:
    """``{variant: {surface: {half_span: pooled}}}`` over the curved rows, each variant's objects pooled exactly
    (``gain_sweep.variant_table``) with the standard error of the pooled mean."""
    groups: dict = {}
    for r in rows:
        if r["surface"] in CURVED and r.get("half_span_mm") is not None:
            v = r["variant"].split("@")[0]
            groups.setdefault((v, r["surface"], float(r["half_span_mm"])), []).append({**r, "variant": v})
    out: dict = {}
    for (v, s, L), rs in sorted(groups.items(), key=lambda kv: kv[0][2]):  # spans ascending, rows' order else
        t = gain_sweep.variant_table(rs)[s][v]
        n, sd = t["reached"], t["y_targ_sd_mm"]
        out.setdefault(v, {}).setdefault(s, {})[L] = {
            "reached": n,
            "trials": t["trials"],
            "mean_mm": t["y_targ_mean_mm"],
            "sd_mm": sd,
            "se_mm": sd / math.sqrt(n) if n else None,
        }
    return out


def crossing(spans, means, target: float) -> float | None:
    """The half-span where the piecewise-linear curve through (spans, means) first meets ``target``."""
    for (a, ma), (b, mb) in itertools.pairwise(zip(spans, means, strict=True)):
        if (ma - target) * (mb - target) <= 0 and ma != mb:
            return float(a + (target - ma) * (b - a) / (mb - ma))
    return None


def joint_fit(curves: dict, paper: dict) -> dict:
    """The half-span minimising sum over surfaces of ((mean(L) - paper) / se(L))^2, on a 1 mm grid between the
    measured spans (mean and se interpolated linearly), with the z-score of each surface there."""
    spans = sorted(set.intersection(*(set(c) for c in curves.values())))
    if len(spans) < 2:
        return {}
    grid = np.arange(spans[0], spans[-1] + 0.5, 1.0)
    cost = np.zeros_like(grid)
    z = {}
    for s, c in curves.items():
        m = np.interp(grid, spans, [c[L]["mean_mm"] for L in spans])
        se = np.interp(grid, spans, [c[L]["se_mm"] for L in spans])
        z[s] = (m - paper[s][0]) / np.hypot(se, paper[s][2])
        cost += z[s] ** 2
    i = int(np.argmin(cost))
    return {
        "half_span_mm": float(grid[i]),
        "chi2": float(cost[i]),
        "z": {s: float(v[i]) for s, v in z.items()},
        "spans": spans,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("sweeps", nargs="+", help="gain_sweep.json files of --half-spans runs (the same trials)")
    ap.add_argument("--out", required=True)
    ap.add_argument("--reference", default="paper", help="the variant that stands for the real robot's gains")
    args = ap.parse_args(argv)
    rows = []
    for p in args.sweeps:
        try:
            rows += json.loads(Path(p).read_text())["rows"]
        except (OSError, KeyError, json.JSONDecodeError) as e:
            raise SystemExit(f"{p}: not a readable gain_sweep.json ({e})") from None
    tab = table(rows)
    if args.reference not in tab:
        raise SystemExit(
            f"--reference: no curved rows with a half_span_mm for variant {args.reference!r}; "
            f"variants there: {sorted(tab)}"
        )
    # the paper's mean, sd and the se of its 150-trial mean, per surface
    paper = {
        s: (*paper_mod.RESULTS_MM[f"exp2_{s}"], paper_mod.RESULTS_MM[f"exp2_{s}"][1] / math.sqrt(150)) for s in CURVED
    }
    ref = tab[args.reference]
    by_span = {v: {s: {str(L): p for L, p in c.items()} for s, c in surf.items()} for v, surf in tab.items()}
    out = {"reference": args.reference, "paper": paper, "table": by_span, "crossing_half_span_mm": {}}
    for s, c in ref.items():
        spans = list(c)
        out["crossing_half_span_mm"][s] = crossing(spans, [c[L]["mean_mm"] for L in spans], paper[s][0])
    out["joint"] = joint_fit({s: c for s, c in ref.items() if all(p["mean_mm"] is not None for p in c.values())}, paper)
    for v, surf in tab.items():
        for s, c in surf.items():
            print(
                f"{v:10s} {s:8s} "
                + "  ".join(
                    f"{L:g}: "
                    + ("n/a" if p["mean_mm"] is None else f"{p['mean_mm']:.2f} ± {p['se_mm']:.2f}")
                    + f" ({p['reached']}/{p['trials']})"
                    for L, p in c.items()
                )
            )
    for s in CURVED:
        x = out["crossing_half_span_mm"].get(s)
        print(
            f"paper {s}: {paper[s][0]:.2f} ± {paper[s][2]:.2f} (se); {args.reference} meets it at half-span "
            + ("none of the measured spans" if x is None else f"{x:.0f} mm")
        )
    if out["joint"]:
        j = out["joint"]
        print(
            f"joint fit: half-span {j['half_span_mm']:.0f} mm (sheet {2 * j['half_span_mm']:.0f} mm), chi2 "
            f"{j['chi2']:.2f}, z " + ", ".join(f"{s} {v:+.2f}" for s, v in j["z"].items())
        )
    d = Path(args.out)
    d.mkdir(parents=True, exist_ok=True)
    (d / "calibration.json").write_text(json.dumps(out, indent=1))
    _plot(tab, paper, out, d / "sheet_calibration.png")
    print(f"wrote {d / 'calibration.json'}, {d / 'sheet_calibration.png'}")
    return 0


def _plot(tab: dict, paper: dict, out: dict, path: Path) -> None:
    fig, axes = plt.subplots(1, len(CURVED), figsize=(5 * len(CURVED), 3.8), sharey=True)
    for ax, s in zip(axes, CURVED, strict=True):
        for v, surf in tab.items():
            c = surf.get(s, {})
            pts = [(L, p["mean_mm"], p["se_mm"]) for L, p in c.items() if p["mean_mm"] is not None]
            if pts:
                L, m, e = map(np.array, zip(*pts, strict=True))
                ax.errorbar(2 * L, m, yerr=e, marker="o", capsize=3, label=v)
        ax.axhspan(paper[s][0] - paper[s][2], paper[s][0] + paper[s][2], color="0.8", label="paper ± se")
        ax.axhline(3.0, color="k", ls=":", lw=1, label="target: 3 mm")
        j = out.get("joint", {}).get("half_span_mm")
        if j is not None:
            ax.axvline(2 * j, color="C3", ls="--", lw=1, label=f"joint fit {2 * j:.0f} mm")
        ax.set_title(s)
        ax.set_xlabel("sheet length (2 x half_span_mm), mm")
    axes[0].set_ylabel("mean y_targ over reached trials, mm")
    axes[-1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
