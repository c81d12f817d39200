"""The whole report: results.json, the CSVs, the figures and report.md, from finished units."""

from __future__ import annotations

import datetime
from pathlib import Path

import numpy as np

from mjx_push import experiments, results
from mjx_push.physics import Physics
from mjx_push.reproduce import figures
from mjx_push.reproduce.explain import (
    DEFINITIONS,
    explain,
    explain_curved,
    explain_facets,
    explain_irregular,
    explain_map,
    notes_section,
)
from mjx_push.reproduce.stats import (
    AGGREGATE_COLUMNS,
    CELL_COLUMNS,
    THRESHOLDS_MM,
    TRIAL_COLUMNS,
    aggregate_rows,
    cell_rows,
    concat_trials,
    subset,
    trial_rows,
)
from mjx_push.reproduce.tables import SUMMARY_BESIDE_PAPER, SUMMARY_HEADER, fmt_mm, md_table, summary_cells, write_csv

PERCEPTION_TITLES = {
    "oracle": "oracle perception (true contact pose + the paper's CNN error)",
    "cnn": "CNN perception (rendered TacTip image -> shipped pose CNN)",
}


FULL_RUN_HINT = "mjx-push reproduce --experiment all --out DIR"


def _runs_table(units) -> str:
    rows = []
    for u in units:
        m = u.meta
        w = m.get("wall_s", {})
        rows.append(
            [
                m["perception"],
                m["experiment"],
                m["object"],
                len(u),
                m.get("trials_per_cell", ""),
                m.get("max_moves", ""),
                m.get("seed", ""),
                m.get("device", ""),
                " / ".join(
                    f"{w[k]:.0f}" if isinstance(w.get(k), (int, float)) else "-" for k in ("setup", "compile", "run")
                ),
                "quick" if m.get("quick") else "full",
                schedule_text(m),
            ]
        )
    return md_table(
        [
            "perception",
            "experiment",
            "object",
            "trials",
            "per cell",
            "max moves",
            "seed",
            "device",
            "batch setup / compile / run (s)",
            "mode",
            "schedule",
        ],
        rows,
    )


#: The physics speed settings every documented figure used: a run with others says so.
DEFAULT_PHYSICS = {k: getattr(Physics(), k) for k in ("timestep_s", "iterations", "ls_iterations")}


def schedule_text(meta: dict) -> str:
    """How a batch ran: fixed chunks, or a refilling pool and its use of the slot-moves; in one program for every
    object (``--one-program``); with speed settings other than the default physics."""
    eng = meta.get("engine") or {}
    if eng.get("backend") == "mujoco":
        how = f"C MuJoCo, {eng.get('workers') or 1} process(es)"
    elif eng.get("layout") == "pool":
        use = (eng.get("pool") or {}).get("utilisation")
        how = f"pool of {eng['width']}" + (f", {use * 100:.0f} % used" if use is not None else "")
    else:
        how = f"chunks of {eng['width']}" if eng.get("width") else "-"
    if meta.get("one_program"):
        how += "; one program for all objects"
    ph = {**DEFAULT_PHYSICS, **{k: v for k, v in (meta.get("physics") or {}).items() if k in DEFAULT_PHYSICS}}
    if ph != DEFAULT_PHYSICS:
        how += f"; physics {ph['timestep_s'] * 1000:g} ms, Newton {ph['iterations']}/{ph['ls_iterations']}"
    return how


def _summary_table(aggs) -> str:
    rows = []
    for a in aggs:
        if a["level"] == "object_surface":
            continue
        paper = fmt_mm(a["paper_y_targ_mean_mm"], a["paper_y_targ_sd_mm"]) if a["paper_y_targ_mean_mm"] else "-"
        rows.append([a["perception"], a["experiment"], a["group"], *summary_cells(a)[:2], paper, *summary_cells(a)[2:]])
    return md_table(
        list(SUMMARY_BESIDE_PAPER),
        rows,
    )


def _cell_table(cells, keys) -> str:
    return md_table(
        [*keys, *SUMMARY_HEADER], [[("-" if c[k] is None else c[k]) for k in keys] + summary_cells(c) for c in cells]
    )


