"""Running a reproduce run's trials: one engine program per object (or one for every object, ``--one-program``).

The trials are drawn (in a thread, in worker processes for big runs) while the scenes are built; then each
group's program is prepared by the engine, the next groups' in background threads while one runs, and every
finished (experiment, object) is saved under ``DIR/raw/`` at once.
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import functools
import time

import jax
import numpy as np

from mjx_push import determinism, engine, trial
from mjx_push import experiments as exps
from mjx_push.engine import batch
from mjx_push.engine.options import RunOptions
from mjx_push.physics import Physics
from mjx_push.reproduce import plan as plan_mod
from mjx_push.reproduce import stats, tables, units
from mjx_push.reproduce.config import ReproduceConfig
from mjx_push.scenes import catalog

#: Pool moves between host checks: a run ends at most this many moves after its last trial, and each check
#: costs a host round trip.
POOL_CHUNK_MOVES = 10


@functools.cache
def scene_of(name: str, physics: Physics = Physics()):
    return engine.build_scene(catalog.BUILTIN_OBJECTS[name], physics)


@functools.cache
def union_scene_of(names: tuple[str, ...], physics: Physics = Physics()):
    return engine.build_union_scene([catalog.BUILTIN_OBJECTS[n] for n in names], physics)


def default_compile_workers() -> int:
    """Compile threads: 1 on a CPU (its cores run the trials); 4 on one accelerator (the host's cores are idle);
    0 with several devices (the engine shards jitted programs over them, compiled on first call)."""
    if jax.local_device_count() > 1:
        return 0
    return 1 if jax.default_backend() == "cpu" else 4


def log(msg: str) -> None:
    print(f"[reproduce] {msg}", flush=True)


def device_meta() -> dict:
    d = jax.devices()[0]
    return {
        "device": str(d.device_kind),
        "backend": jax.default_backend(),
        "jax": jax.__version__,
        "xla_deterministic_ops": determinism.active(),
    }


def finished_unit(plan: plan_mod.UnitPlan, cfg: ReproduceConfig, res: dict, rec: dict, meta: dict) -> units.Unit:
    """Per-trial columns, diagnostics and (except for the map) trimmed move records of one finished plan."""
    cols = plan_mod.trial_columns(plan, cfg.perception, cfg.sheet)
    cols.update(
        {
            "status": np.asarray(res["status"], np.int64),
            "y_targ_mm": np.asarray(res["y_targ_mm"], np.float64),
            "distance_end_mm": np.asarray(res["distance_mm"], np.float64),
            "moves": np.asarray(res["moves"], np.int64),
            "T_sensor_w": np.asarray(res["T_sensor_w"], np.float32),
            "T_object_w": np.asarray(res["T_object_w"], np.float32),
        }
    )
    cols.update(stats.trial_diagnostics(res, rec))
    records = {} if plan.experiment == "map" else {k: np.asarray(rec[k]) for k in units.RECORD_FIELDS}
    return units.Unit(meta, cols, records)


@dataclasses.dataclass
class Group:
    """All trials of one object, across experiments (or of every object, in a union scene): one program."""

    name: str
    plans: list
    scene: object
    n: int
    params: object = None  # TrialParams (NumPy), filled once drawn
    program: object = None  # engine.Program, once prepared


def run_options(cfg: ReproduceConfig) -> RunOptions:
    layout = "batch" if cfg.pool_slots == 0 else "auto"
    return RunOptions(
        perception=cfg.perception,
        chunk=cfg.chunk,
        slots=cfg.pool_slots or None,
        layout=layout,
        chunk_moves=POOL_CHUNK_MOVES,
        progress=cfg.progress,
        backend=cfg.backend,
    )


def plan_groups(cfg: ReproduceConfig, plans: list) -> list[Group]:
    """The programs to run, before any trial is drawn: one per object, or one union scene for all."""
    by_object = plan_mod.group_by_object(plans)
    if cfg.one_program:
        scene = union_scene_of(tuple(by_object), cfg.physics)
        members = [(f"{len(by_object)} objects", [p for ps in by_object.values() for p in ps], scene)]
    else:
        members = [(name, ps, scene_of(name, cfg.physics)) for name, ps in by_object.items()]
    return [Group(name, ps, scene, sum(len(p) for p in ps)) for name, ps, scene in members]


def fill_params(cfg: ReproduceConfig, g: Group, params_of: dict) -> None:
    """Give ``g`` its drawn trials (with their object variants in a union scene)."""
    parts = [params_of[id(p)] for p in g.plans]
    if cfg.one_program:
        parts = [engine.with_variant(x, g.scene, p.object) for x, p in zip(parts, g.plans, strict=True)]
    g.params = batch.concat_trees(parts)


def meta_gains(by_surface: dict) -> dict:
    """A unit's gains for its metadata: the one gain set, or ``{surface: gains}`` where they differ."""
    sets = list(by_surface.values())
    return sets[0] if all(g == sets[0] for g in sets) else by_surface


def save_group(cfg: ReproduceConfig, g: Group, out: engine.Results, meta: dict) -> None:
    """Split a finished group into its (experiment, object) units and save each under ``cfg.raw_dir``."""
    start = 0
    for p in g.plans:
        idx = np.arange(start, start + len(p))
        start += len(p)
        m = {
            "experiment": p.experiment,
            "object": p.object,
            "perception": cfg.perception,
            "seed": cfg.seed,
            "trials_per_cell": {"map": 1, "exp3": cfg.exp3_trials or cfg.trials}.get(p.experiment, cfg.trials),
            "max_moves": cfg.max_moves,
            "quick": cfg.quick,
            "n_trials": len(p),
            **meta,
            "gains": meta_gains(plan_mod.unit_gains(p, cfg)),
            "randomization": exps.randomization_for(p.experiment).model_dump(),
            "sheet": cfg.sheet.model_dump(),
            "map_grid": list(cfg.map_grid) if p.experiment == "map" else None,
            "one_program": cfg.one_program,
            "physics": cfg.physics.to_dict(),
        }
        unit = finished_unit(p, cfg, batch.take(out.results, idx), batch.take(out.records, idx), m)
        units.save_unit(cfg.raw_dir / f"{unit.key}.npz", unit)
        row = stats.summarize(unit.trials)
        log(
            f"    {p.experiment}: {row['reached']}/{row['trials']} reached, y_targ "
            f"{tables.fmt_mm(row['y_targ_mean_mm'], row['y_targ_sd_mm'])} mm; {tables.status_text(row)}"
        )


def describe_run(out: engine.Results) -> str:
    st = out.stats
    if st.get("backend") == "mujoco":
        return f"in C MuJoCo on {st['workers'] or 'this'} process(es), run {st['run_s']:.1f} s"
    if st["layout"] == "pool":
        p = st["pool"]
        how = (
            f"through a pool of {st['width']} slots ({p['iterations']} moves, {p['utilisation'] * 100:.0f} % of "
            f"slot-moves used; s a chunk of {p['chunk_moves']} moves: "
            + " ".join(f"{c:.1f}" for c in p["chunk_s"])
            + ")"
        )
    else:
        how = f"in chunks of {st['width']}"
    if st["compile_s"] is None:
        return f"{how}, run {st['run_s']:.1f} s (incl. compile)"
    src = "loaded stored program" if st["program"] == "stored" else "compile"
    checked = f", checked in {st['check_s']:.1f} s" if st["check_s"] else ""
    rerun = "; the stored program was stale: compiled again and rerun" if st["rerun_stale_program"] else ""
    return f"{how}, {src} {st['compile_s']:.1f} s, run {st['run_s']:.1f} s{checked}{rerun}"


def _log_start(cfg: ReproduceConfig, plans, dev: dict) -> None:
    """The run's first log lines: the device, the perception and the trials per object."""
    log(
        f"device {dev['device']} ({dev['backend']}), jax {dev['jax']}; perception {cfg.perception}; seed "
        f"{cfg.seed}; {'quick' if cfg.quick else 'full'} run: {cfg.trials} trial(s) per cell, max {cfg.max_moves} moves"
    )
    for name, ps in plan_mod.group_by_object(plans).items():
        log(f"  {name}: " + ", ".join(f"{p.experiment} {len(p)}" for p in ps) + " trials")


def simulate(cfg: ReproduceConfig, t_start: float) -> list[str]:
    """Set up, compile and run every group, saving each as it finishes; returns the units skipped (time limit)."""
    plans = plan_mod.plan_units(cfg)
    n_total = sum(len(p) for p in plans)
    dev = device_meta()
    _log_start(cfg, plans, dev)
    setup_thread = cf.ThreadPoolExecutor(1)
    t0 = time.perf_counter()
    drawn = setup_thread.submit(lambda: (*plan_mod.set_up(cfg, plans, cfg.progress), time.perf_counter() - t0))
    tcfg = trial.for_timestep(trial.TrialConfig(max_moves=cfg.max_moves), cfg.physics.timestep_s)
    options = run_options(cfg)
    n_threads = default_compile_workers() if cfg.compile_workers is None else cfg.compile_workers
    compiler = cf.ThreadPoolExecutor(n_threads) if n_threads > 0 else None
    futures: dict[str, cf.Future] = {}
    skipped: list[str] = []
    try:
        groups = plan_groups(cfg, plans)
        params_of, workers, t_setup = drawn.result()
        log(f"set-up of {n_total} trials: {t_setup:.1f} s ({workers} process(es))")
        for g in groups:
            fill_params(cfg, g, params_of)
        for k, g in enumerate(groups):
            elapsed = time.perf_counter() - t_start
            if cfg.time_limit_s is not None and elapsed > cfg.time_limit_s:
                skipped += [f"{cfg.perception} {p.experiment} {h.name}" for h in groups[k:] for p in h.plans]
                log(
                    f"time limit: {elapsed:.0f} s > {cfg.time_limit_s:.0f} s; skipping "
                    + ", ".join(h.name for h in groups[k:])
                )
                break
            for h in groups[k : k + n_threads + 1] if compiler is not None else ():
                if h.name not in futures:  # a window of groups compiling, so few compiles outlive a time limit
                    futures[h.name] = compiler.submit(engine.prepare, h.scene, tcfg, h.params, options, True)
            label = f"[{k + 1}/{len(groups)}] {g.name}"
            t_w = time.perf_counter()
            program = (
                futures[g.name].result() if g.name in futures else engine.prepare(g.scene, tcfg, g.params, options)
            )
            wait = time.perf_counter() - t_w
            out = program.run(g.params, desc=label)
            log(f"{label}: {g.n} trials {describe_run(out)} (waited {wait:.1f} s for the program)")
            meta = {
                **dev,
                "wall_s": {
                    "setup": round(t_setup * g.n / n_total, 2),
                    "compile": out.stats["compile_s"],
                    "run": out.stats["run_s"],
                },
                "batch_trials": g.n,
                "engine": out.stats,
                "trial_config": dataclasses.asdict(tcfg),
            }
            save_group(cfg, g, out, meta)
    finally:
        setup_thread.shutdown(wait=False, cancel_futures=True)
        if compiler is not None:
            compiler.shutdown(wait=False, cancel_futures=True)
    return skipped
