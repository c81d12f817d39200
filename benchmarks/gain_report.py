"""The gain sweep's report: tables pooled over objects, heat maps and lines of a grid, the merge of several runs'
gain_sweep.json files and the best variant's gains file (``gain_sweep.py`` runs the sweep; see its docstring)."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib
import matplotlib.pyplot as plt
import numpy as np

from mjx_push import control, results, schedule

matplotlib.use("Agg")  # PNG files only, whatever the display


def plots(rows: list[dict], grid: dict[str, list[str]], out: Path) -> None:
    """Heat maps for a two-key grid, lines for a one-key grid (with the all-object means printed)."""
    if len(grid) == 1:
        ((key, values),) = grid.items()
        for surface in dict.fromkeys(r["surface"] for r in rows):
            mean = grid_table_1d([r for r in rows if r["surface"] == surface], key, values)
            print(
                f"mean y_targ (mm), {surface}, all objects: "
                + ", ".join(f"{key}={v} {m:.2f}" for v, m in zip(values, mean, strict=True))
            )
        paths = plot_line(rows, grid, out)
    elif len(grid) == 2:
        paths = plot_grid(rows, grid, out)
    else:
        paths = []
    if not grid and len({r["variant"] for r in rows}) > 1:
        for surface, table in variant_table(rows).items():
            print(
                f"pooled over objects, {surface}: "
                + ", ".join(
                    f"{v} {t['reached']}/{t['trials']} {t['y_targ_mean_mm']:.2f} +- {t['y_targ_sd_mm']:.2f} mm"
                    if t["reached"]
                    else f"{v} 0/{t['trials']}"
                    for v, t in table.items()
                )
            )
        paths.append(plot_variants(rows, out))
    for path in paths:
        print(f"wrote {path}")


def print_row(row: dict, wall: float) -> None:
    """Print one sweep row: reached count, mean +- sd y_targ, zig-zag fraction, other statuses, wall time (and
    the per-start split where there are several starts)."""
    name, obj, surface = row["variant"], row["object"], row["surface"]
    mean, sd = row["y_targ_mean_mm"], row["y_targ_sd_mm"]
    acc = f"{mean:6.2f} +- {sd:5.2f}" if mean is not None else "   n/a        "
    bad = {k: v for k, v in row["status_counts"].items() if v and k != "reached"}
    print(
        f"{name:12s} {obj:15s} {surface:8s} reached {row['reached']:3d}/{row['trials']:<3d} "
        f"y_targ {acc} mm  zig-zag {row['zigzag_frac'] * 100:4.1f} %  {bad}  ({wall:.0f} s)",
        flush=True,
    )
    if len(row["by_start"]) > 1:
        print(
            "    by start: "
            + ", ".join(
                f"{k} {v['reached']}/{v['trials']} "
                + ("n/a" if v["y_targ_mean_mm"] is None else f"{v['y_targ_mean_mm']:.2f} mm")
                for k, v in row["by_start"].items()
            ),
            flush=True,
        )


def merge(paths: list[str], out: Path, best: str | None = None) -> int:
    """Join the rows of several gain_sweep.json files of one grid into ``out``, with its heat maps (and, with
    ``best``, that surface's best variant as ``out/best_<surface>.json``: :func:`write_best`)."""
    runs = [json.loads(Path(p).read_text()) for p in paths]
    grids = {json.dumps(r.get("grid", {})) for r in runs}
    if len(grids) > 1:
        raise SystemExit(f"--merge: the files have different grids: {sorted(grids)}")
    keep = ("experiment", "trials_per_cell", "max_moves", "seed")
    for k in keep:
        if len({json.dumps(r.get(k)) for r in runs}) > 1:
            raise SystemExit(f"--merge: the files differ in {k!r}: {[r.get(k) for r in runs]}")
    rows = [row for r in runs for row in r["rows"]]
    out.mkdir(parents=True, exist_ok=True)
    grid = runs[0].get("grid", {})
    results.write_json(
        out / "gain_sweep.json",
        {
            **{k: runs[0].get(k) for k in keep},
            "device": runs[0].get("device"),
            "merged_from": list(paths),
            "grid": grid,
            "rows": rows,
        },
    )
    if len(grid) == 2:
        for surface in dict.fromkeys(r["surface"] for r in rows):
            print(
                f"mean y_targ (mm), {surface}, rows {list(grid)[0]}, columns {list(grid)[1]} {list(grid.values())[1]}"
            )
            for v, line in zip(list(grid.values())[0], grid_table(rows, grid, surface), strict=True):
                print(f"  {v:>6s} " + " ".join(f"{x:6.2f}" for x in line))
    plots(rows, grid, out)
    if best:
        write_best(rows, best, out / f"best_{best}.json")
    return 0


def write_best(rows: list[dict], surface: str, path: Path) -> str:
    """Write the gains of ``surface``'s best variant (lowest pooled mean y_targ among the variants that reached
    every trial) to ``path`` as a gains (or schedule) file; returns its name."""
    table = variant_table([r for r in rows if r["surface"] == surface]).get(surface)
    if not table:
        raise SystemExit(f"--best: no rows on the {surface} surface")
    full = {v: t for v, t in table.items() if t["reached"] == t["trials"] and t["y_targ_mean_mm"] is not None}
    if not full:
        raise SystemExit(f"--best: no variant reached every {surface} trial")
    name = min(full, key=lambda v: full[v]["y_targ_mean_mm"])
    gains = next(r["gains"] for r in rows if r["variant"] == name)
    if "near" in gains:  # a schedule's to_dict
        results.write_json(path, schedule.ScheduledGains.from_dict(gains).to_dict())
    else:
        control.save_gains(control.Gains.from_dict(gains), path)
    t = full[name]
    print(
        f"best on {surface}: {name}, {t['y_targ_mean_mm']:.2f} ± {t['y_targ_sd_mm']:.2f} mm over {t['trials']} "
        f"trials -> {path}",
        flush=True,
    )
    return name


def grid_name(keys, values) -> str:
    """A grid cell's variant name (and its ``--variant`` body): ``field=v,field=v``."""
    return ",".join(f"{k}={v}" for k, v in zip(keys, values, strict=True))


def grid_table(rows: list[dict], grid: dict[str, list[str]], surface: str) -> np.ndarray:
    """Mean y_targ (mm, reached trials of every object) per grid cell, ``[len(values 0), len(values 1)]``."""
    (k0, v0), (k1, v1) = grid.items()
    table = np.full((len(v0), len(v1)), np.nan)
    for i, a in enumerate(v0):
        for j, c in enumerate(v1):
            name = grid_name((k0, k1), (a, c))
            sel = [r for r in rows if r["variant"] == name and r["surface"] == surface and r["reached"]]
            if sel:
                table[i, j] = sum(r["y_targ_mean_mm"] * r["reached"] for r in sel) / sum(r["reached"] for r in sel)
    return table


def plot_grid(rows: list[dict], grid: dict[str, list[str]], out: Path) -> list[Path]:
    """One heat map a surface of :func:`grid_table`, each cell labelled with its value."""
    (k0, v0), (k1, v1) = grid.items()
    paths = []
    for surface in dict.fromkeys(r["surface"] for r in rows):
        table = grid_table(rows, grid, surface)
        fig, ax = plt.subplots(figsize=(1.2 * len(v1) + 2, 0.9 * len(v0) + 1.5))
        im = ax.imshow(table, cmap="viridis_r", origin="lower")
        for (i, j), v in np.ndenumerate(table):
            ax.text(j, i, "n/a" if np.isnan(v) else f"{v:.2f}", ha="center", va="center", color="w", fontsize=9)
        ax.set_xticks(range(len(v1)), v1)
        ax.set_yticks(range(len(v0)), v0)
        ax.set_xlabel(k1)
        ax.set_ylabel(k0)
        ax.set_title(f"mean y_targ (mm), {surface}, all objects")
        fig.colorbar(im, ax=ax, label="mm")
        paths.append(save(fig, out / f"gain_grid_{surface}.png"))
    return paths


def save(fig, path: Path) -> Path:
    """Lay out, write (80 dpi) and close ``fig``."""
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


def plot_line(rows: list[dict], grid: dict[str, list[str]], out: Path) -> list[Path]:
    """For a one-key grid: mean y_targ (reached trials) against the key's value, a line an object and
    the all-object mean (weighted by reached trials), one plot a surface."""
    ((key, values),) = grid.items()
    x = [float(v) for v in values]
    paths = []
    for surface in dict.fromkeys(r["surface"] for r in rows):
        fig, ax = plt.subplots(figsize=(6, 4))
        sel = [r for r in rows if r["surface"] == surface]
        for obj in dict.fromkeys(r["object"] for r in sel):
            ys = []
            for v in values:
                r = [r for r in sel if r["object"] == obj and r["variant"] == grid_name((key,), (v,))]
                ys.append(r[0]["y_targ_mean_mm"] if r and r[0]["y_targ_mean_mm"] is not None else np.nan)
            ax.plot(x, ys, "o-", alpha=0.7, label=obj)
        mean = grid_table_1d(sel, key, values)
        ax.plot(x, mean, "ks-", lw=2.5, label="all objects")
        ax.set_xlabel(key)
        ax.set_ylabel("mean y_targ, reached trials (mm)")
        ax.set_title(f"{surface}")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        paths.append(save(fig, out / f"gain_line_{surface}.png"))
    return paths


def variant_table(rows: list[dict]) -> dict[str, dict[str, dict]]:
    """surface -> variant -> pooled over objects: trials, reached, mean and sd of y_targ over reached trials (mm).

    Rows hold each object's reached-trial mean and sample sd (``results.summarize``, ddof 1); they are pooled
    exactly, so the sd is the sample sd over every reached trial of the surface, not the spread of the
    per-object means.
    """
    out: dict[str, dict[str, dict]] = {}
    for surface in dict.fromkeys(r["surface"] for r in rows):
        out[surface] = {}
        for v in dict.fromkeys(r["variant"] for r in rows):
            sel = [r for r in rows if r["surface"] == surface and r["variant"] == v]
            n = sum(r["reached"] for r in sel)
            hit = [r for r in sel if r["reached"]]
            m = sum(r["y_targ_mean_mm"] * r["reached"] for r in hit) / n if n else None
            # sum of squares about the pooled mean: within-row (n_i - 1) sd_i^2 plus between-row n_i (m_i - m)^2
            ss = (
                sum(
                    (r["reached"] - 1) * r["y_targ_sd_mm"] ** 2 + r["reached"] * (r["y_targ_mean_mm"] - m) ** 2
                    for r in hit
                )
                if n
                else None
            )
            out[surface][v] = {
                "trials": sum(r["trials"] for r in sel),
                "reached": n,
                "y_targ_mean_mm": m,
                "y_targ_sd_mm": None if not n else (ss / (n - 1)) ** 0.5 if n > 1 else 0.0,
            }
    return out


def plot_variants(rows: list[dict], out: Path) -> Path:
    """Named variants (no grid): DIR/gain_variants.png, the pooled mean y_targ +- sd a variant, a panel a surface."""
    table = variant_table(rows)
    fig, axes = plt.subplots(1, len(table), figsize=(4.5 * len(table), 4.5), squeeze=False)
    for ax, (surface, t) in zip(axes[0], table.items(), strict=True):
        names = list(t)
        mean = [np.nan if t[v]["y_targ_mean_mm"] is None else t[v]["y_targ_mean_mm"] for v in names]
        sd = [0.0 if t[v]["y_targ_sd_mm"] is None else t[v]["y_targ_sd_mm"] for v in names]
        y = np.arange(len(names))
        ax.barh(y, mean, xerr=sd, color="tab:blue", alpha=0.75, capsize=3)
        ax.set_yticks(y, [f"{v} ({t[v]['reached']}/{t[v]['trials']})" for v in names], fontsize=8)
        ax.invert_yaxis()
        ax.set_xlabel("mean y_targ +- sd, reached trials (mm)")
        ax.set_title(surface)
        ax.grid(axis="x", alpha=0.3)
    return save(fig, out / "gain_variants.png")


def grid_table_1d(rows: list[dict], key: str, values: list[str]) -> np.ndarray:
    """Mean y_targ (mm, reached trials of every object in ``rows``) per value of a one-key grid."""
    out = np.full(len(values), np.nan)
    for i, v in enumerate(values):
        sel = [r for r in rows if r["variant"] == grid_name((key,), (v,)) and r["reached"]]
        if sel:
            out[i] = sum(r["y_targ_mean_mm"] * r["reached"] for r in sel) / sum(r["reached"] for r in sel)
    return out