#: The files the report writes (besides the figures), removed before a run that renders them again.
REPORT_FILES = ("report.md", "report.html", "results.json", "cells.csv", "aggregates.csv", "trials.csv")


#: What results.json says its numbers mean.
DEFINITIONS_JSON = {
    "y_targ_mm": "lateral distance of the target from the sensor's central axis in the pushing plane "
    "(|y| of the target in the sensor frame) at the end; statistics over reached trials",
    "distance_end_mm": "distance from the tip centre to the target in the pushing plane after the last move",
    "success_rmm": "fraction of trials ending reached or max_moves with distance_end_mm <= r",
    "thresholds_mm": list(THRESHOLDS_MM),
    "y_targ_sd": "ddof=1; null below 2 reached trials",
}


def draw_figures(out: Path, units: list, draw) -> dict[str, str]:
    """Figures 9-11 and the map of each perception, through ``draw(fn, path, units, title_suffix=...)``; returns
    ``{key: file name}``."""
    figs: dict[str, str] = {}
    for p in [p for p in ("oracle", "cnn") if any(u.meta["perception"] == p for u in units)]:
        sel = lambda e, p=p: [u for u in units if u.meta["perception"] == p and u.meta["experiment"] == e]  # noqa: E731
        suffix = f" ({p})"
        for u in sel("exp1")[:1]:
            if u.records:
                figs[f"{p}_exp1"] = f"fig9_exp1_{p}.png"
                draw(figures.fig9, out / figs[f"{p}_exp1"], u, title_suffix=suffix)
        if sel("exp2") and all(u.records for u in sel("exp2")):
            figs[f"{p}_exp2"] = f"fig10_exp2_{p}.png"
            draw(figures.fig10, out / figs[f"{p}_exp2"], sel("exp2"), title_suffix=suffix)
        if sel("exp3") and all(u.records for u in sel("exp3")):
            figs[f"{p}_exp3"] = f"fig11_exp3_{p}.png"
            draw(figures.fig11, out / figs[f"{p}_exp3"], sel("exp3"), title_suffix=suffix)
        for u in sel("map")[:1]:
            figs[f"{p}_map"] = f"map_{p}.png"
            draw(figures.robustness_map, out / figs[f"{p}_map"], u, title_suffix=suffix)
    return figs


def write_report(
    out_dir,
    units: list,
    notes_text: str | None = None,
    command: str | None = None,
    skipped=(),
    generated: str | None = None,
    figure_executor=None,
) -> dict:
    """Write results.json, the CSVs, the PNGs and report.md for ``units``; returns the results.json content.

    ``figure_executor``: a ``concurrent.futures`` executor (processes, already started) that draws the figures
    side by side while this process writes the tables; None draws them here, one after the other."""
    pending = []

    def draw(fn, *args, **kw):
        if figure_executor is None:
            fn(*args, **kw)
        else:
            pending.append(figure_executor.submit(fn, *args, **kw))

    out = results.check_out_dir(out_dir)
    generated = generated or datetime.datetime.now().astimezone().isoformat(timespec="seconds")
    t = concat_trials(units)
    cells, aggs, trows = cell_rows(t), aggregate_rows(t), trial_rows(t)
    figs = draw_figures(out, units, draw)
    doc = {
        "generated": generated,
        "command": command,
        "definitions": DEFINITIONS_JSON,
        "runs": [u.meta for u in units],
        "skipped": list(skipped),
        "aggregates": aggs,
        "cells": cells,
        "trials": trows,
        "figures": figs,
    }
    results.write_json(out / "results.json", doc)
    write_csv(out / "cells.csv", cells, CELL_COLUMNS)
    write_csv(out / "aggregates.csv", aggs, AGGREGATE_COLUMNS)
    write_csv(out / "trials.csv", trows, TRIAL_COLUMNS)
    for f in pending:  # every figure drawn (a failure raises here) before report.md points at them
        f.result()
    (out / "report.md.tmp").write_text(
        render_markdown(units, t, cells, aggs, figs, notes_text, command, skipped, generated)
    )
    (out / "report.md.tmp").replace(out / "report.md")
    return doc


