"""``mjx-push run``: one scenario -> results.json, trajectories.npz and a Figure 9b-like PNG."""

from __future__ import annotations

import time

import jax
import numpy as np

from mjx_push import determinism, engine, plots, results, target_pose, trial
from mjx_push.engine.options import RunOptions
from mjx_push.scenario import Scenario
from mjx_push.viz import html as report_html
from mjx_push.viz import record as trial_record

OUTPUTS = ("results.json", "trajectories.npz", "trajectories.png", "report.html")


def simulate(sc: Scenario, options: RunOptions = RunOptions(), cfg_overrides=None) -> engine.Results:
    """Every trial of ``sc`` through the engine (its perception; ``options`` for the layout and outputs)."""
    scene = engine.build_scene(sc.object, sc.physics)
    params = sc.draw(scene)
    cfg = sc.trial_config(**(cfg_overrides or {}))
    return engine.run_trials(scene, params, cfg, options.replace(perception=sc.perception, desc=sc.name))


def run_scenario(sc: Scenario, out_dir, options: RunOptions = RunOptions(), cfg_overrides=None) -> dict:
    """Simulate every trial of ``sc`` and write the outputs into ``out_dir`` (whole, or not at all); returns the
    summary."""
    out = results.check_out_dir(out_dir)
    t0 = time.perf_counter()
    run = simulate(sc, options, cfg_overrides)
    summary = run.summary()
    summary["wall_time_s"] = {"simulate_incl_compile": round(time.perf_counter() - t0, 3)}
    summary["device"] = str(jax.devices()[0].device_kind)
    summary["xla_deterministic_ops"] = determinism.active()
    summary["engine"] = run.stats
    cells = sc.cells()
    trials, summary = target_pose.scored(sc, run.results, results.per_trial(run.results, cells), summary)
    with results.staged_dir(out, OUTPUTS) as tmp:
        doc = {
            "scenario": sc.name,
            "object": sc.object.name,
            "surface": sc.surface,
            "sheet": sc.sheet.model_dump(),
            "physics": sc.physics.to_dict(),
            "perception": sc.perception,
            "seed": sc.seed,
            "summary": summary,
            "trials": trials,
            "replay": trial_record.scene_record(sc),
        }
        results.write_json(tmp / "results.json", doc)
        results.write_npz(
            tmp / "trajectories.npz",
            **{f"result_{k}": v for k, v in run.results.items()},
            **{f"move_{k}": v for k, v in run.records.items()},
            contact_offset_mm=np.array([c[0] for c in cells]),
            contact_angle_deg=np.array([c[1] for c in cells]),
        )
        plots.trajectory_figure(
            tmp / "trajectories.png",
            run.records,
            sc.object,
            (sc.target[1], sc.target[2]),
            run.results["status"],
            run.results["y_targ_mm"],
            title=f"{sc.name}: {sc.object.name} on {sc.surface}",
        )
        report_html.write_run_html(tmp, doc)
    return summary


def format_summary(summary: dict) -> str:
    m, s = summary["y_targ_mean_mm"], summary["y_targ_sd_mm"]
    acc = f"{m:.2f} ± {s:.2f} mm" if m is not None else "n/a"
    counts = ", ".join(f"{k} {v}" for k, v in summary["status_counts"].items() if v and k != trial.STATUS_NAMES[0])
    line = f"y_targ {acc} over reached trials; success {summary['success_rate'] * 100:.1f} % ({counts})"
    return line + (f"\n{target_pose.format_scores(summary['target_pose'])}" if "target_pose" in summary else "")
