"""The trials of a reproduce run: one unit per (experiment, object), its nominal set-up and its randomised draws.

Seeds: ``--seed S`` draws Experiment 3's orientations from ``numpy.random.default_rng(S)``, and every trial's
randomisation (friction, mass, centre of mass, placement jitter, perception noise) in shards of
:data:`SHARD_TRIALS` trials, shard ``k`` of (experiment, object) from
``SeedSequence([S, crc32(experiment), crc32(object), k])``: results do not depend on the number of worker
processes, chunks or devices.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import logging
import multiprocessing as mp
import os
import types
import zlib

import jax
import numpy as np
from tqdm.auto import tqdm

from mjx_push import contact, randomize, schedule
from mjx_push import experiments as exps
from mjx_push.engine import batch
from mjx_push.reproduce.config import ReproduceConfig
from mjx_push.scenario import Sheet
from mjx_push.scenes import catalog

#: Trials per randomisation shard (the unit of parallel set-up and of seeding).
SHARD_TRIALS = 64


#: Set-up runs in worker processes from this many trials up: a worker costs seconds before its first trial
#: (spawn, imports, its JAX compiles) and a trial about a millisecond (``benchmarks/setup_time.py``).
PARALLEL_SETUP_MIN_TRIALS = 5000


@dataclasses.dataclass(frozen=True)
class UnitPlan:
    """One (experiment, object): its trial specs and cells (an :class:`exps.Batch`)."""

    batch: exps.Batch

    @property
    def experiment(self) -> str:
        return self.batch.experiment

    @property
    def object(self) -> str:
        return self.batch.object

    def __len__(self) -> int:
        return len(self.batch.specs)


def plan_units(cfg: ReproduceConfig) -> list[UnitPlan]:
    batches: list[exps.Batch] = []
    for e in cfg.experiments:
        if e == "exp1":
            batches += exps.exp1(cfg.trials, offsets=cfg.exp1_offsets, angles=cfg.exp1_angles)
        elif e == "exp2":
            batches += exps.exp2(cfg.trials, objects=cfg.exp2_objects, surfaces=cfg.exp2_surfaces)
        elif e == "exp3":
            batches += exps.exp3(cfg.exp3_trials or cfg.trials, seed=cfg.seed, objects=cfg.exp3_objects)
        elif e == "map":
            batches += exps.robustness_map(*cfg.map_grid, surface=cfg.map_surface)
    return [UnitPlan(b) for b in batches]


def group_by_object(units: list[UnitPlan]) -> dict[str, list[UnitPlan]]:
    groups: dict[str, list[UnitPlan]] = {}
    for u in units:
        groups.setdefault(u.object, []).append(u)
    return groups


def _start_name(start_w) -> str:
    for name, pose in exps.STARTS_W.items():
        if tuple(float(v) for v in start_w) == tuple(float(v) for v in pose):
            return name
    return "custom"


def trial_columns(plan: UnitPlan, perception: str, sheet: Sheet = Sheet()) -> dict:
    """The nominal set-up of every trial of ``plan`` (before jitter) as report columns."""
    specs = plan.batch.specs
    yaw = [s.placement.mode == "yaw" for s in specs]
    n = len(specs)
    return {
        "experiment": np.array([plan.experiment] * len(specs)),
        "perception": np.array([perception] * len(specs)),
        "object": np.array([plan.object] * len(specs)),
        "surface": np.array([s.surface for s in specs]),
        "start": np.array([_start_name(s.start_w) for s in specs]),
        "placement": np.array([s.placement.mode for s in specs]),
        "offset_mm": np.array([s.placement.offset_mm for s in specs], np.float64),
        "angle_deg": np.array(
            [0.0 if y else s.placement.angle_deg for s, y in zip(specs, yaw, strict=True)], np.float64
        ),
        "yaw_deg": np.array(
            [s.placement.angle_deg if y else np.nan for s, y in zip(specs, yaw, strict=True)], np.float64
        ),
        "trial": np.arange(len(specs)),
        "sheet_length_mm": np.full(n, sheet.length_mm, np.float64),
        "sheet_rise_mm": np.full(n, sheet.rise_mm, np.float64),
    }


def shard_seed(seed: int, experiment: str, obj: str, shard: int) -> int:
    """The seed of shard ``shard`` of (experiment, object)."""
    ss = np.random.SeedSequence([seed, zlib.crc32(experiment.encode()), zlib.crc32(obj.encode()), shard])
    return int(ss.generate_state(1)[0])


def unit_gains(plan: UnitPlan, cfg: ReproduceConfig | None = None) -> dict:
    """``{surface: gains dict}`` for the surfaces of ``plan``'s trials (``cfg`` None: Table 1's gains)."""
    surfaces = sorted({s.surface for s in plan.batch.specs})
    if cfg is None:
        return {s: exps.gains_for(plan.experiment).to_dict() for s in surfaces}
    return {s: cfg.gains_for(plan.experiment, s).to_dict() for s in surfaces}


def setup_tasks(plan: UnitPlan, seed: int, cfg: ReproduceConfig | None = None) -> list[tuple]:
    """Picklable draw tasks ``(object, specs, {surface: gains dict}, randomization, seed, sheet)``, one per shard of
    ``plan``."""
    gains = unit_gains(plan, cfg)
    rand = exps.randomization_for(plan.experiment)
    specs = plan.batch.specs
    sheet = Sheet() if cfg is None else cfg.sheet
    return [
        (
            plan.object,
            specs[k : k + SHARD_TRIALS],
            gains,
            rand,
            shard_seed(seed, plan.experiment, plan.object, i),
            sheet,
        )
        for i, k in enumerate(range(0, len(specs), SHARD_TRIALS))
    ]


@functools.cache
def _placement_scene(name: str):
    """What :func:`randomize.draw_params` needs of a scene (the object and its prism set): no MJCF, no device model."""
    obj = catalog.BUILTIN_OBJECTS[name]
    return types.SimpleNamespace(object=obj, prisms=contact.prism_set(obj.parts))


def draw_task(task):
    """One shard's :class:`trial.TrialParams`, as NumPy arrays (on the CPU, wherever it runs)."""
    name, specs, gains, rand, seed, sheet = task
    with _on_cpu():
        by_surface = {s: schedule.controller_from_dict(g) for s, g in gains.items()}
        p = randomize.draw_params(
            _placement_scene(name), specs, by_surface[specs[0].surface], rand, seed, surfaces=sheet.surfaces()
        )
        first = next(iter(gains.values()))
        if any(g != first for g in gains.values()):  # the surfaces' gain sets differ: each trial's own row
            p = p.replace(gains=jax.tree.map(lambda *xs: jax.numpy.stack(xs), *[by_surface[s.surface] for s in specs]))
        return jax.tree.map(np.asarray, p)


