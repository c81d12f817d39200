"""``mjx-push reproduce`` end to end: simulate what is asked, save each unit, render the report.

A run into a folder that holds earlier units adds to them (one report describes every unit under ``DIR/raw``);
the report files of the earlier run are removed before simulating, so an interrupted run never leaves a report
that looks complete but predates its trials.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing as mp
import os
import tarfile
import time
from pathlib import Path

from mjx_push import results
from mjx_push.reproduce import figures, plan, tables, units, write
from mjx_push.reproduce.config import ReproduceConfig, ReproduceError
from mjx_push.reproduce.simulate import log, simulate
from mjx_push.viz import html as report_html
from mjx_push.viz import video

#: Figure processes (Experiments 1, 2, 3 and the map: at most three are drawn for a run of the paper's experiments).
FIGURE_PROCESSES = 3
#: Runs with fewer trials draw their figures in the main process (a spawned process costs seconds of imports) ...
FIGURE_PROCESSES_MIN_TRIALS = 300
#: ... and so do hosts with fewer CPUs (their cores run the trials or the set-up).
FIGURE_PROCESSES_MIN_CPUS = 4


def figure_processes(n_trials: int) -> cf.ProcessPoolExecutor | None:
    """Processes that draw the report's figures side by side, started now (their imports run beside the
    trials); None for a small run or a small host."""
    if n_trials < FIGURE_PROCESSES_MIN_TRIALS or (os.cpu_count() or 1) < FIGURE_PROCESSES_MIN_CPUS:
        return None
    with plan.spawning_on_cpu():
        ex = cf.ProcessPoolExecutor(FIGURE_PROCESSES, mp_context=mp.get_context("spawn"), initializer=plan.worker_init)
        for _ in range(FIGURE_PROCESSES):  # spawns each process now and imports the figure code there
            ex.submit(figures.ready)
    return ex


def check_sheet(cfg: ReproduceConfig) -> None:
    """Refuse, before anything runs, to add trials on ``cfg.sheet`` to a folder whose saved results used another
    sheet: one report describes one surface geometry."""
    want = cfg.sheet.model_dump()
    for u in units.load_units(cfg.raw_dir):
        had = u.meta.get("sheet")
        if had is not None and had != want:
            raise ReproduceError(
                f"sheet: {cfg.raw_dir} holds results on a sheet of {had['length_mm']:g} mm rising "
                f"{had['rise_mm']:g} mm ({u.meta['experiment']} {u.meta['object']}), this run asks "
                f"for {want['length_mm']:g} mm rising {want['rise_mm']:g} mm; pass --fresh or "
                "another output folder"
            )


def prepare_out(cfg: ReproduceConfig) -> None:
    """The output folder, writable, with ``raw/``; the previous report's files removed (they are rendered again)."""
    results.check_out_dir(cfg.out)
    results.check_out_dir(cfg.raw_dir, "out/raw")
    if cfg.report_only:
        return
    if cfg.fresh:
        for p in cfg.raw_dir.glob("*.npz"):
            p.unlink()
    else:
        check_sheet(cfg)
    for name in write.REPORT_FILES:
        (cfg.out / name).unlink(missing_ok=True)


def run(cfg: ReproduceConfig, command: str | None = None) -> dict:
    """Simulate what ``cfg`` asks for, save it under ``cfg.out/raw`` and render the report; returns results.json."""
    t_start = time.perf_counter()
    prepare_out(cfg)
    skipped: list[str] = []
    figures = None if cfg.report_only else figure_processes(sum(len(p) for p in plan.plan_units(cfg)))
    try:
        if not cfg.report_only:
            skipped = simulate(cfg, t_start)
        t_report = time.perf_counter()
        found = units.load_units(cfg.raw_dir)
        notes = Path(cfg.notes).read_text() if cfg.notes else None
        doc = write.write_report(
            cfg.out, found, notes_text=notes, command=command, skipped=skipped, figure_executor=figures
        )
        if cfg.videos:
            log(f"videos: {len(video.reproduce_videos(cfg.out))} written to {cfg.out}/videos")
        report_html.write_reproduce_html(
            cfg.out, doc["cells"], doc["aggregates"], doc["trials"], doc["figures"], doc["generated"], command
        )
    finally:
        if figures is not None:
            figures.shutdown(wait=True, cancel_futures=True)
    log(
        f"wrote {cfg.out}/report.md, results.json, cells.csv, aggregates.csv, trials.csv, "
        f"{', '.join(doc['figures'].values()) or 'no figures'} ({len(found)} result sets, "
        f"{time.perf_counter() - t_report:.1f} s)"
    )
    for a in doc["aggregates"]:
        if a["level"] != "object_surface":
            paper = (
                f" (paper {tables.fmt_mm(a['paper_y_targ_mean_mm'], a['paper_y_targ_sd_mm'])})"
                if a["paper_y_targ_mean_mm"]
                else ""
            )
            log(
                f"  {a['perception']} {a['experiment']} {a['group']}: {a['reached']}/{a['trials']} reached, "
                f"y_targ {tables.fmt_mm(a['y_targ_mean_mm'], a['y_targ_sd_mm'])} mm{paper}"
            )
    if cfg.archive is not None:
        write_archive(cfg.out, cfg.archive)
        log(f"packed {cfg.out} into {cfg.archive}")
    log(f"total wall time {time.perf_counter() - t_start:.1f} s")
    return doc


def write_archive(out_dir, archive) -> None:
    """Pack ``out_dir``'s contents (paths relative to it, so several archives extract into one folder)."""
    archive = Path(archive)
    archive.parent.mkdir(parents=True, exist_ok=True)
    tmp = archive.with_name(archive.name + ".tmp")
    with tarfile.open(tmp, "w:gz") as tar:
        for p in sorted(Path(out_dir).rglob("*")):
            if p.is_file() and not p.name.endswith(".tmp") and p.resolve() != archive.resolve():
                tar.add(p, arcname=str(p.relative_to(out_dir)))
    os.replace(tmp, archive)
