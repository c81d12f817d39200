"""``mjx-push reproduce``: the paper's Experiments 1-3 and a robustness map as vmapped MJX batches, with a report.

    mjx-push reproduce [--experiment 1 2 3 map | all] [--perception oracle|cnn] [--trials N] [--quick]
                       [--seed S] --out DIR

Experiment 1: the blue square on planar foam from start 1, contact offsets
(-30 .. 30 mm) x angles (-20, 0, 20 deg) x N trials. Experiment 2: five prisms x
three starts x three surfaces x N, an external corner centred on the tip.
Experiment 3: five irregular objects x N random orientations, start 2, planar,
beta servo gains zeroed as in the paper. ``map``: Experiment 1's push over a
dense grid of contact offsets x angles (41 x 41), one trial a point. The cells
are :mod:`mjx_push.experiments`' lists.

How it runs: every trial of every requested experiment is set up first (object
placement on the host, in worker processes for big runs); then the trials are
grouped by object, since the object fixes the compiled program (one
:class:`~mjx_push.trial.TrialConfig`, so one compile per object: Experiment 1,
the blue square of Experiment 2 and the map share one), and each group runs as
one vmapped batch in fixed-size chunks, or, where its trials do not all fit side by side, through a pool of
slots that starts the next trial as soon as one ends (:mod:`mjx_push.pool`; ``--pool-slots``), with a
progress bar. While a group runs,
the next groups compile in background threads. Each finished (experiment,
object) is saved at once under ``DIR/raw/``; the report (``report.md``,
``results.json``, CSVs, PNGs; :mod:`mjx_push.report`, :mod:`mjx_push.figures`)
is rendered from everything in ``DIR/raw/``, so runs of different experiments
into one folder add up, and ``--report-only`` re-renders it.

Seeds: ``--seed S`` draws Experiment 3's orientations from
``numpy.random.default_rng(S)``, and every trial's randomisation (friction,
mass, centre of mass, placement jitter, perception noise) in shards of
:data:`SHARD_TRIALS` trials, shard ``k`` of (experiment, object) from
``SeedSequence([S, crc32(experiment), crc32(object), k])``: results do not
depend on the number of worker processes, chunks or devices.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import contextlib
import dataclasses
import functools
import math
import os
import shlex
import sys
import tarfile
import time
import types
import zlib
from pathlib import Path

import numpy as np

from mjx_push import experiments as exps
from mjx_push import determinism, report, schedule
from mjx_push.scenario import Physics, Sheet, parse_sheet
from mjx_push.scenes import objects as scene_objects
from mjx_push.scenes import surfaces as scene_surfaces

EXPERIMENT_ARGS = {"1": "exp1", "2": "exp2", "3": "exp3", "map": "map"}
PERCEPTIONS = ("oracle", "cnn")
#: Trials per randomisation shard (the unit of parallel set-up and of seeding).
SHARD_TRIALS = 64
#: What ``--quick`` changes (each still overridable by its own flag): a CPU-sized run that writes every table
#: and figure. Experiment 2 on the blue square only and Experiment 3 on the Rubik's cube only keep it to two
#: compiled programs (the blue square's is shared with Experiment 1 and the map).
QUICK = {"trials": 1, "exp3_trials": 3, "max_moves": 200, "exp2_objects": ("blue_square",),
         "exp3_objects": ("rubiks_cube",), "map_grid": (5, 5)}
FULL = {"trials": 10, "exp3_trials": None, "max_moves": 300, "exp2_objects": scene_objects.PRISM_OBJECTS,
        "exp3_objects": scene_objects.IRREGULAR_OBJECTS, "map_grid": (41, 41)}
#: Pool moves between host checks: a run ends at most this many moves after its last trial (each move of a
#: 710-trial union batch costs ~0.15-0.27 s on an H100; a check costs a host round trip).
POOL_CHUNK_MOVES = 10
#: Limits of Experiment 1's placements: the blue square's face is 80 mm wide (the tip must meet it).
EXP1_MAX_OFFSET_MM = 35.0
EXP1_MAX_ANGLE_DEG = 45.0
#: Set-up runs in worker processes from this many trials up. A trial costs ~1 ms to draw, a worker ~3.5 s before
#: its first one (spawn, imports, its JAX compiles): below this a pool only adds time (2026-12-22, 2-core VM: the 710
#: trials of Experiments 1-3 2.3 s here, 4.5 s in 2 workers; with the map, 2391 trials, 4.3 s and 10.2 s).
PARALLEL_SETUP_MIN_TRIALS = 5000


class ReproduceError(ValueError):
    """Invalid ``mjx-push reproduce`` settings; the message names the option and the allowed values."""


@dataclasses.dataclass(frozen=True)
class ReproduceConfig:
    """Everything one ``mjx-push reproduce`` call does (validated on construction)."""

    out: Path
    experiments: tuple[str, ...] = exps.EXPERIMENTS
    perception: str = "oracle"
    trials: int = FULL["trials"]
    #: Random orientations per Experiment 3 object (``None``: ``trials``).
    exp3_trials: int | None = None
    quick: bool = False
    seed: int = 0
    max_moves: int = FULL["max_moves"]
    #: Experiment 1's contact offsets (mm) and angles (deg).
    exp1_offsets: tuple[float, ...] = exps.EXP1_OFFSETS_MM
    exp1_angles: tuple[float, ...] = exps.EXP1_ANGLES_DEG
    exp2_objects: tuple[str, ...] = FULL["exp2_objects"]
    exp3_objects: tuple[str, ...] = FULL["exp3_objects"]
    #: Experiment 2's surfaces (a subset of planar, convex, concave).
    exp2_surfaces: tuple[str, ...] = exps.SURFACES
    map_grid: tuple[int, int] = FULL["map_grid"]
    #: The map pushes Experiment 1's blue square (its 80 mm face takes the +-30 mm offsets) on this surface.
    map_surface: str = "planar"
    #: Trials per jitted call (``None``: balanced chunks of at most 32 on a CPU, 4096 on an accelerator,
    #: 512 there with the CNN in the loop).
    chunk: int | None = None
    #: Slots of the refilling trial pool (:mod:`mjx_push.pool`): 0 runs fixed batches of ``chunk`` trials,
    #: ``None`` chooses per object (:func:`pool_slots`).
    pool_slots: int | None = None
    #: Run every object's trials in one compiled program (a union scene, :mod:`mjx_push.scenes.union`) instead
    #: of one program per object: one compile and, on an accelerator, one batch where the objects' batches would
    #: run one after the other.
    one_program: bool = False
    #: The MJX model's speed settings (default: the ones every figure in the docs used). A timestep other than
    #: 5 ms rescales each move's physics steps so that the motion lasts as long (``trial.for_timestep``).
    physics: Physics = Physics()
    #: Set-up worker processes (``None``: 1 below :data:`PARALLEL_SETUP_MIN_TRIALS` trials, else the CPUs, at most 16).
    workers: int | None = None
    #: Background threads compiling the next objects' programs (0: compile on first call, sharing jit's cache;
    #: ``None``: :func:`default_compile_workers`).
    compile_workers: int | None = None
    #: Stop starting new object batches after this many seconds (the report lists what was skipped).
    time_limit_s: float | None = None
    archive: Path | None = None
    report_only: bool = False
    fresh: bool = False
    notes: Path | None = None
    progress: bool = True
    #: Gains files instead of ``Gains.paper()``: ``(key, path)`` pairs, key ``all`` or a surface (a surface's
    #: own file wins over ``all``); Experiment 3 still zeroes the beta servo's kp and ki, as the paper does.
    gains: tuple[tuple[str, Path], ...] = ()
    #: The foam sheet bent for the curved surfaces (default: the calibrated length, the paper's rise).
    sheet: Sheet = Sheet()

    def _check_gains(self):
        pairs = []
        for k, v in self.gains:
            pairs += tuned_gains_in(Path(v), k) if Path(v).is_dir() else [(k, Path(v))]
        object.__setattr__(self, "gains", tuple(pairs))
        object.__setattr__(self, "_gain_sets", _check_gains_files(self.gains))  # loaded once, not a field

    @property
    def scheduled(self) -> bool:
        """Whether a gains file is a schedule: then every trial runs the schedule's controller step, and plain
        gain sets run as constant schedules (``ScheduledGains.constant``, the same trial)."""
        return any(schedule.is_scheduled(g) for g in self._gain_sets.values())

    def gains_for(self, experiment: str, surface: str):
        """The gains of one trial: the surface's file, else the ``all`` file, else Table 1's (per experiment)."""
        sets = self._gain_sets
        g = exps.gains_for(experiment, sets.get(surface, sets.get("all")))
        if self.scheduled:
            g = schedule.as_scheduled(g)
        return g

    def step_fn(self):
        """The controller step of every trial (``control.step``, or the schedule's when :attr:`scheduled`)."""
        from mjx_push import control

        return schedule.scheduled_step if self.scheduled else control.step

    def __post_init__(self):
        object.__setattr__(self, "out", Path(self.out))
        self._check_gains()
        allowed = list(exps.EXPERIMENTS)
        if not self.experiments or any(e not in allowed for e in self.experiments):
            raise ReproduceError(f"experiment: {list(self.experiments)!r} must be a non-empty subset of {allowed}")
        if self.perception not in PERCEPTIONS:
            raise ReproduceError(f"perception: {self.perception!r} is not one of {list(PERCEPTIONS)}")
        _int_in("trials", self.trials, 1, 100_000)
        if self.exp3_trials is not None:
            _int_in("exp3_trials", self.exp3_trials, 1, 100_000)
        _int_in("seed", self.seed, 0, 2**32 - 1)
        _int_in("max_moves", self.max_moves, 1, 100_000)
        for field, lim in (("exp1_offsets", EXP1_MAX_OFFSET_MM), ("exp1_angles", EXP1_MAX_ANGLE_DEG)):
            vals = getattr(self, field)
            bad = [v for v in vals if isinstance(v, bool) or not isinstance(v, (int, float)) or not abs(v) <= lim]
            if not vals or bad:
                raise ReproduceError(f"{field}: expected one or more numbers in [-{lim:g}, {lim:g}], "
                                     f"got {list(vals)!r}")
        if len(self.map_grid) != 2:
            raise ReproduceError(f"map_grid: expected (n_offsets, n_angles), got {self.map_grid!r}")
        for v in self.map_grid:
            _int_in("map_grid", v, 1, 201)
        if not isinstance(self.sheet, Sheet):
            raise ReproduceError(f"sheet: expected a scenario.Sheet, got {self.sheet!r}")
        parse_sheet(dataclasses.asdict(self.sheet), "sheet", ReproduceError)
        if self.map_surface not in scene_surfaces.SURFACE_KINDS:
            raise ReproduceError(f"map_surface: {self.map_surface!r} is not one of "
                                 f"{list(scene_surfaces.SURFACE_KINDS)}")
        for field, allowed_objs, e in (("exp2_objects", scene_objects.PRISM_OBJECTS, "exp2"),
                                       ("exp3_objects", scene_objects.IRREGULAR_OBJECTS, "exp3")):
            objs = getattr(self, field)
            bad = [o for o in objs if o not in allowed_objs]
            if bad:
                raise ReproduceError(f"{field}: {bad} not allowed; allowed: {list(allowed_objs)}")
            if e in self.experiments and not objs:
                raise ReproduceError(f"objects: none of the chosen objects is in {EXPERIMENT_NAMES[e]}; "
                                     f"its objects: {list(allowed_objs)}")
        if not self.exp2_surfaces or any(v not in exps.SURFACES for v in self.exp2_surfaces):
            raise ReproduceError(f"surfaces: {list(self.exp2_surfaces)!r} must be a non-empty subset of "
                                 f"{list(exps.SURFACES)}")
        if self.chunk is not None:
            _int_in("chunk", self.chunk, 1, 1_000_000)
        if self.pool_slots is not None:
            _int_in("pool_slots", self.pool_slots, 0, 1_000_000)
        if self.chunk is not None and self.pool_slots:
            raise ReproduceError(f"chunk: sets fixed batches and cannot go with pool_slots={self.pool_slots}; "
                                 "give one of them (pool_slots 0 for fixed batches)")
        if not isinstance(self.physics, Physics):
            raise ReproduceError(f"physics: expected a scenario.Physics, got {self.physics!r}")
        dt = self.physics.timestep_s
        if isinstance(dt, bool) or not isinstance(dt, (int, float)) or not 0.0005 <= dt <= 0.02:
            raise ReproduceError(f"timestep: must be between 0.5 and 20 ms, got {dt * 1000 if isinstance(dt, (int, float)) else dt!r} ms")
        _int_in("solver iterations", self.physics.iterations, 1, 100)
        _int_in("solver line-search iterations", self.physics.ls_iterations, 1, 100)
        if self.workers is not None:
            _int_in("workers", self.workers, 1, 1024)
        if self.compile_workers is not None:
            _int_in("compile_workers", self.compile_workers, 0, 64)
        t = self.time_limit_s
        if t is not None and (isinstance(t, bool) or not isinstance(t, (int, float)) or not t > 0):
            raise ReproduceError(f"time_limit_s: must be a number > 0, got {self.time_limit_s!r}")
        if self.archive is not None and not str(self.archive).endswith((".tar.gz", ".tgz")):
            raise ReproduceError(f"archive: must end in .tar.gz or .tgz, got {str(self.archive)!r}")
        if self.notes is not None and not Path(self.notes).is_file():
            raise ReproduceError(f"notes: file not found: {self.notes}")
        if self.out.exists() and not self.out.is_dir():
            raise ReproduceError(f"out: {self.out} exists and is not a folder")
        if self.report_only and not list((self.out / "raw").glob("*.npz")):
            raise ReproduceError(f"report_only: no saved results in {self.out / 'raw'}; run the experiments first")

    @property
    def raw_dir(self) -> Path:
        return self.out / "raw"


EXPERIMENT_NAMES = {"exp1": "Experiment 1", "exp2": "Experiment 2", "exp3": "Experiment 3", "map": "the robustness map"}


def _check_gains_files(pairs) -> dict:
    """``{key: Gains or ScheduledGains}`` of the ``gains`` pairs; a ReproduceError names the key, the file and
    what is wrong."""
    allowed = ("all",) + exps.SURFACES
    keys = [key for key, _ in pairs]
    for i, key in enumerate(keys):
        if key not in allowed:
            raise ReproduceError(f"gains: key {key!r} is not one of {list(allowed)} (use FILE or SURFACE=FILE)")
        if key in keys[:i]:
            raise ReproduceError(f"gains: {key!r} given twice")
    out = {}
    for key, path in pairs:
        try:
            out[key] = schedule.load_controller(path)
        except (OSError, ValueError, TypeError) as e:
            raise ReproduceError(f"gains: {key}={path}: {e}") from None
    return out


def tuned_gains_in(folder: Path, key: str = "all") -> list[tuple[str, Path]]:
    """The gains files of a ``mjx-push tune`` output folder as ``(key, path)`` pairs: ``tuned_gains.json`` or
    ``tuned_schedule.json`` (every surface) and ``tuned_gains_<surface>.json`` or ``tuned_schedule_<surface>.json``
    (one set per surface)."""
    if key != "all":
        raise ReproduceError(f"gains: {key}={folder} is a folder; a folder gives every surface, so pass it alone")
    found = []
    for k, suffix in [("all", "")] + [(s, f"_{s}") for s in exps.SURFACES]:
        files = [folder / f"tuned_{kind}{suffix}.json" for kind in ("gains", "schedule")]
        files = [f for f in files if f.is_file()]
        if len(files) > 1:
            raise ReproduceError(f"gains: folder {folder} has both {files[0].name} and {files[1].name}; "
                                 "pass the one to run as FILE or SURFACE=FILE")
        found += [(k, f) for f in files]
    if not found:
        raise ReproduceError(f"gains: folder {folder} has no tuned_gains.json, tuned_schedule.json or their "
                             f"_<surface> forms (surfaces {list(exps.SURFACES)})")
    return found


def parse_gains_args(values) -> tuple[tuple[str, Path], ...]:
    """``--gains FILE`` or ``--gains SURFACE=FILE ...`` as ``(key, path)`` pairs (``FILE`` alone: key ``all``)."""
    pairs = []
    for v in values or ():
        key, sep, path = str(v).partition("=")
        pairs.append((key, Path(path)) if sep else ("all", Path(v)))
    return tuple(pairs)


def _int_in(field, v, lo, hi):
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
        raise ReproduceError(f"{field}: expected an integer, got {v!r}")
    if not lo <= v <= hi:
        raise ReproduceError(f"{field}: must be in [{lo}, {hi}], got {v}")


# --- command line ---------------------------------------------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="mjx-push reproduce",
        description="Reproduce the paper's Experiments 1-3 (and a robustness map) as vmapped MJX batches; "
                    "write DIR/report.md, results.json, CSVs and figures.",
    )
    p.add_argument("--out", required=True, help="output folder (earlier results of other experiments in it are kept)")
    p.add_argument("--experiment", nargs="+", default=["all"], choices=[*EXPERIMENT_ARGS, "all"],
                   help="which experiments (default: all = 1 2 3 map)")
    p.add_argument("--perception", default="oracle", choices=PERCEPTIONS,
                   help="oracle: true contact pose + the paper's CNN error; cnn: rendered image -> shipped CNN")
    p.add_argument("--trials", type=int, default=None, help=f"trials per cell (default {FULL['trials']}; "
                   f"quick {QUICK['trials']}); the map has one trial per grid point")
    p.add_argument("--quick", action="store_true",
                   help="CPU-sized run: 1 trial per cell (3 orientations in Experiment 3), 200 moves, Experiment 2 on "
                        "the blue square, Experiment 3 on the Rubik's cube, a 5 x 5 map; every table and figure is "
                        "still written")
    p.add_argument("--seed", type=int, default=0, help="seed of every random draw (default 0)")
    p.add_argument("--max-moves", type=int, default=None,
                   help=f"move budget of every trial (default {FULL['max_moves']}; quick {QUICK['max_moves']})")
    p.add_argument("--offsets", nargs="+", type=float, default=None, metavar="MM",
                   help="Experiment 1's contact offsets (default -30 -20 -10 0 10 20 30)")
    p.add_argument("--angles", nargs="+", type=float, default=None, metavar="DEG",
                   help="Experiment 1's contact angles (default -20 0 20)")
    p.add_argument("--objects", nargs="+", default=None,
                   help="restrict Experiments 2 and 3 to these objects (prisms for 2, irregular objects for 3)")
    p.add_argument("--surfaces", nargs="+", default=None,
                   help=f"restrict Experiment 2 to these surfaces (default all: {' '.join(exps.SURFACES)})")
    p.add_argument("--map-grid", default=None,
                   help="robustness map points: N or NxM (offsets x angles; default 41x41, quick 5x5)")
    p.add_argument("--map-surface", default="planar",
                   help="robustness map surface (default planar; the object is Experiment 1's blue square)")
    p.add_argument("--chunk", type=int, default=None,
                   help="exactly this many trials per jitted call (default: balanced, <= 32 on CPU, <= 4096 on GPU)")
    p.add_argument("--pool-slots", type=int, default=None, metavar="N",
                   help="run each object's trials through a pool of N slots that refills a slot when its trial "
                        "ends (0: fixed batches; default: a pool on CPU, and on GPU where the trials exceed one "
                        "batch)")
    p.add_argument("--one-program", action="store_true",
                   help="all objects in one compiled program (a union scene) instead of one per object: one "
                        "compile, and on a GPU one batch where per-object batches would queue")
    p.add_argument("--timestep-ms", type=float, default=Physics.timestep_s * 1000, metavar="MS",
                   help="physics timestep (default 5); each move keeps its duration, so 10 halves the physics steps "
                        "(faster, less accurate: benchmarks/RESULTS.md)")
    p.add_argument("--solver-iterations", type=int, nargs=2, default=(Physics.iterations, Physics.ls_iterations),
                   metavar=("ITER", "LS"), help=f"Newton iterations and line-search iterations (default "
                                                f"{Physics.iterations} {Physics.ls_iterations})")
    p.add_argument("--workers", type=int, default=None, help="set-up worker processes (default: auto)")
    p.add_argument("--compile-workers", type=int, default=None,
                   help="threads compiling the next objects while one runs (default: 1 on CPU, 4 on one GPU, 0 on "
                        "several; 0: compile on first call)")
    p.add_argument("--time-limit", type=float, default=None, metavar="SECONDS",
                   help="start no new object batch after this many seconds; the report lists what was skipped")
    p.add_argument("--archive", default=None, help="also pack DIR into this .tar.gz at the end (for $OUT)")
    p.add_argument("--report-only", action="store_true", help="re-render the report from DIR/raw, simulate nothing")
    p.add_argument("--fresh", action="store_true", help="delete earlier results in DIR/raw first")
    p.add_argument("--notes", default=None, help="hand-written analysis to include (default: DIR/notes.md if present)")
    p.add_argument("--gains", nargs="+", default=None, metavar="[SURFACE=]FILE",
                   help="gains files instead of Table 1's: FILE for every surface, SURFACE=FILE (planar, convex, "
                        "concave) per surface, or a `mjx-push tune` output folder (its tuned_gains*.json); "
                        "Experiment 3 still zeroes the beta servo")
    p.add_argument("--sheet-length", type=float, default=Sheet.length_mm, metavar="MM",
                   help=f"length of the foam sheet bent for the curved surfaces (default {Sheet.length_mm:g}: "
                        "calibrated, docs/reproduce.md)")
    p.add_argument("--sheet-rise", type=float, default=Sheet.rise_mm, metavar="MM",
                   help=f"rise of the bent sheet (default {Sheet.rise_mm:g}: the paper's)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    return p


def parse_map_grid(s: str) -> tuple[int, int]:
    parts = str(s).lower().split("x")
    try:
        vals = [int(v) for v in parts]
    except ValueError:
        raise ReproduceError(f"map_grid: expected N or NxM (integers), got {s!r}") from None
    if len(vals) == 1:
        vals = vals * 2
    if len(vals) != 2:
        raise ReproduceError(f"map_grid: expected N or NxM, got {s!r}")
    return vals[0], vals[1]


def config_from_args(args: argparse.Namespace) -> ReproduceConfig:
    """Resolve the defaults (full or ``--quick``) and validate."""
    base = QUICK if args.quick else FULL
    chosen = list(exps.EXPERIMENTS) if "all" in args.experiment else \
        [e for e in exps.EXPERIMENTS if e in {EXPERIMENT_ARGS[a] for a in args.experiment}]
    exp2_objects, exp3_objects = base["exp2_objects"], base["exp3_objects"]
    if args.objects is not None:
        known = set(scene_objects.PRISM_OBJECTS) | set(scene_objects.IRREGULAR_OBJECTS)
        bad = [o for o in args.objects if o not in known]
        if bad:
            raise ReproduceError(f"objects: {bad} not allowed; allowed: prisms {list(scene_objects.PRISM_OBJECTS)}, "
                                 f"irregular objects {list(scene_objects.IRREGULAR_OBJECTS)}")
        exp2_objects = tuple(o for o in args.objects if o in scene_objects.PRISM_OBJECTS)
        exp3_objects = tuple(o for o in args.objects if o in scene_objects.IRREGULAR_OBJECTS)
    notes = args.notes
    if notes is None and (Path(args.out) / "notes.md").is_file():
        notes = Path(args.out) / "notes.md"
    return ReproduceConfig(
        out=Path(args.out),
        experiments=tuple(chosen),
        perception=args.perception,
        trials=base["trials"] if args.trials is None else args.trials,
        exp3_trials=base["exp3_trials"] if args.trials is None else None,
        quick=bool(args.quick),
        seed=args.seed,
        max_moves=base["max_moves"] if args.max_moves is None else args.max_moves,
        exp1_offsets=exps.EXP1_OFFSETS_MM if args.offsets is None else tuple(args.offsets),
        exp1_angles=exps.EXP1_ANGLES_DEG if args.angles is None else tuple(args.angles),
        exp2_objects=exp2_objects,
        exp3_objects=exp3_objects,
        exp2_surfaces=exps.SURFACES if args.surfaces is None else tuple(args.surfaces),
        map_grid=base["map_grid"] if args.map_grid is None else parse_map_grid(args.map_grid),
        map_surface=args.map_surface,
        chunk=args.chunk,
        pool_slots=args.pool_slots,
        one_program=bool(args.one_program),
        physics=dataclasses.replace(Physics(), timestep_s=args.timestep_ms / 1000.0,
                                    iterations=args.solver_iterations[0], ls_iterations=args.solver_iterations[1]),
        workers=args.workers,
        compile_workers=args.compile_workers,
        time_limit_s=args.time_limit,
        archive=None if args.archive is None else Path(args.archive),
        report_only=bool(args.report_only),
        fresh=bool(args.fresh),
        notes=None if notes is None else Path(notes),
        progress=not args.no_progress,
        gains=parse_gains_args(args.gains),
        sheet=parse_sheet({"length_mm": args.sheet_length, "rise_mm": args.sheet_rise}, "sheet", ReproduceError),
    )


def main(argv=None) -> int:
    parser = build_parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parser.parse_args(argv)
    try:
        cfg = config_from_args(args)
    except ReproduceError as e:
        parser.error(str(e))
    run(cfg, command="mjx-push reproduce " + shlex.join(argv))
    return 0


# --- the plan -------------------------------------------------------------------------------------------------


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
        "angle_deg": np.array([0.0 if y else s.placement.angle_deg for s, y in zip(specs, yaw)], np.float64),
        "yaw_deg": np.array([s.placement.angle_deg if y else np.nan for s, y in zip(specs, yaw)], np.float64),
        "trial": np.arange(len(specs)),
        "sheet_length_mm": np.full(n, sheet.length_mm, np.float64),
        "sheet_rise_mm": np.full(n, sheet.rise_mm, np.float64),
    }


