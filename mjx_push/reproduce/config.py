"""What one ``mjx-push reproduce`` call does, validated: experiments, trials, gains, physics, outputs."""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Annotated, Literal

from pydantic import BeforeValidator, Field, field_validator, model_validator

from mjx_push import experiments as exps
from mjx_push import schedule, validation
from mjx_push.physics import Physics
from mjx_push.scenario import Sheet
from mjx_push.scenes import catalog
from mjx_push.validation import F32, Seed, Strict, seq

EXPERIMENT_ARGS = {"1": "exp1", "2": "exp2", "3": "exp3", "map": "map"}
EXPERIMENT_NAMES = {"exp1": "Experiment 1", "exp2": "Experiment 2", "exp3": "Experiment 3",
                    "map": "the robustness map"}
#: What ``--quick`` changes (each still overridable by its own flag): a CPU-sized run that writes every table
#: and figure. Experiment 2 on the blue square only and Experiment 3 on the Rubik's cube only keep it to two
#: compiled programs (the blue square's is shared with Experiment 1 and the map).
QUICK = {"trials": 1, "exp3_trials": 3, "max_moves": 200, "exp2_objects": ("blue_square",),
         "exp3_objects": ("rubiks_cube",), "map_grid": (5, 5)}
FULL = {"trials": 10, "exp3_trials": None, "max_moves": 300, "exp2_objects": catalog.PRISM_OBJECTS,
        "exp3_objects": catalog.IRREGULAR_OBJECTS, "map_grid": (41, 41)}
#: Limits of Experiment 1's placements: the blue square's face is 80 mm wide (the tip must meet it).
EXP1_MAX_OFFSET_MM = 35.0
EXP1_MAX_ANGLE_DEG = 45.0
#: A reproduce run's timestep range (s): each move keeps its duration, so the step sets the physics steps a move.
TIMESTEP_RANGE_S = (0.0005, 0.02)


#: A path given as a ``Path`` or a string.
LaxPath = Annotated[Path, Field(strict=False)]


class ReproduceError(validation.InputError):
    """Invalid ``mjx-push reproduce`` settings; the message names the option and the allowed values."""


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
    """``--gains FILE`` or ``--gains SURFACE=FILE ...`` as ``(key, path)`` pairs (``FILE`` alone: key ``all``),
    a ``mjx-push tune`` folder expanded into its files."""
    pairs = []
    for v in values or ():
        key, sep, path = str(v).partition("=")
        key, path = (key, Path(path)) if sep else ("all", Path(v))
        pairs += tuned_gains_in(path, key) if path.is_dir() else [(key, path)]
    return tuple(pairs)


def load_gain_sets(pairs) -> dict:
    """``{key: Gains or ScheduledGains}`` of the ``gains`` pairs; a ReproduceError names the key and the file."""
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
        except validation.InputError as e:
            raise ReproduceError(f"gains: {key}: {e}") from None
    return out