@contextlib.contextmanager
def _on_cpu():
    """Run eager set-up JAX ops on the host CPU (an accelerator would pay a dispatch per tiny op)."""
    try:
        dev = jax.devices("cpu")[0]
    except RuntimeError:
        dev = None
    if dev is None:
        yield
    else:
        with jax.default_device(dev):
            yield


@contextlib.contextmanager
def spawning_on_cpu():
    """Processes spawned inside see ``JAX_PLATFORMS=cpu``: they must not claim the accelerator."""
    old = os.environ.get("JAX_PLATFORMS")
    os.environ["JAX_PLATFORMS"] = "cpu"
    try:
        yield
    finally:
        if old is None:
            os.environ.pop("JAX_PLATFORMS", None)
        else:
            os.environ["JAX_PLATFORMS"] = old


def worker_init():
    """A set-up or figure worker process: JAX on the CPU, MJX's import warnings quiet."""
    jax.config.update("jax_platforms", "cpu")
    logging.getLogger("absl").setLevel(logging.ERROR)


def draw_all(tasks: list, workers: int, progress: bool) -> list:
    """Run the draw ``tasks`` in order, in ``workers`` processes (1: here)."""
    bar = tqdm(total=sum(len(t[1]) for t in tasks), desc="set-up", unit="trial", disable=not progress, leave=False)
    out = []
    if workers <= 1:
        for t in tasks:
            out.append(draw_task(t))
            bar.update(len(t[1]))
    else:
        with spawning_on_cpu(), mp.get_context("spawn").Pool(workers, initializer=worker_init) as pool:
            for t, p in zip(tasks, pool.imap(draw_task, tasks), strict=True):
                out.append(p)
                bar.update(len(t[1]))
    bar.close()
    return out


def set_up(cfg: ReproduceConfig, plans: list[UnitPlan], progress: bool):
    """Every trial's randomised inputs, per plan (``id(plan) -> TrialParams``), and the process count used."""
    n_total = sum(len(p) for p in plans)
    workers = cfg.workers or (1 if n_total < PARALLEL_SETUP_MIN_TRIALS else max(1, min(16, (os.cpu_count() or 2) - 1)))
    tasks, owners = [], []
    for p in plans:
        for t in setup_tasks(p, cfg.seed, cfg):
            tasks.append(t)
            owners.append(p)
    shards = draw_all(tasks, workers, progress)
    return {
        id(p): batch.concat_trees([s for s, o in zip(shards, owners, strict=True) if o is p]) for p in plans
    }, workers