# --- set-up: placement and randomisation ----------------------------------------------------------------------


def shard_seed(seed: int, experiment: str, obj: str, shard: int) -> int:
    """The seed of shard ``shard`` of (experiment, object)."""
    ss = np.random.SeedSequence([seed, zlib.crc32(experiment.encode()), zlib.crc32(obj.encode()), shard])
    return int(ss.generate_state(1)[0])


def unit_gains(plan: UnitPlan, cfg: "ReproduceConfig | None" = None) -> dict:
    """``{surface: gains dict}`` for the surfaces of ``plan``'s trials (``cfg`` None: Table 1's gains)."""
    surfaces = sorted({s.surface for s in plan.batch.specs})
    if cfg is None:
        return {s: exps.gains_for(plan.experiment).to_dict() for s in surfaces}
    return {s: cfg.gains_for(plan.experiment, s).to_dict() for s in surfaces}


def setup_tasks(plan: UnitPlan, seed: int, cfg: "ReproduceConfig | None" = None) -> list[tuple]:
    """Picklable draw tasks ``(object, specs, {surface: gains dict}, randomization, seed, sheet)``, one per shard of
    ``plan``."""
    gains = unit_gains(plan, cfg)
    rand = exps.randomization_for(plan.experiment)
    specs = plan.batch.specs
    sheet = Sheet() if cfg is None else cfg.sheet
    return [(plan.object, specs[k:k + SHARD_TRIALS], gains, rand, shard_seed(seed, plan.experiment, plan.object, i),
             sheet) for i, k in enumerate(range(0, len(specs), SHARD_TRIALS))]


