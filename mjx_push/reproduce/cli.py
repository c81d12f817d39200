"""``mjx-push reproduce``'s command line: flags -> :class:`~mjx_push.reproduce.config.ReproduceConfig`."""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

import yaml

from mjx_push import experiments as exps
from mjx_push import validation
from mjx_push.physics import Physics
from mjx_push.reproduce.config import (
    EXPERIMENT_ARGS,
    FULL,
    QUICK,
    TIMESTEP_RANGE_S,
    ReproduceConfig,
    ReproduceError,
    make_config,
    parse_gains_args,
)
from mjx_push.reproduce.run import run
from mjx_push.scenario import Sheet, parse_sheet
from mjx_push.scenes import catalog


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="mjx-push reproduce",
        description="Reproduce the paper's Experiments 1-3 (and a robustness map) as vmapped MJX batches; "
                    "write DIR/report.md, results.json, CSVs and figures.",
    )
    p.add_argument("--out", required=True, help="output folder (earlier results of other experiments in it are kept)")
    p.add_argument("--experiment", nargs="+", default=["all"], choices=[*EXPERIMENT_ARGS, "all"],
                   help="which experiments (default: all = 1 2 3 map)")
    p.add_argument("--perception", default="oracle", choices=("oracle", "cnn"),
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
    p.add_argument("--timestep-ms", type=float, default=Physics().timestep_s * 1000, metavar="MS",
                   help="physics timestep (default 5); each move keeps its duration, so 10 halves the physics steps "
                        "(faster, less accurate: benchmarks/RESULTS.md)")
    p.add_argument("--solver-iterations", type=int, nargs=2, default=(Physics().iterations, Physics().ls_iterations),
                   metavar=("ITER", "LS"), help=f"Newton iterations and line-search iterations (default "
                                                f"{Physics().iterations} {Physics().ls_iterations})")
    p.add_argument("--physics", nargs="+", default=None, metavar="FIELD=VALUE",
                   help="any physics config field (mjx_push.physics.Physics), e.g. cone=pyramidal tip_condim=3")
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
    p.add_argument("--sheet-length", type=float, default=Sheet().length_mm, metavar="MM",
                   help=f"length of the foam sheet bent for the curved surfaces (default {Sheet().length_mm:g}: "
                        "calibrated, docs/reproduce.md)")
    p.add_argument("--sheet-rise", type=float, default=Sheet().rise_mm, metavar="MM",
                   help=f"rise of the bent sheet (default {Sheet().rise_mm:g}: the paper's)")
    p.add_argument("--videos", action="store_true",
                   help="also render videos of each experiment's median and worst trial (DIR/videos; needs GL: "
                        "EGL on a GPU, OSMesa on a CPU)")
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


def physics_from_args(args: argparse.Namespace) -> Physics:
    """The physics config of ``--physics FIELD=VALUE ...``, ``--timestep-ms`` and ``--solver-iterations``."""
    fields = {}
    for item in args.physics or ():
        key, sep, value = item.partition("=")
        if not sep:
            raise ReproduceError(f"--physics: expected FIELD=VALUE, got {item!r}; fields: {list(Physics.model_fields)}")
        try:
            fields[key] = validation.parse_yaml(value)
        except (ValueError, yaml.YAMLError):
            raise ReproduceError(f"--physics: {key}: cannot read the value {value!r}") from None
    lo, hi = TIMESTEP_RANGE_S
    if not lo * 1000 <= args.timestep_ms <= hi * 1000:
        raise ReproduceError(f"timestep: must be between {lo * 1000:g} and {hi * 1000:g} ms, got {args.timestep_ms:g} ms")
    fields.setdefault("timestep_s", args.timestep_ms / 1000.0)
    fields.setdefault("iterations", args.solver_iterations[0])
    fields.setdefault("ls_iterations", args.solver_iterations[1])
    return validation.validate(Physics, fields, "--physics", ReproduceError)


def config_from_args(args: argparse.Namespace) -> ReproduceConfig:
    """Resolve the defaults (full or ``--quick``) and validate."""
    base = QUICK if args.quick else FULL
    chosen = list(exps.EXPERIMENTS) if "all" in args.experiment else \
        [e for e in exps.EXPERIMENTS if e in {EXPERIMENT_ARGS[a] for a in args.experiment}]
    exp2_objects, exp3_objects = base["exp2_objects"], base["exp3_objects"]
    if args.objects is not None:
        known = set(catalog.PRISM_OBJECTS) | set(catalog.IRREGULAR_OBJECTS)
        bad = [o for o in args.objects if o not in known]
        if bad:
            raise ReproduceError(f"objects: {bad} not allowed; allowed: prisms {list(catalog.PRISM_OBJECTS)}, "
                                 f"irregular objects {list(catalog.IRREGULAR_OBJECTS)}")
        exp2_objects = tuple(o for o in args.objects if o in catalog.PRISM_OBJECTS)
        exp3_objects = tuple(o for o in args.objects if o in catalog.IRREGULAR_OBJECTS)
    notes = args.notes
    if notes is None and (Path(args.out) / "notes.md").is_file():
        notes = Path(args.out) / "notes.md"
    return make_config(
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
        physics=physics_from_args(args),
        workers=args.workers,
        compile_workers=args.compile_workers,
        time_limit_s=args.time_limit,
        archive=None if args.archive is None else Path(args.archive),
        report_only=bool(args.report_only),
        fresh=bool(args.fresh),
        notes=None if notes is None else Path(notes),
        progress=not args.no_progress,
        videos=bool(args.videos),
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
