"""The HTML report: one static, offline page (``report.html``) for a reproduce folder or an ``mjx-push run``.

Rendered with Jinja2 from ``mjx_push/templates/report.html.j2`` (package data, autoescaped; the page's style and
its small sorting script are inline, nothing comes from a network). The page holds the summary table (beside
the paper's figures for a reproduce run), the figures, the videos found in ``videos/``, and one table of trials
per cell that sorts by any column, each trial linking to its video where ``videos/`` has one
(:func:`mjx_push.viz.record.video_stem` names them). It is a function of the rows the Markdown report computes
(``stats.cell_rows``, ``aggregate_rows``, ``trial_rows``) or of a run's ``results.json``.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import jinja2
import numpy as np

from mjx_push import experiments, trial
from mjx_push.reproduce import stats, tables, units
from mjx_push.viz import record as trial_record

PAGE = "report.html"


@dataclasses.dataclass(frozen=True)
class Column:
    """A trial-table column: the row's ``key``, its header, decimals (None: as is) and whether it is text."""

    key: str
    header: str
    digits: int | None = None
    text: bool = False


REPRODUCE_COLUMNS = (
    Column("trial", "trial"),
    Column("status", "status", text=True),
    Column("y_targ_mm", "y_targ mm", 2),
    Column("distance_end_mm", "final distance mm", 1),
    Column("moves", "moves"),
    Column("min_distance_mm", "closest mm", 1),
    Column("mean_depth_mm", "mean depth mm", 2),
    Column("final_bearing_deg", "final bearing deg", 1),
    Column("object_target_mm", "object to target mm", 1),
)
YAW_COLUMN = Column("yaw_deg", "yaw deg", 1)
RUN_COLUMNS = (
    Column("trial", "trial"),
    Column("status", "status", text=True),
    Column("y_targ_mm", "y_targ mm", 2),
    Column("distance_mm", "final distance mm", 1),
    Column("moves", "moves"),
    Column("contact_offset_mm", "offset mm", 1),
    Column("contact_angle_deg", "angle deg", 1),
)
#: A run's trial columns when its scenario has a target heading (``mjx_push.target_pose``).
TARGET_POSE_COLUMNS = (
    Column("yaw_error_deg", "yaw error deg", 1),
    Column("object_goal_mm", "object to goal mm", 1),
    Column("coverage", "coverage", 3),
)


def environment() -> jinja2.Environment:
    return jinja2.Environment(
        loader=jinja2.PackageLoader("mjx_push.viz", "templates"),
        autoescape=jinja2.select_autoescape(["html", "j2"]),
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
    )


def _finite(v) -> bool:
    return v is not None and not (isinstance(v, float) and not math.isfinite(v))


def _cell(v, col: Column) -> dict:
    if not _finite(v):
        return {"text": "", "sort": "", "cls": col.key}
    text = f"{v:.{col.digits}f}" if col.digits is not None else str(v)
    return {"text": text, "sort": v if not col.text else str(v), "cls": f"{col.key}{' text' if col.text else ''}"}


def _video(folder: Path, stem: str) -> str | None:
    rel = f"{trial_record.VIDEO_DIR}/{stem}.mp4"
    return rel if (folder / rel).is_file() else None


def _trial_entry(row: dict, columns, video: str | None) -> dict:
    return {"status": row["status"], "cells": [_cell(row.get(c.key), c) for c in columns], "video": video}


def _summary_text(row: dict) -> str:
    reached, y, success, moves, other = tables.summary_cells(row)
    return f"{reached} reached, y_targ {y} mm, success {success} (20 / 40 / 50 mm), moves {moves}, other: {other}"


def _videos(folder: Path) -> list[dict]:
    return [
        {"src": f"{trial_record.VIDEO_DIR}/{p.name}", "caption": p.stem}
        for p in sorted((folder / trial_record.VIDEO_DIR).glob("*.mp4"))
        if not p.name.startswith(".")
    ]


def render(context: dict) -> str:
    return environment().get_template("report.html.j2").render(**context)