@functools.lru_cache(maxsize=None)
def _placement_scene(name: str):
    """What :func:`runner.draw_params` needs of a scene (the object and its prism set): no MJCF, no device model."""
    from mjx_push import contact

    obj = scene_objects.BUILTIN_OBJECTS[name]
    return types.SimpleNamespace(object=obj, prisms=contact.prism_set(obj.parts))


def draw_task(task):
    """One shard's :class:`trial.TrialParams`, as NumPy arrays (on the CPU, wherever it runs)."""
    import jax

    from mjx_push import runner

    name, specs, gains, rand, seed, sheet = task
    with _on_cpu():
        by_surface = {s: schedule.controller_from_dict(g) for s, g in gains.items()}
        p = runner.draw_params(_placement_scene(name), specs, by_surface[specs[0].surface], rand, seed,
                               surfaces=sheet.surfaces())
        first = next(iter(gains.values()))
        if any(g != first for g in gains.values()):  # the surfaces' gain sets differ: each trial's own row
            p = p.replace(gains=jax.tree.map(lambda *xs: jax.numpy.stack(xs), *[by_surface[s.surface] for s in specs]))
        return jax.tree.map(np.asarray, p)


@contextlib.contextmanager
def _on_cpu():
    """Run eager set-up JAX ops on the host CPU (an accelerator would pay a dispatch per tiny op)."""
    import jax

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
def _spawning_on_cpu():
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