def _gain_changes(experiment: str, gains: dict) -> list[str]:
    """``field=value (Table 1: value)`` for every gain that differs from the experiment's Table 1 set; for a
    schedule (``near`` / ``far`` sets) each set's changes, prefixed, and the blend."""
    if "near" in gains and "far" in gains:
        near = [f"near.{c}" for c in _gain_changes(experiment, gains["near"])]
        far = [f"far.{c}" for c in _gain_changes(experiment, gains["far"])]
        if not near and not far:
            return []
        return [
            f"schedule (blend at {gains['blend_radius_mm']:g} mm, width {gains['blend_width_mm']:g} mm)",
            *near,
            *far,
        ]
    ref = experiments.gains_for(experiment).to_dict()
    out = []
    for f, v in gains.items():
        a, b = np.asarray(v, np.float64), np.asarray(ref.get(f, np.nan), np.float64)
        if a.shape != b.shape or not np.allclose(a, b, rtol=1e-5, atol=1e-7):
            fmt = lambda x: np.array2string(np.asarray(x), precision=3, separator=", ")  # noqa: E731
            out.append(f"{f}={fmt(a)} (Table 1: {fmt(b)})")
    return out


def gains_note(units) -> list[str]:
    """Report lines saying whose gains the trials ran with: Table 1's, or which units and surfaces differ and how."""
    lines, known = [], 0
    for u in units:
        g = u.meta.get("gains")
        if not g:
            continue
        known += 1
        by_surface = g if all(isinstance(v, dict) for v in g.values()) else {"all surfaces": g}
        for surface, gs in by_surface.items():
            changes = _gain_changes(u.meta["experiment"], gs)
            if changes:
                e = u.meta["experiment"]
                label = f"Exp. {e[3:]}" if e.startswith("exp") else e
                lines.append(
                    f"> - {u.meta['perception']}, {label}, {u.meta['object']}, {surface}: " + "; ".join(changes)
                )
    if not known:
        return []
    if not lines:
        return [
            "Gains: Table 1's (`Gains.paper()`) for every trial, Experiment 3's with the beta servo's kp and ki "
            "zeroed as in the paper.",
            "",
        ]
    return [
        "> **Gains other than Table 1's** (`--gains`): the paper's figures beside ours came from its own gains.",
        *lines,
        "",
    ]


def _preamble(units, command, skipped, generated) -> list[str]:
    quick = any(u.meta.get("quick") for u in units)
    modes = {bool(u.meta.get("quick")) for u in units}
    L = ["# Lloyd & Lepora's pushing experiments, reproduced in MJX", ""]
    L += [f"Generated {generated}" + (f" by `{command}`" if command else "") + ".", ""]
    if quick:
        L += [
            "> **Quick run.** Few trials per cell, a shorter move budget and a subset of the objects: every table "
            "and figure is produced, but the statistics are not comparable to the paper's. The full run (on a GPU, "
            f"docs/reproduce.md): `{FULL_RUN_HINT}`.",
            "",
        ]
    if len(modes) > 1:
        L += ["> **Mixed runs**: this folder holds quick and full results (see *Runs*); compare rows with care.", ""]
    if skipped:
        L += ["> **Not run** (time limit): " + ", ".join(skipped) + ".", ""]
    return L + gains_note(units)