def write_page(folder, context: dict) -> Path:
    """``folder/report.html`` from ``context``, written whole (a temporary name, then renamed)."""
    path = Path(folder) / PAGE
    text = render(context)  # rendered before anything is written: a template error leaves no file
    tmp = path.with_name(f".{path.name}.partial")
    try:
        tmp.write_text(text, encoding="utf-8")
        tmp.replace(path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


# --- a reproduce folder ---------------------------------------------------------------------------------------


def _cell_title(cell: dict) -> str:
    e = cell["experiment"]
    if e in ("exp1", "map"):
        return f"offset {cell['offset_mm']:g} mm, angle {cell['angle_deg']:g} deg"
    if e == "exp2":
        return f"{cell['object']}, {cell['surface']}, {cell['start']}"
    return str(cell["object"])


def _cell_key(row: dict) -> tuple:
    e = row["experiment"]
    return (e, row["perception"], row["object"]) + tuple(row[k] for k in stats.CELL_KEYS[e])


def reproduce_context(folder, cells, aggregates, trials, figures: dict, generated=None, command=None) -> dict:
    """The page's context from ``stats.cell_rows`` / ``aggregate_rows`` / ``trial_rows`` and the figures
    (``{key: file name}`` in ``folder``, as ``write.write_report`` returns them under ``figures``)."""
    folder = Path(folder)
    return {
        "title": "Lloyd & Lepora's pushing experiments, reproduced in MJX",
        "generated": generated,
        "command": command,
        "notes": [
            "y_targ: the target's distance from the sensor's axis at the end, over "
            "reached trials (report.md: Definitions)."
        ],
        "summary": {
            "title": "Summary beside the paper",
            "text_columns": 3,
            "rows": _summary_rows(aggregates),
            "columns": list(tables.SUMMARY_BESIDE_PAPER),
        },
        "figures": [{"src": f, "caption": k.replace("_", " ")} for k, f in figures.items()],
        "videos": _videos(folder),
        "sections": _sections(folder, cells, trials),
    }


def _summary_rows(aggregates) -> list[list]:
    """The summary table's rows: each aggregate (but the per-object-and-surface ones) beside the paper's value."""
    rows = []
    for a in aggregates:
        if a["level"] == "object_surface":
            continue
        paper = tables.fmt_mm(a["paper_y_targ_mean_mm"], a["paper_y_targ_sd_mm"]) if a["paper_y_targ_mean_mm"] else "-"
        s = tables.summary_cells(a)
        rows.append([a["perception"], a["experiment"], a["group"], s[0], s[1], paper, *s[2:]])
    return rows


def _sections(folder: Path, cells, trials) -> list[dict]:
    """A section an (perception, experiment), a foldable table a cell of its trials (with their videos)."""
    by_cell: dict[tuple, list] = {}
    for t in trials:
        by_cell.setdefault(_cell_key(t), []).append(t)
    sections = {}
    for c in cells:
        e, p = c["experiment"], c["perception"]
        if e == "map":  # one trial a grid point: the heat map and trials.csv show them
            continue
        columns = REPRODUCE_COLUMNS + ((YAW_COLUMN,) if e == "exp3" else ())
        prefix = units.unit_key(p, e, c["object"]) + "_"
        entries = [
            _trial_entry(t, columns, _video(folder, trial_record.video_stem(prefix, t["trial"])))
            for t in by_cell.get(_cell_key(c), [])
        ]
        sec = sections.setdefault((p, e), {"title": f"{experiments.TITLES.get(e, e)} ({p})", "cells": []})
        sec["cells"].append(
            {
                "title": _cell_title(c),
                "summary": _summary_text(c),
                "columns": columns,
                "trials": entries,
                "open": any(t["video"] for t in entries),
            }
        )
    return list(sections.values())


def write_reproduce_html(folder, cells, aggregates, trials, figures: dict, generated=None, command=None) -> Path:
    """``folder/report.html`` of a reproduce run (``write.write_report``'s rows and figures)."""
    return write_page(folder, reproduce_context(folder, cells, aggregates, trials, figures, generated, command))


# --- an mjx-push run ------------------------------------------------------------------------------------------


def _run_summary(rows: list[dict]) -> dict:
    """``stats.summarize`` of results.json trial rows (so that a run's cells read like reproduce's)."""
    index = {s: i for i, s in enumerate(trial.STATUS_NAMES)}
    return stats.summarize(
        {
            "status": np.array([index[r["status"]] for r in rows], np.int64),
            "y_targ_mm": np.array([np.nan if r["y_targ_mm"] is None else r["y_targ_mm"] for r in rows], np.float64),
            "distance_end_mm": np.array([np.nan if r["distance_mm"] is None else r["distance_mm"] for r in rows]),
            "moves": np.array([r["moves"] for r in rows], np.int64),
        }
    )


def run_context(folder, doc: dict) -> dict:
    """The page's context for an ``mjx-push run`` folder from its ``results.json`` content ``doc``."""
    folder = Path(folder)
    rows = doc["trials"]
    cells: dict[tuple, list] = {}
    for r in rows:
        cells.setdefault((r.get("contact_offset_mm"), r.get("contact_angle_deg")), []).append(r)
    entries = []
    columns = RUN_COLUMNS + (TARGET_POSE_COLUMNS if rows and "coverage" in rows[0] else ())
    for (o, a), rs in cells.items():
        title = f"offset {o:g} mm, angle {a:g} deg" if o is not None else "all trials"
        trials = [_trial_entry(r, columns, _video(folder, trial_record.video_stem("", r["trial"]))) for r in rs]
        entries.append(
            {
                "title": title,
                "summary": _summary_text(_run_summary(rs)),
                "columns": columns,
                "trials": trials,
                "open": True,
            }
        )
    s = tables.summary_cells(_run_summary(rows))
    figs = (
        [{"src": "trajectories.png", "caption": "sensor (solid) and object (dashed) paths from above"}]
        if (folder / "trajectories.png").is_file()
        else []
    )
    return {
        "title": f"mjx-push run: {doc.get('scenario', folder.name)}",
        "generated": None,
        "command": None,
        "notes": [
            f"{doc.get('object')} on the {doc.get('surface')} surface, seed {doc.get('seed')}; device "
            f"{doc.get('summary', {}).get('device', '?')}."
        ],
        "summary": {
            "title": "Summary",
            "text_columns": 3,
            "rows": [[doc.get("scenario"), doc.get("object"), doc.get("surface"), *s]],
            "columns": ["scenario", "object", "surface", *tables.SUMMARY_HEADER],
        },
        "figures": figs,
        "videos": _videos(folder),
        "sections": [{"title": "Trials by contact offset and angle", "cells": entries}],
    }


def write_run_html(folder, doc: dict | None = None) -> Path:
    """``folder/report.html`` of an ``mjx-push run`` folder (``doc``: its results.json, read if None)."""
    folder = Path(folder)
    if doc is None:
        doc = json.loads((folder / "results.json").read_text())
    return write_page(folder, run_context(folder, doc))