class _FigureProcesses:
    """Processes that draw the report's figures side by side, started (and their imports done) while the
    trials run; a large run only (:data:`FIGURE_PROCESSES_MIN_TRIALS`), with CPUs to spare."""

    def __init__(self):
        self.executor = None

    def start(self, n_trials: int) -> None:
        if (self.executor is not None or n_trials < FIGURE_PROCESSES_MIN_TRIALS
                or (os.cpu_count() or 1) < FIGURE_PROCESSES_MIN_CPUS):
            return
        import multiprocessing as mp

        with _spawning_on_cpu():
            self.executor = cf.ProcessPoolExecutor(FIGURE_PROCESSES, mp_context=mp.get_context("spawn"),
                                                   initializer=_figure_worker_init)
            for _ in range(FIGURE_PROCESSES):  # spawns each process now, not when the report starts
                self.executor.submit(time.sleep, 0)

    def close(self) -> None:
        if self.executor is not None:
            self.executor.shutdown(wait=True, cancel_futures=True)
            self.executor = None


#: Figure processes (Experiments 1, 2, 3 and the map: at most three are drawn for a run of the paper's experiments).
FIGURE_PROCESSES = 3
#: Runs with fewer trials draw their figures in the main process (a spawned process costs seconds of imports).
FIGURE_PROCESSES_MIN_TRIALS = 300
#: ... and on hosts with fewer CPUs (their cores run the trials or the set-up).
FIGURE_PROCESSES_MIN_CPUS = 4
_FIGURES = _FigureProcesses()


