"""``mjx-push run``: one scenario file -> results.json, trajectories.npz and a Figure 9b-like PNG."""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import jax
import numpy as np

from mjx_push import determinism, perception, plots, results, runner, schedule, trial, trial_record
from mjx_push.scenario import Scenario


def default_chunk() -> int:
    """Trials per jitted call: small on a CPU (progress, memory), large on an accelerator."""
    return 32 if jax.default_backend() == "cpu" else 4096


def check_schedule(chunk: int | None, pool_slots: int | None) -> None:
    """Raise ``ValueError`` naming the field unless ``chunk`` / ``pool_slots`` are a valid pair (see run_scenario)."""
    if pool_slots is not None and (isinstance(pool_slots, bool) or not isinstance(pool_slots, int) or pool_slots < 0):
        raise ValueError(f"pool_slots: must be an integer >= 0 (0: fixed batches), got {pool_slots!r}")
    if chunk is not None and (isinstance(chunk, bool) or not isinstance(chunk, int) or chunk < 1):
        raise ValueError(f"chunk: must be an integer >= 1, got {chunk!r}")
    if chunk is not None and pool_slots:
        raise ValueError(f"chunk: sets fixed batches and cannot go with pool_slots={pool_slots}")


def run_scenario(sc: Scenario, out_dir, chunk: int | None = None, progress: bool = True, cfg_overrides=None,
                 pool_slots: int | None = None) -> dict:
    """Simulate every trial of ``sc`` and write the outputs into ``out_dir``; returns the summary.

    ``pool_slots``: run the trials through a refilling pool of that many slots (:mod:`mjx_push.pool`), 0 for
    fixed batches of ``chunk``; ``None``: fixed batches if ``chunk`` is given, else
    :func:`mjx_push.pool.default_slots`.
    """
    from mjx_push import pool

    check_schedule(chunk, pool_slots)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    scene = runner.build_scene(sc.object, sc.physics)
    specs = runner.scenario_specs(sc)
    gains = runner.load_scenario_gains(sc)
    step_fn = schedule.step_fn_for(gains)
    params = runner.draw_params(scene, specs, gains, sc.randomization, sc.seed)
    cfg = runner.trial_config(sc, **(cfg_overrides or {}))
    t_setup = time.perf_counter() - t0
    n = int(params.T_start.shape[0])
    if pool_slots is None:
        pool_slots = 0 if chunk is not None else pool.default_slots(n, jax.default_backend(), default_chunk())
    if pool_slots:
        factory, extra = cnn_factory() if sc.perception == "cnn" else (None, None)
        p = pool.Pool(scene.static, cfg, slots=min(pool_slots, n), perceive_factory=factory, step_fn=step_fn)
        res, rec, stats = pool.run(p, scene.mjx_model, scene.prisms, params, extra, progress=progress, desc=sc.name)
    else:
        batch_fn, extra = cnn_batch_fn(scene, cfg, step_fn=step_fn) if sc.perception == "cnn" else (None, None)
        res, rec = runner.run_params(scene, params, cfg, chunk=chunk or default_chunk(), progress=progress,
                                     desc=sc.name, batch_fn=batch_fn, extra=extra)
        stats = None
    t_run = time.perf_counter() - t0 - t_setup
    summary = runner.summarize(res)
    summary["wall_time_s"] = {"setup": round(t_setup, 3), "simulate_incl_compile": round(t_run, 3)}
    summary["device"] = str(jax.devices()[0].device_kind)
    summary["xla_deterministic_ops"] = determinism.active()
    summary["schedule"] = {"pool_slots": pool_slots, "pool_stats": stats, "chunk": None if pool_slots else (
        chunk or default_chunk())}
    cells = sc.cells()
    results.write_json(out / "results.json", {
        "scenario": sc.name,
        "object": sc.object.name,
        "surface": sc.surface,
        "sheet": dataclasses.asdict(sc.sheet),
        "seed": sc.seed,
        "summary": summary,
        "trials": results.per_trial(res, cells),
        "replay": trial_record.scene_record(sc),
    })
    results.write_npz(out / "trajectories.npz", **{f"result_{k}": v for k, v in res.items()},
                      **{f"move_{k}": v for k, v in rec.items()},
                      contact_offset_mm=np.array([c[0] for c in cells]), contact_angle_deg=np.array([c[1] for c in cells]))
    target_yz = (sc.target[1], sc.target[2])
    plots.trajectory_figure(out / "trajectories.png", rec, sc.object, target_yz, res["status"], res["y_targ_mm"],
                            title=f"{sc.name}: {sc.object.name} on {sc.surface}")
    return summary


def cnn_factory(cnn_chunk: int | None = None):
    """The perception factory with the shipped tactile CNN in the loop, and its weights (passed, not baked in)."""
    from mjx_push.tactile import pipeline

    graphdef, state, meta = pipeline.load_default()
    return perception.cnn_factory(pipeline.make_estimator(graphdef, meta, cnn_chunk=cnn_chunk)), state


def cnn_batch_fn(scene, cfg, cnn_chunk: int | None = None, step_fn=None):
    """The batch function with the shipped tactile CNN in the loop, and its weights (passed, not baked in).

    ``cnn_chunk``: run the CNN this many images at a time across the batch
    (``pipeline.chunked_predict``: bounded CNN memory at any batch size). ``step_fn``: the controller step
    (None: ``control.step``; ``schedule.step_fn_for(gains)`` for a schedule).
    """
    factory, state = cnn_factory(cnn_chunk)
    return trial.make_batch_fn(scene.static, cfg, factory, step_fn=step_fn), state


def format_summary(summary: dict) -> str:
    m, s = summary["y_targ_mean_mm"], summary["y_targ_sd_mm"]
    acc = f"{m:.2f} ± {s:.2f} mm" if m is not None else "n/a"
    counts = ", ".join(f"{k} {v}" for k, v in summary["status_counts"].items() if v and k != trial.STATUS_NAMES[0])
    return f"y_targ {acc} over reached trials; success {summary['success_rate'] * 100:.1f} % ({counts})"