class ReproduceConfig(Strict):
    """Everything one ``mjx-push reproduce`` call does, validated on construction.

    ``chunk`` / ``pool_slots``: trials per jitted call of fixed batches / slots of the refilling pool (0: fixed
    batches; None: the engine chooses). ``one_program``: every object's trials in one compiled program (a union
    scene). ``physics``: the MJX model (a timestep other than 5 ms rescales each move's physics steps so that the
    motion lasts as long). ``workers``: set-up processes (None: automatic); ``compile_workers``: threads compiling
    the next objects' programs (0: compile on first call). ``gains``: ``(key, path)`` pairs, key ``all`` or a
    surface (a surface's own file wins over ``all``); Experiment 3 still zeroes the beta servo's kp and ki.
    """

    out: LaxPath
    experiments: seq(Literal["exp1", "exp2", "exp3", "map"]) = exps.EXPERIMENTS
    perception: Literal["oracle", "cnn"] = "oracle"
    trials: int = Field(FULL["trials"], ge=1, le=100_000)
    exp3_trials: int | None = Field(None, ge=1, le=100_000)
    quick: bool = False
    seed: Seed = 0
    max_moves: int = Field(FULL["max_moves"], ge=1, le=100_000)
    exp1_offsets: seq(F32) = exps.EXP1_OFFSETS_MM
    exp1_angles: seq(F32) = exps.EXP1_ANGLES_DEG
    exp2_objects: seq(Literal[catalog.PRISM_OBJECTS]) = FULL["exp2_objects"]
    exp3_objects: seq(Literal[catalog.IRREGULAR_OBJECTS]) = FULL["exp3_objects"]
    exp2_surfaces: seq(Literal["planar", "convex", "concave"]) = exps.SURFACES
    map_grid: tuple[int, int] = FULL["map_grid"]
    map_surface: Literal["planar", "convex", "concave"] = "planar"
    chunk: int | None = Field(None, ge=1, le=1_000_000)
    pool_slots: int | None = Field(None, ge=0, le=1_000_000)
    one_program: bool = False
    physics: Physics = Physics()
    workers: int | None = Field(None, ge=1, le=1024)
    compile_workers: int | None = Field(None, ge=0, le=64)
    time_limit_s: F32 | None = Field(None, gt=0.0)
    archive: LaxPath | None = None
    report_only: bool = False
    fresh: bool = False
    notes: LaxPath | None = None
    progress: bool = True
    #: Also write videos of each experiment's median and worst trial (``DIR/videos``, linked from report.html).
    videos: bool = False
    gains: seq(Annotated[tuple[str, LaxPath], BeforeValidator(validation.as_tuple)]) = ()
    sheet: Sheet = Sheet()

    @field_validator("experiments", "exp2_surfaces")
    @classmethod
    def _non_empty(cls, v):
        if not v:
            raise ValueError("must name at least one")
        return v

    @field_validator("exp1_offsets", "exp1_angles")
    @classmethod
    def _exp1_range(cls, v, info):
        lim = EXP1_MAX_OFFSET_MM if info.field_name == "exp1_offsets" else EXP1_MAX_ANGLE_DEG
        if not v or any(abs(x) > lim for x in v):
            raise ValueError(f"expected one or more numbers in [-{lim:g}, {lim:g}]")
        return v

    @field_validator("map_grid")
    @classmethod
    def _grid(cls, v):
        if not all(1 <= k <= 201 for k in v):
            raise ValueError("each side must be in [1, 201]")
        return v

    @model_validator(mode="after")
    def _consistent(self):
        check_config(self)
        return self

    @functools.cached_property
    def gain_sets(self) -> dict:
        """The ``gains`` files, loaded once (:func:`load_gain_sets`)."""
        return load_gain_sets(self.gains)

    @property
    def scheduled(self) -> bool:
        """Whether a gains file is a schedule: then every trial runs the schedule's controller step, and plain
        gain sets run as constant schedules (``ScheduledGains.constant``, the same trial)."""
        return any(schedule.is_scheduled(g) for g in self.gain_sets.values())

    def gains_for(self, experiment: str, surface: str):
        """The gains of one trial: the surface's file, else the ``all`` file, else Table 1's (per experiment)."""
        sets = self.gain_sets
        g = exps.gains_for(experiment, sets.get(surface, sets.get("all")))
        return schedule.as_scheduled(g) if self.scheduled else g

    @property
    def raw_dir(self) -> Path:
        return self.out / "raw"


def check_config(cfg: ReproduceConfig) -> None:
    """The checks across fields (each error names the option)."""
    for field, e in (("exp2_objects", "exp2"), ("exp3_objects", "exp3")):
        if e in cfg.experiments and not getattr(cfg, field):
            raise ValueError(f"objects: none of the chosen objects is in {EXPERIMENT_NAMES[e]}")
    if cfg.chunk is not None and cfg.pool_slots:
        raise ValueError(f"chunk: sets fixed batches and cannot go with pool_slots={cfg.pool_slots}; give one of "
                         "them (pool_slots 0 for fixed batches)")
    lo, hi = TIMESTEP_RANGE_S
    if not lo <= cfg.physics.timestep_s <= hi:
        raise ValueError(f"timestep: must be between {lo * 1000:g} and {hi * 1000:g} ms, got "
                         f"{cfg.physics.timestep_s * 1000:g} ms")
    if cfg.archive is not None and not str(cfg.archive).endswith((".tar.gz", ".tgz")):
        raise ValueError(f"archive: must end in .tar.gz or .tgz, got {str(cfg.archive)!r}")
    if cfg.notes is not None and not Path(cfg.notes).is_file():
        raise ValueError(f"notes: file not found: {cfg.notes}")
    if cfg.out.exists() and not cfg.out.is_dir():
        raise ValueError(f"out: {cfg.out} exists and is not a folder")
    if cfg.report_only and not list((cfg.out / "raw").glob("*.npz")):
        raise ValueError(f"report_only: no saved results in {cfg.out / 'raw'}; run the experiments first")
    load_gain_sets(cfg.gains)


def make_config(**fields) -> ReproduceConfig:
    """A :class:`ReproduceConfig` from keyword fields; a bad one raises :class:`ReproduceError` naming it."""
    try:
        return ReproduceConfig(**fields)
    except validation.ValidationError as e:
        raise ReproduceError(validation.describe(e, model=ReproduceConfig)) from None