def _figure_worker_init():
    import importlib

    _worker_init()
    importlib.import_module("mjx_push.figures")  # matplotlib and the figure code, before the first figure


def _worker_init():
    import logging

    import jax

    jax.config.update("jax_platforms", "cpu")
    logging.getLogger("absl").setLevel(logging.ERROR)


def draw_all(tasks: list, workers: int, progress: bool) -> list:
    """Run the draw ``tasks`` in order, in ``workers`` processes (1: here)."""
    from tqdm.auto import tqdm

    bar = tqdm(total=sum(len(t[1]) for t in tasks), desc="set-up", unit="trial", disable=not progress, leave=False)
    out = []
    if workers <= 1:
        for t in tasks:
            out.append(draw_task(t))
            bar.update(len(t[1]))
    else:
        import multiprocessing as mp

        with _spawning_on_cpu(), mp.get_context("spawn").Pool(workers, initializer=_worker_init) as pool:
            for t, p in zip(tasks, pool.imap(draw_task, tasks)):
                out.append(p)
                bar.update(len(t[1]))
    bar.close()
    return out


def _take(tree, idx):
    import jax

    return jax.tree.map(lambda x: np.asarray(x)[idx], tree)


# --- compiled programs ----------------------------------------------------------------------------------------


@functools.lru_cache(maxsize=None)
def _scene(name: str, physics: Physics = Physics()):
    from mjx_push import runner

    return runner.build_scene(scene_objects.BUILTIN_OBJECTS[name], physics)


@functools.lru_cache(maxsize=None)
def _union_scene(names: tuple[str, ...], physics: Physics = Physics()):
    from mjx_push import runner

    return runner.build_union_scene([scene_objects.BUILTIN_OBJECTS[n] for n in names], physics)