def _experiment_section(e, sub, ecells, eaggs, max_moves, fig) -> tuple[list[str], list]:
    """One experiment's lines of a perception's results, and its gap explanations."""
    L, gaps = [f"### {experiments.TITLES[e]}", ""], []
    if fig:
        L += [f"![{e}]({fig})", ""]
    if e == "exp1":
        L += [_cell_table(ecells, ["offset_mm", "angle_deg"]), ""]
        gaps += ["Experiment 1:", explain(eaggs[0], sub, max_moves, "Experiment 1")]
    elif e == "exp2":
        os_rows = [a for a in eaggs if a["level"] == "object_surface"]
        L += [
            "Per object and surface (all starts):",
            "",
            md_table(["object / surface", *SUMMARY_HEADER], [[a["group"], *summary_cells(a)] for a in os_rows]),
            "",
            "<details><summary>Per object, surface and start</summary>",
            "",
            _cell_table(ecells, ["object", "surface", "start"]),
            "",
            "</details>",
            "",
        ]
        gaps.append("Experiment 2, per surface:")
        gaps += [
            explain(a, subset(sub, np.asarray(sub["surface"]) == a["group"]), max_moves, f"Experiment 2, {a['group']}")
            for a in eaggs
            if a["level"] == "surface"
        ]
        curved = explain_curved(sub)
        if curved:
            gaps += ["Curved surfaces against the planar one (Experiment 2):", *curved]
        gaps += explain_facets(sub)
    elif e == "exp3":
        L += [_cell_table(ecells, ["object"]), ""]
        gaps += ["Experiment 3:", explain(eaggs[0], sub, max_moves, "Experiment 3")]
        gaps += ["Irregular objects, one by one (Experiment 3):", *explain_irregular(sub)]
        gaps += explain_facets(sub)
    elif e == "map":
        L += [f"- {x}" for x in explain_map(sub)] + [""]
    return L, gaps


def _gap_lines(gaps) -> list[str]:
    L = ["### Gaps to the paper (generated from the numbers)", ""]
    for g in gaps:
        if isinstance(g, str):
            L += ["", g, ""]
        else:
            L.append(f"- {g[0]}")
            L += [f"  - {d}" for d in g[1]]
    return L + [
        "",
        "The paper's own explanations of its curved-surface gap (Section V): controller goals that "
        "cannot all be met on a slope (worst for the circle), second-order curvature effects the first-order "
        "derivative term cannot correct, and support forces that shift as an object turns (the blue square "
        "rocking on two corners on the concave surface).",
        "",
    ]


def _results(p, units, t, cells, aggs, figs) -> list[str]:
    """One perception's results: each experiment's tables and figure, then the gaps to the paper."""
    L, gaps = [f"## Results: {PERCEPTION_TITLES.get(p, p)}", ""], []
    tp, te = np.asarray(t["perception"]), np.asarray(t["experiment"])
    for e in experiments.EXPERIMENTS:
        m = (tp == p) & (te == e)
        if not m.any():
            continue
        ecells = [c for c in cells if c["perception"] == p and c["experiment"] == e]
        eaggs = [a for a in aggs if a["perception"] == p and a["experiment"] == e]
        max_moves = max(
            int(u.meta.get("max_moves", 0)) for u in units if u.meta["perception"] == p and u.meta["experiment"] == e
        )
        lines, g = _experiment_section(e, subset(t, m), ecells, eaggs, max_moves, figs.get(f"{p}_{e}"))
        L += lines
        gaps += g
    return L + (_gap_lines(gaps) if gaps else [])


def render_markdown(units, t, cells, aggs, figs, notes_text, command, skipped, generated) -> str:
    L = _preamble(units, command, skipped, generated)
    L += [
        "## Runs",
        "",
        "One row per (perception, experiment, object); each object's trials of all experiments ran as "
        "one vmapped batch (compile and run times are the batch's), in fixed chunks or through a pool of slots that "
        "starts the next trial as one ends (*schedule*; `mjx_push.engine.pool`).",
        "",
        _runs_table(units),
        "",
    ]
    L += ["## Summary beside the paper", "", _summary_table(aggs), ""]
    L += ["## Definitions", "", DEFINITIONS]
    for p in [p for p in ("oracle", "cnn") if any(u.meta["perception"] == p for u in units)]:
        L += _results(p, units, t, cells, aggs, figs)
    L += [notes_section(notes_text), ""]
    L += [
        "## Files",
        "",
        "- `results.json`: runs, definitions, `aggregates`, `cells`, `trials` (the CSVs hold the same rows)",
        "- `aggregates.csv`, `cells.csv`, `trials.csv`",
        "- " + (", ".join(f"`{f}`" for f in figs.values()) or "no figures"),
        "- `raw/*.npz`: the finished trials and move records per (perception, experiment, object); "
        "`mjx-push reproduce --report-only --out DIR` re-renders this report from them",
        "",
    ]
    return "\n".join(L)