@functools.lru_cache(maxsize=1)
def _cnn():
    """The shipped CNN's estimator (static) and weights (passed to the batch function)."""
    from mjx_push.tactile import pipeline

    graphdef, state, meta = pipeline.load_default()
    return pipeline.make_estimator(graphdef, meta), state


@functools.lru_cache(maxsize=None)
def _cnn_batch_fn(static, tcfg, step_fn):
    from mjx_push import perception, trial

    return trial.make_batch_fn(static, tcfg, perception.cnn_factory(_cnn()[0]), step_fn=step_fn)


def batch_fn(scene, tcfg, perception: str, step_fn):
    """``(jitted batch function, extra)`` for ``perception`` and the controller step ``step_fn``; cached, so each
    (object, config, step) compiles once."""
    from mjx_push import runner

    if perception == "cnn":
        return _cnn_batch_fn(scene.static, tcfg, step_fn), _cnn()[1]
    return runner._batch_fn(scene.static, tcfg, step_fn), None


@functools.lru_cache(maxsize=None)
def _cnn_factory():
    from mjx_push import perception

    return perception.cnn_factory(_cnn()[0])


def trial_pool(scene, tcfg, perception: str, slots: int, step_fn=None):
    """``(Pool, extra)`` for ``perception`` and the controller step (the pool's jitted programs are cached per pool)."""
    from mjx_push import pool

    factory, extra = (_cnn_factory(), _cnn()[1]) if perception == "cnn" else (None, None)
    return pool.Pool(scene.static, tcfg, slots=slots, chunk_moves=POOL_CHUNK_MOVES, perceive_factory=factory,
                     step_fn=step_fn), extra


def _compile(fn, scene, params_chunk, extra, static=None):
    """AOT-compile a group's program: a batch function for ``params_chunk``'s shape (``static``: what else fixes
    it), or a pool for its trials; both through :mod:`mjx_push.program_store`. Returns ``(callable, programs,
    seconds)``: the store's :class:`~mjx_push.program_store.Program` of each, to confirm before keeping results."""
    from mjx_push import pool, program_store

    t0 = time.perf_counter()
    if isinstance(fn, pool.Pool):
        compiled = fn.compile(scene.mjx_model, scene.prisms, params_chunk, extra)
        return compiled, compiled.programs, time.perf_counter() - t0
    args = (scene.mjx_model, scene.prisms, params_chunk, extra)
    prog = program_store.load_or_compile("mjx_push.reproduce.batch", static, args, lambda: fn.lower(*args))
    prog.start_check()  # a pool starts its checks once its first chunk runs; a batch's runs here
    return prog.compiled, (prog,), time.perf_counter() - t0


def default_compile_workers(backend: str) -> int:
    """Compile threads: 1 on a CPU (its cores run the trials); 4 on one accelerator (the host's cores are idle);
    0 with several devices, so :func:`runner.run_params` can shard each chunk over them (it shards only jitted
    functions, not AOT-compiled ones)."""
    import jax

    if jax.local_device_count() > 1:
        return 0
    return 1 if backend == "cpu" else 4


#: Largest default chunk with the CNN in the loop on an accelerator: the Table 2 network's first
#: convolutions hold (batch, 128, 128, 248) float32 activations, 66.5 GB at 4096 trials (an H100 ran out
#: of memory there, 2026-12-14, benchmarks/RESULTS.md); 512 keeps each under 8.4 GB.
CNN_ACCELERATOR_CHUNK = 512


def chunk_size(n: int, requested: int | None, backend: str, perception: str = "oracle") -> int:
    """Trials per call: exactly ``requested``, else balanced chunks of at most 32 (CPU) or 4096 (accelerator;
    :data:`CNN_ACCELERATOR_CHUNK` with the CNN in the loop)."""
    if requested is not None:
        return requested
    cap = 32 if backend == "cpu" else (CNN_ACCELERATOR_CHUNK if perception == "cnn" else 4096)
    return math.ceil(n / math.ceil(n / cap))


def pool_slots(n: int, requested: int | None, chunk: int | None, backend: str, perception: str = "oracle") -> int:
    """Slots of the trial pool for an object's ``n`` trials, 0 for fixed batches: ``requested``, else none where
    ``chunk`` asks for fixed batches, else :func:`mjx_push.pool.default_slots` with :func:`chunk_size`'s cap."""
    from mjx_push import pool

    if requested is not None:
        return min(requested, n)
    if chunk is not None:
        return 0
    return pool.default_slots(n, backend, CNN_ACCELERATOR_CHUNK if perception == "cnn" else 4096)


# --- running --------------------------------------------------------------------------------------------------


def _log(msg: str) -> None:
    print(f"[reproduce] {msg}", flush=True)


def _device_meta() -> dict:
    import jax

    d = jax.devices()[0]
    return {"device": str(d.device_kind), "backend": jax.default_backend(), "jax": jax.__version__,
            "xla_deterministic_ops": determinism.active()}


def finished_unit(plan: UnitPlan, cfg: ReproduceConfig, res: dict, rec: dict, meta: dict) -> report.Unit:
    """Per-trial columns, diagnostics and (except for the map) trimmed move records of one finished plan."""
    cols = trial_columns(plan, cfg.perception, cfg.sheet)
    cols.update({
        "status": np.asarray(res["status"], np.int64),
        "y_targ_mm": np.asarray(res["y_targ_mm"], np.float64),
        "distance_end_mm": np.asarray(res["distance_mm"], np.float64),
        "moves": np.asarray(res["moves"], np.int64),
        "T_sensor_w": np.asarray(res["T_sensor_w"], np.float32),
        "T_object_w": np.asarray(res["T_object_w"], np.float32),
    })
    cols.update(report.trial_diagnostics(res, rec))
    records = {} if plan.experiment == "map" else {k: np.asarray(rec[k]) for k in report.RECORD_FIELDS}
    return report.Unit(meta, cols, records)


def check_sheet(cfg: ReproduceConfig) -> None:
    """Refuse, before anything runs, to add trials on ``cfg.sheet`` to a folder whose saved results used another
    sheet: one report describes one surface geometry."""
    want = dataclasses.asdict(cfg.sheet)
    for u in report.load_units(cfg.raw_dir):
        had = u.meta.get("sheet")
        if had is not None and had != want:
            raise ReproduceError(f"sheet: {cfg.raw_dir} holds results on a sheet of {had['length_mm']:g} mm rising "
                                 f"{had['rise_mm']:g} mm ({u.meta['experiment']} {u.meta['object']}), this run asks "
                                 f"for {want['length_mm']:g} mm rising {want['rise_mm']:g} mm; pass --fresh or "
                                 "another output folder")


def run(cfg: ReproduceConfig, command: str | None = None) -> dict:
    """Simulate what ``cfg`` asks for, save it under ``cfg.out/raw`` and render the report; returns results.json."""
    t_start = time.perf_counter()
    cfg.out.mkdir(parents=True, exist_ok=True)
    cfg.raw_dir.mkdir(exist_ok=True)
    skipped: list[str] = []
    if cfg.fresh and not cfg.report_only:
        for p in cfg.raw_dir.glob("*.npz"):
            p.unlink()
    elif not cfg.report_only:
        check_sheet(cfg)
    try:
        if not cfg.report_only:
            skipped = simulate(cfg, t_start)
        t_report = time.perf_counter()
        units = report.load_units(cfg.raw_dir)
        notes = Path(cfg.notes).read_text() if cfg.notes else None
        doc = report.write_report(cfg.out, units, notes_text=notes, command=command, skipped=skipped,
                                  figure_executor=_FIGURES.executor)
    finally:
        _FIGURES.close()
    _log(f"wrote {cfg.out}/report.md, results.json, cells.csv, aggregates.csv, trials.csv, "
         f"{', '.join(doc['figures'].values()) or 'no figures'} ({len(units)} result sets, "
         f"{time.perf_counter() - t_report:.1f} s)")
    for a in doc["aggregates"]:
        if a["level"] != "object_surface":
            paper = f" (paper {report.fmt_mm(a['paper_y_targ_mean_mm'], a['paper_y_targ_sd_mm'])})" \
                if a["paper_y_targ_mean_mm"] else ""
            _log(f"  {a['perception']} {a['experiment']} {a['group']}: {a['reached']}/{a['trials']} reached, "
                 f"y_targ {report.fmt_mm(a['y_targ_mean_mm'], a['y_targ_sd_mm'])} mm{paper}")
    if cfg.archive is not None:
        write_archive(cfg.out, cfg.archive)
        _log(f"packed {cfg.out} into {cfg.archive}")
    _log(f"total wall time {time.perf_counter() - t_start:.1f} s")
    return doc


@dataclasses.dataclass
class Group:
    """All trials of one object, across experiments (or of every object, in a union scene): one compiled
    program, one vmapped batch."""

    name: str
    plans: list
    scene: object
    params: object  # TrialParams (NumPy); for fixed batches padded to a multiple of ``chunk`` (last trial repeated)
    n: int
    chunk: int  # trials side by side: the batch chunk, or the pool's slots
    fn: object  # the jitted batch function, or a ``pool.Pool`` when ``pooled``
    extra: object
    pooled: bool = False

    def compile_args(self):
        """What the program compiles for: the shapes of one chunk of a batch, or of every trial of a pool."""
        import jax

        rows = self.n if self.pooled else self.chunk
        return jax.tree.map(lambda x: jax.ShapeDtypeStruct((rows,) + x.shape[1:], x.dtype), self.params)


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
    from mjx_push import runner

    return {id(p): runner.concat_trees([s for s, o in zip(shards, owners) if o is p]) for p in plans}, workers


def plan_groups(cfg: ReproduceConfig, plans: list[UnitPlan], tcfg, backend: str) -> list[Group]:
    """The compiled programs to run, before any trial is drawn: one per object, or one union scene for all
    (``cfg.one_program``); their scenes are built while the trials are drawn (:func:`fill_params` adds those)."""
    by_object = group_by_object(plans)
    if cfg.one_program:
        scene = _union_scene(tuple(by_object), cfg.physics)
        members = [(f"{len(by_object)} objects", [p for ps in by_object.values() for p in ps], scene)]
    else:
        members = [(name, ps, _scene(name, cfg.physics)) for name, ps in by_object.items()]
    groups = []
    for name, ps, scene in members:
        n = sum(len(p) for p in ps)
        slots = pool_slots(n, cfg.pool_slots, cfg.chunk, backend, cfg.perception)
        if slots:
            fn, extra = trial_pool(scene, tcfg, cfg.perception, slots, cfg.step_fn())
            groups.append(Group(name, ps, scene, None, n, slots, fn, extra, pooled=True))
        else:
            fn, extra = batch_fn(scene, tcfg, cfg.perception, cfg.step_fn())
            groups.append(Group(name, ps, scene, None, n, chunk_size(n, cfg.chunk, backend, cfg.perception), fn, extra))
    return groups


def fill_params(cfg: ReproduceConfig, g: Group, params_of: dict) -> None:
    """Give ``g`` its drawn trials (with their object variants in a union scene; a fixed batch padded to a
    multiple of its chunk by repeating the last trial: one shape, one compile)."""
    from mjx_push import runner

    parts = [params_of[id(p)] for p in g.plans]
    if cfg.one_program:
        parts = [runner.with_variant(x, g.scene, p.object) for x, p in zip(parts, g.plans)]
    params = runner.concat_trees(parts)
    if not g.pooled:
        params = _take(params, np.minimum(np.arange(math.ceil(g.n / g.chunk) * g.chunk), g.n - 1))
    g.params = params


def _meta_gains(by_surface: dict) -> dict:
    """A unit's gains for its metadata: the one gain set, or ``{surface: gains}`` where they differ."""
    sets = list(by_surface.values())
    return sets[0] if all(g == sets[0] for g in sets) else by_surface


def save_group(cfg: ReproduceConfig, g: Group, res: dict, rec: dict, meta: dict) -> None:
    """Split a finished group into its (experiment, object) units and save each under ``cfg.raw_dir``."""
    start = 0
    for p in g.plans:
        idx = np.arange(start, start + len(p))
        start += len(p)
        m = {
            "experiment": p.experiment, "object": p.object, "perception": cfg.perception, "seed": cfg.seed,
            "trials_per_cell": {"map": 1, "exp3": cfg.exp3_trials or cfg.trials}.get(p.experiment, cfg.trials),
            "max_moves": cfg.max_moves, "quick": cfg.quick, "n_trials": len(p), **meta,
            "gains": _meta_gains(unit_gains(p, cfg)),
            "randomization": dataclasses.asdict(exps.randomization_for(p.experiment)),
            "sheet": dataclasses.asdict(cfg.sheet),
            "map_grid": list(cfg.map_grid) if p.experiment == "map" else None,
            "one_program": cfg.one_program, "physics": dataclasses.asdict(cfg.physics),
        }
        unit = finished_unit(p, cfg, _take(res, idx), _take(rec, idx), m)
        report.save_unit(cfg.raw_dir / f"{unit.key}.npz", unit)
        row = report.summarize(unit.trials)
        _log(f"    {p.experiment}: {row['reached']}/{row['trials']} reached, y_targ "
             f"{report.fmt_mm(row['y_targ_mean_mm'], row['y_targ_sd_mm'])} mm; {report.status_text(row)}")


def simulate(cfg: ReproduceConfig, t_start: float) -> list[str]:
    """Set up, compile and run every object's batch, saving each as it finishes; returns the skipped units."""
    import jax

    from mjx_push import trial

    plans = plan_units(cfg)
    n_total = sum(len(p) for p in plans)
    dev = _device_meta()
    _log(f"device {dev['device']} ({dev['backend']}), jax {dev['jax']}; perception {cfg.perception}; "
         f"seed {cfg.seed}; {'quick' if cfg.quick else 'full'} run: {cfg.trials} trial(s) per cell, "
         f"max {cfg.max_moves} moves")
    for name, ps in group_by_object(plans).items():
        _log(f"  {name}: " + ", ".join(f"{p.experiment} {len(p)}" for p in ps) + " trials")
    # The trials are drawn (in a thread here, in worker processes for big runs) while this thread builds the scenes.
    # Compiling waits for the set-up: beside it, on an H100 host's 16 cores, set-up and compile both slowed
    # (benchmarks/RESULTS.md).
    setup_thread = cf.ThreadPoolExecutor(1)
    t0 = time.perf_counter()
    drawn = setup_thread.submit(lambda: (*set_up(cfg, plans, cfg.progress), time.perf_counter() - t0))
    tcfg = trial.for_timestep(dataclasses.replace(trial.TrialConfig(), max_moves=cfg.max_moves), cfg.physics.timestep_s)
    backend = jax.default_backend()
    n_threads = default_compile_workers(backend) if cfg.compile_workers is None else cfg.compile_workers
    pool = cf.ThreadPoolExecutor(n_threads) if n_threads > 0 else None
    futures: dict[str, cf.Future] = {}
    skipped: list[str] = []

    def compile_group(h):
        return _compile(h.fn, h.scene, h.compile_args(), h.extra, (h.scene.static, tcfg, cfg.perception, cfg.step_fn()))

    def submit(window):
        # Keep a window of groups compiling, so few compiles outlive a time limit.
        for h in window if pool is not None else ():
            if h.name not in futures:
                futures[h.name] = pool.submit(compile_group, h)

    try:
        groups = plan_groups(cfg, plans, tcfg, backend)
        params_of, workers, t_setup = drawn.result()
        _log(f"set-up of {n_total} trials: {t_setup:.1f} s ({workers} process(es))")
        _FIGURES.start(n_total)  # their imports run beside the compile and the trials
        for g in groups:
            fill_params(cfg, g, params_of)
        for k, g in enumerate(groups):
            elapsed = time.perf_counter() - t_start
            if cfg.time_limit_s is not None and elapsed > cfg.time_limit_s:
                skipped += [f"{cfg.perception} {p.experiment} {h.name}" for h in groups[k:] for p in h.plans]
                _log(f"time limit: {elapsed:.0f} s > {cfg.time_limit_s:.0f} s; skipping "
                     + ", ".join(h.name for h in groups[k:]))
                break
            submit(groups[k:k + n_threads + 1])
            t_w = time.perf_counter()
            compiled, programs, t_compile = futures[g.name].result() if g.name in futures else (g.fn, (), None)
            wait = time.perf_counter() - t_w
            label = f"[{k + 1}/{len(groups)}] {g.name}"
            res, rec, stats, how, t_run = _run_group(cfg, g, tcfg, compiled, label)
            if not all([p.confirmed() for p in programs]):  # a stored program that tracing no longer gives
                _log(f"{label}: the stored program is not the current one; compiling again and rerunning")
                t0 = time.perf_counter()
                compiled, programs, t_compile = compile_group(g)
                wait += time.perf_counter() - t0
                res, rec, stats, how, t_run = _run_group(cfg, g, tcfg, compiled, label)
            loaded = programs and all(p.source == "stored" for p in programs)
            checked = sum(p.check_seconds or 0.0 for p in programs)
            _log(f"{label}: {g.n} trials {how}, "
                 + (f"{'loaded stored program' if loaded else 'compile'} {t_compile:.1f} s (waited {wait:.1f} s), "
                    f"run {t_run:.1f} s" if t_compile is not None else f"run {t_run:.1f} s (incl. compile)")
                 + (f", checked in {checked:.1f} s" if loaded else ""))
            keep = np.arange(g.n)
            meta = {**dev, "wall_s": {"setup": round(t_setup * g.n / n_total, 2),
                                      "compile": None if t_compile is None else round(t_compile, 2),
                                      "run": round(t_run, 2)},
                    "batch_trials": g.n, "chunk": None if g.pooled else g.chunk,
                    "pool_slots": g.chunk if g.pooled else 0, "pool_stats": stats,
                    "program": "stored" if loaded else "compiled",
                    "trial_config": dataclasses.asdict(tcfg)}
            t_save = time.perf_counter()
            save_group(cfg, g, _take(res, keep), _take(rec, keep), meta)
            _log(f"{label}: saved in {time.perf_counter() - t_save:.1f} s")
    finally:
        setup_thread.shutdown(wait=False, cancel_futures=True)
        if pool is not None:
            pool.shutdown(wait=False, cancel_futures=True)
    return skipped


def _run_group(cfg: ReproduceConfig, g: Group, tcfg, compiled, label: str):
    """Run a group's trials with its compiled program: ``(results, records, pool stats, how, seconds)``."""
    from mjx_push import pool as trial_pool_mod
    from mjx_push import runner

    t0 = time.perf_counter()
    if g.pooled:
        res, rec, stats = trial_pool_mod.run(compiled, g.scene.mjx_model, g.scene.prisms, g.params, g.extra,
                                             progress=cfg.progress, desc=label)
        how = (f"through a pool of {g.chunk} slots ({stats['iterations']} moves, "
               f"{stats['utilisation'] * 100:.0f} % of slot-moves used; s a chunk of {stats['chunk_moves']} moves: "
               + " ".join(f"{c:.1f}" for c in stats["chunk_s"]) + ")")
    else:
        res, rec = runner.run_params(g.scene, g.params, tcfg, chunk=g.chunk, progress=cfg.progress,
                                     desc=label, batch_fn=compiled, extra=g.extra)
        stats, how = None, f"in chunks of {g.chunk}"
    return res, rec, stats, how, time.perf_counter() - t0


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


if __name__ == "__main__":
    sys.exit(main())
