"""Tuning job files (``TuneSpec`` YAML): typed, documented, validated before anything is simulated.

Every key below is optional except ``train``, ``heldout`` and ``free``; the
comments give the defaults. Unknown keys and bad values fail with a
:class:`SpecError` naming the field (``optimizer.learning_rate``,
``train[1].surfaces[0]``, ...) and, where there is a fixed set, the allowed
values::

    extends: null                 # path to a spec this one builds on (relative to this file); see below
    name: my_tuning               # report title and gains-file metadata
    seed: 0                       # master seed: trial pools, per-step batches, perturbations
    precision: float32            # float32 | float64 (jax_enable_x64 for the whole job)
    max_moves: 250                # moves per trial (static: one compile)
    physics: {}                   # scenario.Physics keys (timestep_s, iterations, cone, ...)
    base_gains: paper             # paper | path to a gains file: the starting point (theta = 0)

    train:                        # a scenario group, or a list of them
      objects: [blue_square]      # built-in names or custom prisms (as in scenario files)
      surfaces: [planar]          # planar | convex | concave
      starts: [start1]            # start1 | start2 | start3 (experiments.STARTS_W) or work poses
      target: [0, 200, 400, 0, 0, 0]
      placement: face             # face | corner | yaw
      contact_offset_mm: [0]      # grid with the angles
      contact_angle_deg: [0]
      trials: 1                   # trials per cell (object x surface x start x offset x angle)
      randomization: {}           # scenario.Randomization keys
      seed: null                  # group's draws; default seed * 1000 + group index
    heldout: ...                  # same keys; its cells must be disjoint from train's
                                  # (default seeds seed * 1000 + 500 + group index)
    surfaces: null                # e.g. [convex]: replaces the surfaces of every train and held-out group
    sheet: {length_mm: 700, rise_mm: 45}   # the foam sheet bent for convex / concave (as in scenario files)

    free:                         # which gains are tuned (the rest stay at base_gains)
      kp: [z, alpha, beta]        # vector fields: channels (names or 0-5) or true (all six)
      align_kd: true              # scalars: true, or a mapping:
      align_kp: {transform: log, bounds: [0.01, 2], init: 0.2}
      #   transform: log (default) | softplus | bounded | identity; see params.py
      #   bounds: [lo, hi] (required for bounded; a clip for the others)
      #   scale: identity/softplus step scale (default |init|, or 1 if init is 0)
      #   init: start value (default: base_gains')
    per_surface: false            # one gain set per training surface, chosen by the trial's surface

    schedule: null                # or a mapping: gains blended with the distance to target
      # blend_radius_mm: 60, blend_width_mm: 10, free_blend: true,
      # near_alignment_scale: 0.1 (near set's align_kp/ki/kd = base x this), near: {field: value}, far: {...},
      # free_sets: [near, far], keep_approach_zone: false

    loss: {y_weight: 1.0, miss_weight: 0.1, moves_weight: 5.0, fail_weight: 10.0, softmin_mm: 1.0, soft_mm: 1.0,
           fail_scale_mm: 5.0}
    optimizer: {name: adam, learning_rate: 0.05, clip_norm: 1.0, schedule: cosine, warmup_steps: 0,
                final_fraction: 0.1, b1: 0.9, b2: 0.999}
    estimator: {name: auto, sigma: 0.1, pairs: 2, mode: forward, smoothing_mm: 2.0, smoothing_strength: 0.01}
      # name: auto | pathwise | smoothed_pathwise | smoothed | fd; mode (pathwise, smoothed_pathwise): forward
      # (one jvp row per trial and coordinate) | reverse (one backward pass per trial, for every coordinate);
      # smoothing_mm / smoothing_strength (smoothed_pathwise): width and impedance of contacts from distance
    check: {enabled: true, settings: 3, radius: 0.2, trials: 8, pairs: 8, fd_step: null, fd_step_small: null,
            min_cosine: 0.9, max_rel_error: 0.5, smoothed_min_cosine: 0.5}
    batch_size: 16                # training trials per step (drawn from the train pool)
    steps: 20
    eval_every: 1                 # held-out objective every this many steps
    chunk: 8                      # trials per jitted call (pad to it: one compile); GPU: ~1024-4096
    jvp_chunk: null               # trials per forward- or reverse-mode call (default: chunk)
    primal_via_jvp: false         # evaluate plain objectives with the jvp function (one compile, slower runs)
    pool_slots: 0                 # > 0: plain objectives run each chunk through this many refilling slots
                                  #   (mjx_push.engine.pool: trials cost the moves they take; ~2.3x on a CPU)
    fast_compile: false           # CPU: cheaper XLA optimisation (~3x quicker compile, ~1.5x slower runs)
    time_budget_s: null           # stop training early so that the whole job ends within this wall time

``extends: base.yaml`` reads the base spec (itself free to extend another) and lays this file over it:
mappings merge key by key (``schedule: {free_sets: [near, far]}`` changes that one key; ``free: {kp: false}``
drops a base's free field), any other value, lists included, replaces the base's. A relative ``base_gains``
stays relative to the file that names it. With ``surfaces:`` a spec reruns its base's job on another surface
in three lines::

    extends: cpu_concave_late_alignment.yaml
    name: cpu_convex_late_alignment
    surfaces: [convex]

The parametrised gains, transforms and defaults are in :mod:`mjx_push.tuning.params`;
the loss in :mod:`mjx_push.tuning.loss` (``docs/tuning.md``).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np

from mjx_push import control, experiments, validation
from mjx_push import placement as placement_mod
from mjx_push import scenario as scenario_mod
from mjx_push import schedule as schedule_mod
from mjx_push.physics import Physics
from mjx_push.scenario import Randomization
from mjx_push.scenes import surfaces as scene_surfaces
from mjx_push.validation import read_yaml

PRECISIONS = ("float32", "float64")
TRANSFORMS = ("log", "softplus", "bounded", "identity")
ESTIMATORS = ("auto", "pathwise", "smoothed_pathwise", "smoothed", "fd")
DERIVATIVE_MODES = ("forward", "reverse")
OPTIMIZERS = ("adam", "sgd")
LR_SCHEDULES = ("constant", "cosine", "warmup_cosine")
SCHEDULE_FIELDS = ("blend_radius_mm", "blend_width_mm")
#: Fields that cannot be tuned: stop_radius defines "reached".
FROZEN_FIELDS = ("stop_radius",)


class SpecError(validation.InputError):
    """A tuning spec is invalid; the message names the field."""


# --- small validators ---------------------------------------------------------


def _num(v, field, lo=None, hi=None, lo_open=False):
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise SpecError(f"{field}: expected a finite number, got {v!r}")
    v = float(v)
    if lo is not None and (v < lo or (lo_open and v == lo)):
        raise SpecError(f"{field}: must be {'>' if lo_open else '>='} {lo}, got {v}")
    if hi is not None and v > hi:
        raise SpecError(f"{field}: must be <= {hi}, got {v}")
    return v


def _int(v, field, lo=None, hi=None):
    if isinstance(v, bool) or not isinstance(v, int):
        raise SpecError(f"{field}: expected an integer, got {v!r}")
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        raise SpecError(f"{field}: must be in [{lo}, {hi}], got {v}")
    return v


def _bool(v, field):
    if not isinstance(v, bool):
        raise SpecError(f"{field}: expected true or false, got {v!r}")
    return v


def _choice(v, field, choices):
    if v not in choices:
        raise SpecError(f"{field}: {v!r} is not one of {list(choices)}")
    return v


def _mapping(v, field, allowed):
    if v is None:
        return {}
    if not isinstance(v, dict):
        raise SpecError(f"{field}: expected a mapping, got {v!r}")
    unknown = sorted(set(map(str, v)) - set(allowed))
    if unknown:
        raise SpecError(f"{field}: unknown key(s) {unknown}; allowed: {sorted(allowed)}")
    return v


def _numbers(v, field):
    vals = v if isinstance(v, (list, tuple)) else [v]
    if not vals:
        raise SpecError(f"{field}: must not be empty")
    return tuple(_num(x, f"{field}[{i}]") for i, x in enumerate(vals))


def _pose(v, field):
    """A start or target pose (work frame, mm and deg) on the foam surface."""
    if not isinstance(v, (list, tuple)) or len(v) != 6:
        raise SpecError(f"{field}: expected a pose [x, y, z (mm), alpha, beta, gamma (deg)], got {v!r}")
    pose = tuple(_num(x, f"{field}[{i}]") for i, x in enumerate(v))
    why = scenario_mod.off_foam(pose, field)
    if why:
        raise SpecError(why)
    return pose


def _wrap_scenario(fn, *args):
    try:
        return fn(*args)
    except scenario_mod.ScenarioError as e:
        raise SpecError(str(e)) from None


def _simple(cls, v, field):
    """Build a flat dataclass of numbers/ints/bools/strings from a mapping, via its ``_CHECKS``."""
    names = {f.name for f in dataclasses.fields(cls)}
    v = _mapping(v, field, names)
    out = {}
    for k, x in v.items():
        kind, *rest = cls._CHECKS[k]
        f = f"{field}.{k}"
        if x is None and "optional" in rest:
            out[k] = None
        elif kind == "choice":
            out[k] = _choice(x, f, rest[0])
        elif kind == "int":
            out[k] = _int(x, f, *rest[:2])
        elif kind == "bool":
            out[k] = _bool(x, f)
        else:
            lo, hi, lo_open = (rest + [None, None, False])[:3]
            out[k] = _num(x, f, lo, hi, lo_open)
    return cls(**out)


# --- the spec's parts ------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class LossSpec:
    """Weights and softness of the per-trial loss (:mod:`mjx_push.tuning.loss`, ``docs/tuning.md``)."""

    #: Weight of y_targ (mm) at the soft closest approach (unreached trials count ``stop_radius``).
    y_weight: float = 1.0
    #: Weight of the soft hinge of the soft closest approach beyond ``stop_radius`` (mm).
    miss_weight: float = 0.1
    #: Weight of the moves to target as a fraction of ``max_moves`` (unreached trials count all).
    moves_weight: float = 5.0
    #: Weight of the soft not-reached indicator (0..1).
    fail_weight: float = 10.0
    #: Temperature (mm) of the soft minimum of the distance over the moves.
    softmin_mm: float = 1.0
    #: Softness (mm) of the hinge beyond ``stop_radius`` (quadratic over the first ``soft_mm``).
    soft_mm: float = 1.0
    #: Distance (mm) beyond ``stop_radius`` over which the soft not-reached indicator rises to 1 - 1/e.
    fail_scale_mm: float = 5.0

    _CHECKS = {
        "y_weight": ("num", 0.0), "miss_weight": ("num", 0.0), "moves_weight": ("num", 0.0),
        "fail_weight": ("num", 0.0), "softmin_mm": ("num", 0.0, None, True), "soft_mm": ("num", 0.0, None, True),
        "fail_scale_mm": ("num", 0.0, None, True),
    }


@dataclasses.dataclass(frozen=True)
class OptimizerSpec:
    """Optax optimiser: ``clip_by_global_norm(clip_norm)`` then Adam (or SGD) with a learning-rate schedule.

    ``cosine`` decays from ``learning_rate`` to ``final_fraction * learning_rate`` over
    ``steps``; ``warmup_cosine`` first ramps up linearly over ``warmup_steps``. The
    parameters are the unconstrained ``theta`` (``params.py``): with the default log
    transform a step of 0.05 changes a gain by ~5 %.
    """

    name: str = "adam"
    learning_rate: float = 0.05
    clip_norm: float | None = 1.0
    schedule: str = "cosine"
    warmup_steps: int = 0
    final_fraction: float = 0.1
    b1: float = 0.9
    b2: float = 0.999

    _CHECKS = {
        "name": ("choice", OPTIMIZERS), "learning_rate": ("num", 0.0, 10.0, True),
        "clip_norm": ("num", 0.0, None, True, "optional"), "schedule": ("choice", LR_SCHEDULES),
        "warmup_steps": ("int", 0, 1_000_000), "final_fraction": ("num", 0.0, 1.0),
        "b1": ("num", 0.0, 1.0), "b2": ("num", 0.0, 1.0),
    }


@dataclasses.dataclass(frozen=True)
class EstimatorSpec:
    """The training gradient: ``auto`` (whatever the check supports), ``pathwise``, ``smoothed_pathwise``,
    ``smoothed`` or ``fd``.

    ``sigma``: sd of the Gaussian perturbations of ``theta`` (smoothed) and the
    default finite-difference step; ``pairs``: antithetic pairs per training trial.
    ``mode``: how pathwise derivatives are taken, ``forward`` or ``reverse`` (about one backward pass per
    trial whatever the number of coordinates). ``smoothing_mm`` and ``smoothing_strength``: the contacts from
    distance of ``smoothed_pathwise`` (``mjx_adapter.ContactSmoothing``; derivatives only).
    """

    name: str = "auto"
    sigma: float = 0.1
    pairs: int = 2
    mode: str = "forward"
    smoothing_mm: float = 2.0
    smoothing_strength: float = 0.01

    _CHECKS = {"name": ("choice", ESTIMATORS), "sigma": ("num", 0.0, 10.0, True), "pairs": ("int", 1, 4096),
               "mode": ("choice", DERIVATIVE_MODES), "smoothing_mm": ("num", 0.0, 100.0, True),
               "smoothing_strength": ("num", 0.0, 0.5, True)}


@dataclasses.dataclass(frozen=True)
class CheckSpec:
    """The estimator check: each estimator against central differences of the batch-mean objective.

    At ``settings`` gain settings (theta = 0 and ``settings - 1`` random points at
    distance ``radius``), on ``trials`` training trials with common random numbers:
    central FD at ``fd_step`` (default ``estimator.sigma``) is the reference and FD at
    ``fd_step_small`` (default ``fd_step / 4``) shows whether the objective is smooth
    at that scale. The pathwise gradient is accepted when at every setting its cosine
    similarity with the reference is >= ``min_cosine`` and its relative error <=
    ``max_rel_error``; otherwise ``auto`` uses the smoothed estimator (``pairs``
    antithetic pairs per trial in the check), which is flagged in the report if its
    cosine falls below ``smoothed_min_cosine``.
    """

    enabled: bool = True
    settings: int = 3
    radius: float = 0.2
    trials: int = 8
    pairs: int = 8
    fd_step: float | None = None
    fd_step_small: float | None = None
    min_cosine: float = 0.9
    max_rel_error: float = 0.5
    smoothed_min_cosine: float = 0.5

    _CHECKS = {
        "enabled": ("bool",), "settings": ("int", 1, 100), "radius": ("num", 0.0, 10.0),
        "trials": ("int", 1, 1_000_000), "pairs": ("int", 1, 4096),
        "fd_step": ("num", 0.0, 10.0, True, "optional"), "fd_step_small": ("num", 0.0, 10.0, True, "optional"),
        "min_cosine": ("num", -1.0, 1.0), "max_rel_error": ("num", 0.0, None, True),
        "smoothed_min_cosine": ("num", -1.0, 1.0),
    }


@dataclasses.dataclass(frozen=True)
class FreeEntrySpec:
    """One free gain field: which channels, how it is parametrised, its bounds and start value."""

    field: str
    channels: tuple[int, ...]  # () for a scalar field
    transform: str = "log"
    bounds: tuple[float, float] | None = None
    scale: float | None = None
    init: tuple[float, ...] | None = None  # per channel (or one value for a scalar)


@dataclasses.dataclass(frozen=True)
class ScheduleSpec:
    """Gain scheduling (:mod:`mjx_push.schedule`): near/far gain sets and their sigmoid blend."""

    blend_radius_mm: float = 60.0
    blend_width_mm: float = 10.0
    #: Tune the blend radius and width too (log transform).
    free_blend: bool = True
    #: The near set starts with align_kp/ki/kd = base x this (the paper's zone, made smooth).
    near_alignment_scale: float = 0.1
    #: Start values overriding the near / far sets (field -> number or 6-list).
    near: dict = dataclasses.field(default_factory=dict)
    far: dict = dataclasses.field(default_factory=dict)
    #: Which sets the free entries tune.
    free_sets: tuple[str, ...] = ("near", "far")
    #: Keep base_gains' approach_radius in both sets (default: 0, the schedule replaces the zone).
    keep_approach_zone: bool = False

    def __hash__(self):
        return hash((self.blend_radius_mm, self.blend_width_mm, self.free_blend, self.near_alignment_scale,
                     tuple(sorted(self.near)), tuple(sorted(self.far)), self.free_sets, self.keep_approach_zone))


@dataclasses.dataclass(frozen=True)
class Cell:
    """One trial cell before randomisation; its identity (``key``) decides train/held-out disjointness."""

    object: Any  # scenes.objects.ObjectSpec
    surface: str
    start_name: str
    start: tuple[float, ...]
    target: tuple[float, ...]
    placement: placement_mod.Placement

    @property
    def key(self):
        return (self.object.name, self.surface, self.start, self.target, self.placement.mode,
                self.placement.offset_mm, self.placement.angle_deg)

    def label(self) -> str:
        p = self.placement
        return (f"{self.object.name}/{self.surface}/{self.start_name}/{p.mode}"
                f" offset {p.offset_mm:g} mm angle {p.angle_deg:g} deg")


@dataclasses.dataclass(frozen=True)
class ScenarioGroup:
    """A grid of cells: objects x surfaces x starts x offsets x angles, ``trials`` per cell."""

    objects: tuple
    surfaces: tuple[str, ...]
    starts: tuple[tuple[str, tuple[float, ...]], ...]
    target: tuple[float, ...]
    placement: str
    contact_offset_mm: tuple[float, ...]
    contact_angle_deg: tuple[float, ...]
    trials: int
    randomization: Randomization
    seed: int

    def cells(self) -> list[Cell]:
        """Every trial's cell, in trial order (object-major)."""
        out = []
        for obj in self.objects:
            for s in self.surfaces:
                for name, pose in self.starts:
                    for o in self.contact_offset_mm:
                        for a in self.contact_angle_deg:
                            c = Cell(obj, s, name, pose, self.target, placement_mod.Placement(self.placement, o, a))
                            out.extend([c] * self.trials)
        return out


@dataclasses.dataclass(frozen=True)
class TuneSpec:
    name: str
    seed: int
    precision: str
    max_moves: int
    physics: Physics
    base_gains: str
    train: tuple[ScenarioGroup, ...]
    heldout: tuple[ScenarioGroup, ...]
    free: tuple[FreeEntrySpec, ...]
    per_surface: bool
    schedule: ScheduleSpec | None
    loss: LossSpec
    optimizer: OptimizerSpec
    estimator: EstimatorSpec
    check: CheckSpec
    batch_size: int
    steps: int
    eval_every: int
    chunk: int
    jvp_chunk: int
    primal_via_jvp: bool
    fast_compile: bool
    time_budget_s: float | None
    source: str | None = None
    #: Plain objectives through a refilling trial pool of this many slots a chunk (0: fixed batches).
    pool_slots: int = 0
    #: The foam sheet the curved surfaces are bent from (length calibrated, rise the paper's by default).
    sheet: scenario_mod.Sheet = scenario_mod.Sheet()

    def train_cells(self) -> list[Cell]:
        return [c for g in self.train for c in g.cells()]

    def heldout_cells(self) -> list[Cell]:
        return [c for g in self.heldout for c in g.cells()]

    def objects(self) -> list:
        """Every object of the job (train first), unique by name."""
        seen = {}
        for g in self.train + self.heldout:
            for o in g.objects:
                seen.setdefault(o.name, o)
        return list(seen.values())

    def train_surfaces(self) -> tuple[str, ...]:
        s = {x for g in self.train for x in g.surfaces}
        return tuple(k for k in scene_surfaces.SURFACE_KINDS if k in s)

    def load_base_gains(self, dtype=None) -> control.Gains:
        import jax.numpy as jnp

        dtype = dtype or (jnp.float64 if self.precision == "float64" else jnp.float32)
        return control.Gains.paper(dtype) if self.base_gains == "paper" else control.load_gains(self.base_gains, dtype)


# --- parsing ------------------------------------------------------------------------

_TOP_KEYS = {
    "name", "seed", "precision", "max_moves", "physics", "base_gains", "train", "heldout", "free", "per_surface",
    "schedule", "loss", "optimizer", "estimator", "check", "batch_size", "steps", "eval_every", "chunk",
    "primal_via_jvp", "fast_compile", "time_budget_s", "jvp_chunk", "pool_slots", "surfaces", "sheet",
}
_GROUP_KEYS = {"objects", "surfaces", "starts", "target", "placement", "contact_offset_mm", "contact_angle_deg",
               "trials", "randomization", "seed"}
_ENTRY_KEYS = {"channels", "transform", "bounds", "scale", "init"}
_SCHEDULE_KEYS = {f.name for f in dataclasses.fields(ScheduleSpec)}


def _group(v, field, default_seed) -> ScenarioGroup:
    v = _mapping(v, field, _GROUP_KEYS)
    objs = v.get("objects", ["blue_square"])
    if not isinstance(objs, (list, tuple)) or not objs:
        raise SpecError(f"{field}.objects: expected a non-empty list of objects, got {objs!r}")
    objects = []
    for i, o in enumerate(objs):
        try:
            objects.append(scenario_mod.resolve_object(o))
        except validation.InputError as e:
            raise SpecError(f"{field}.objects[{i}]: {e}") from None
    names = [o.name for o in objects]
    if len(set(names)) != len(names):
        raise SpecError(f"{field}.objects: duplicate object names {names}")
    surfaces = v.get("surfaces", ["planar"])
    if not isinstance(surfaces, (list, tuple)) or not surfaces:
        raise SpecError(f"{field}.surfaces: expected a non-empty list, got {surfaces!r}")
    for i, s in enumerate(surfaces):
        _choice(s, f"{field}.surfaces[{i}]", scene_surfaces.SURFACE_KINDS)
    starts_in = v.get("starts", ["start1"])
    if not isinstance(starts_in, (list, tuple)) or not starts_in:
        raise SpecError(f"{field}.starts: expected a non-empty list of start names or poses, got {starts_in!r}")
    starts = []
    for i, s in enumerate(starts_in):
        if isinstance(s, str):
            _choice(s, f"{field}.starts[{i}]", tuple(experiments.STARTS_W))
            starts.append((s, tuple(float(x) for x in experiments.STARTS_W[s])))
        else:
            p = _pose(s, f"{field}.starts[{i}]")
            starts.append(("[" + ", ".join(f"{x:g}" for x in p) + "]", p))
    placement = _choice(v.get("placement", "face"), f"{field}.placement", placement_mod.PLACEMENT_MODES)
    seed = v.get("seed")
    seed = default_seed if seed is None else _int(seed, f"{field}.seed", lo=0)
    try:
        rand = validation.validate(Randomization, v.get("randomization"), f"{field}.randomization", SpecError)
    except SpecError:
        raise
    return ScenarioGroup(
        objects=tuple(objects),
        surfaces=tuple(surfaces),
        starts=tuple(starts),
        target=_pose(v.get("target", list(experiments.TARGET_W)), f"{field}.target"),
        placement=placement,
        contact_offset_mm=_numbers(v.get("contact_offset_mm", 0.0), f"{field}.contact_offset_mm"),
        contact_angle_deg=_numbers(v.get("contact_angle_deg", 0.0), f"{field}.contact_angle_deg"),
        trials=_int(v.get("trials", 1), f"{field}.trials", lo=1, hi=1_000_000),
        randomization=rand,
        seed=seed,
    )


def _groups(v, field, seed_base) -> tuple[ScenarioGroup, ...]:
    if v is None:
        raise SpecError(f"{field}: required (a scenario group mapping or a list of them)")
    items = v if isinstance(v, list) else [v]
    if not items:
        raise SpecError(f"{field}: must not be empty")
    return tuple(_group(g, f"{field}[{i}]" if isinstance(v, list) else field, seed_base + i)
                 for i, g in enumerate(items))


def _channels(v, field) -> tuple[int, ...]:
    if v is True:
        return tuple(range(6))
    if not isinstance(v, (list, tuple)) or not v:
        raise SpecError(f"{field}: expected true or a non-empty list of channels {list(schedule_mod.CHANNELS)} or 0-5,"
                        f" got {v!r}")
    out = []
    for i, c in enumerate(v):
        if isinstance(c, str):
            out.append(schedule_mod.CHANNELS.index(_choice(c, f"{field}[{i}]", schedule_mod.CHANNELS)))
        else:
            out.append(_int(c, f"{field}[{i}]", 0, 5))
    if len(set(out)) != len(out):
        raise SpecError(f"{field}: repeated channel(s) in {v!r}")
    return tuple(sorted(out))


def _free(v, schedule_on: bool) -> tuple[FreeEntrySpec, ...]:
    allowed = control.VECTOR_FIELDS + control.SCALAR_FIELDS + (SCHEDULE_FIELDS if schedule_on else ())
    if v is None:
        raise SpecError("free: required (a mapping of gain field -> channels / true / options)")
    _refuse_removed(v, "free")
    v = _mapping(v, "free", allowed)
    if not v:
        raise SpecError("free: at least one gain must be free")
    out = []
    for fld, opt in v.items():
        f = f"free.{fld}"
        if fld in FROZEN_FIELDS:
            raise SpecError(f"{f}: stop_radius defines reaching the target and cannot be tuned")
        if fld in SCHEDULE_FIELDS:
            raise SpecError(f"{f}: the blend radius/width are tuned with schedule.free_blend, not under free")
        vector = fld in control.VECTOR_FIELDS
        if opt is False:
            continue
        if opt is True or isinstance(opt, (list, tuple)):
            opt = {"channels": opt}
        opt = _mapping(opt, f, _ENTRY_KEYS)
        if vector:
            chans = _channels(opt.get("channels", True), f"{f}.channels")
        else:
            if "channels" in opt and opt["channels"] is not True:
                raise SpecError(f"{f}.channels: {fld} is a scalar field; use true or leave it out")
            chans = ()
        transform = _choice(opt.get("transform", "log"), f"{f}.transform", TRANSFORMS)
        bounds = opt.get("bounds")
        if bounds is not None:
            if not isinstance(bounds, (list, tuple)) or len(bounds) != 2:
                raise SpecError(f"{f}.bounds: expected [lo, hi], got {bounds!r}")
            lo, hi = _num(bounds[0], f"{f}.bounds[0]"), _num(bounds[1], f"{f}.bounds[1]")
            if not lo < hi:
                raise SpecError(f"{f}.bounds: need lo < hi, got {bounds!r}")
            if transform in ("log", "softplus") and lo < 0:
                raise SpecError(f"{f}.bounds: a {transform} gain is positive; lo must be >= 0, got {lo}")
            bounds = (lo, hi)
        elif transform == "bounded":
            raise SpecError(f"{f}.bounds: required for transform 'bounded'")
        scale = opt.get("scale")
        if scale is not None:
            scale = _num(scale, f"{f}.scale", 0.0, lo_open=True)
        init = opt.get("init")
        if init is not None:
            n = len(chans) if vector else 1
            vals = init if isinstance(init, (list, tuple)) else [init] * n
            if len(vals) != n:
                raise SpecError(f"{f}.init: expected {n} value(s) (one per channel), got {init!r}")
            init = tuple(_num(x, f"{f}.init[{i}]") for i, x in enumerate(vals))
        out.append(FreeEntrySpec(fld, chans, transform, bounds, scale, init))
    if not out:
        raise SpecError("free: at least one gain must be free")
    return tuple(out)


def _refuse_removed(v, field) -> None:
    for k in v if isinstance(v, dict) else ():
        if k in control.REMOVED_FIELDS:
            raise SpecError(f"{field}.{k}: this field was removed from the controller ({control.REMOVED_FIELDS[k]})")


def _gain_overrides(v, field) -> dict:
    _refuse_removed(v, field)
    v = _mapping(v, field, control.VECTOR_FIELDS + control.SCALAR_FIELDS)
    out = {}
    for k, x in v.items():
        if k in control.VECTOR_FIELDS:
            if not isinstance(x, (list, tuple)) or len(x) != 6:
                raise SpecError(f"{field}.{k}: expected a 6-list, got {x!r}")
            out[k] = tuple(_num(y, f"{field}.{k}[{i}]") for i, y in enumerate(x))
        else:
            out[k] = _num(x, f"{field}.{k}")
    return out


def _schedule(v) -> ScheduleSpec | None:
    if v is None or v is False:
        return None
    if v is True:
        v = {}
    v = _mapping(v, "schedule", _SCHEDULE_KEYS)
    kw = {}
    if "blend_radius_mm" in v:
        kw["blend_radius_mm"] = _num(v["blend_radius_mm"], "schedule.blend_radius_mm", 0.0, lo_open=True)
    if "blend_width_mm" in v:
        kw["blend_width_mm"] = _num(v["blend_width_mm"], "schedule.blend_width_mm", 0.0, lo_open=True)
    if "free_blend" in v:
        kw["free_blend"] = _bool(v["free_blend"], "schedule.free_blend")
    if "near_alignment_scale" in v:
        kw["near_alignment_scale"] = _num(v["near_alignment_scale"], "schedule.near_alignment_scale", 0.0,
                                          lo_open=True)
    if "keep_approach_zone" in v:
        kw["keep_approach_zone"] = _bool(v["keep_approach_zone"], "schedule.keep_approach_zone")
    for k in ("near", "far"):
        if k in v:
            kw[k] = _gain_overrides(v[k], f"schedule.{k}")
    if "free_sets" in v:
        fs = v["free_sets"]
        if not isinstance(fs, (list, tuple)) or not fs:
            raise SpecError(f"schedule.free_sets: expected a non-empty list of ['near', 'far'], got {fs!r}")
        for i, s in enumerate(fs):
            _choice(s, f"schedule.free_sets[{i}]", ("near", "far"))
        kw["free_sets"] = tuple(s for s in ("near", "far") if s in fs)
    return ScheduleSpec(**kw)


def check_disjoint(train: list[Cell], heldout: list[Cell]) -> None:
    """Fail unless no held-out cell (object, surface, start, target, placement, offset, angle) is a training cell."""
    tk = {c.key for c in train}
    both = []
    for c in heldout:
        if c.key in tk and c.label() not in both:
            both.append(c.label())
    if both:
        shown = "; ".join(both[:5]) + (f"; ... ({len(both)} in all)" if len(both) > 5 else "")
        raise SpecError(f"heldout: must be disjoint from train, but these cells are in both: {shown}")


def parse_spec(d: dict, base_dir: Path | None = None, source: str | None = None) -> TuneSpec:
    """Validate a spec mapping; every error names its field and the allowed values."""
    if not isinstance(d, dict):
        raise SpecError(f"spec: expected a mapping at the top level, got {type(d).__name__}")
    if "extends" in d:
        raise SpecError("extends: only a spec file can extend another (load_spec resolves it)")
    unknown = sorted(set(d) - _TOP_KEYS)
    if unknown:
        raise SpecError(f"spec: unknown key(s) {unknown}; allowed: {sorted(_TOP_KEYS)}")
    for k in ("train", "heldout", "free"):
        if k not in d:
            raise SpecError(f"{k}: required")
    d = _with_surfaces(d)
    name = d.get("name", "tuning")
    if not isinstance(name, str) or not name:
        raise SpecError(f"name: expected a non-empty string, got {name!r}")
    seed = _int(d.get("seed", 0), "seed", lo=0, hi=2**31 // 1000 - 1)
    precision = _choice(d.get("precision", "float32"), "precision", PRECISIONS)
    try:
        physics = validation.validate(Physics, d.get("physics"), "physics", SpecError)
    except SpecError:
        raise
    base = d.get("base_gains", "paper")
    if not isinstance(base, str):
        raise SpecError(f"base_gains: expected 'paper' or a path to a gains file, got {base!r}")
    if base != "paper":
        p = Path(base)
        if not p.is_absolute() and base_dir is not None:
            p = base_dir / p
        try:
            control.load_gains(p)
        except (ValueError, OSError) as e:
            if _is_schedule_file(p):
                raise SpecError(f"base_gains: {p} is a gain schedule (near and far sets); base_gains takes one plain "
                                "gains file. Evaluate a schedule by giving its sets under schedule: (near: {...}, "
                                "far: {...}, blend_radius_mm, blend_width_mm), as cpu_concave_schedule_heldout.yaml "
                                "does") from None
            raise SpecError(f"base_gains: {p}: {e}") from None
        base = str(p)
    schedule = _schedule(d.get("schedule"))
    train = _groups(d.get("train"), "train", seed * 1000)
    heldout = _groups(d.get("heldout"), "heldout", seed * 1000 + 500)
    tseeds = {g.seed for g in train}
    for i, g in enumerate(heldout):
        if g.seed in tseeds:
            where = f"heldout[{i}]" if isinstance(d.get("heldout"), list) else "heldout"
            raise SpecError(f"{where}.seed: {g.seed} is also a train group's seed; held-out draws must differ")
    est = _simple(EstimatorSpec, d.get("estimator"), "estimator")
    chk = _simple(CheckSpec, d.get("check"), "check")
    steps = _int(d.get("steps", 20), "steps", lo=0, hi=1_000_000)
    opt = _simple(OptimizerSpec, d.get("optimizer"), "optimizer")
    if opt.schedule == "warmup_cosine" and opt.warmup_steps >= max(steps, 1):
        raise SpecError(f"optimizer.warmup_steps: must be < steps ({steps}), got {opt.warmup_steps}")
    budget = d.get("time_budget_s")
    budget = None if budget is None else _num(budget, "time_budget_s", 0.0, lo_open=True)
    spec = TuneSpec(
        name=name,
        seed=seed,
        precision=precision,
        max_moves=_int(d.get("max_moves", 250), "max_moves", lo=1, hi=100_000),
        physics=physics,
        base_gains=base,
        train=train,
        heldout=heldout,
        free=_free(d.get("free"), schedule is not None),
        per_surface=_bool(d.get("per_surface", False), "per_surface"),
        schedule=schedule,
        loss=_simple(LossSpec, d.get("loss"), "loss"),
        optimizer=opt,
        estimator=est,
        check=chk,
        batch_size=_int(d.get("batch_size", 16), "batch_size", lo=1, hi=10_000_000),
        steps=steps,
        eval_every=_int(d.get("eval_every", 1), "eval_every", lo=1),
        chunk=_int(d.get("chunk", 8), "chunk", lo=1, hi=1_000_000),
        jvp_chunk=_int(d["jvp_chunk"], "jvp_chunk", lo=1, hi=1_000_000) if d.get("jvp_chunk") is not None
        else _int(d.get("chunk", 8), "chunk", lo=1, hi=1_000_000),
        primal_via_jvp=_bool(d.get("primal_via_jvp", False), "primal_via_jvp"),
        pool_slots=_int(d.get("pool_slots", 0), "pool_slots", lo=0, hi=1_000_000),
        fast_compile=_bool(d.get("fast_compile", False), "fast_compile"),
        time_budget_s=budget,
        source=source,
        sheet=scenario_mod.parse_sheet(d.get("sheet"), error=SpecError),
    )
    if spec.pool_slots and spec.primal_via_jvp:
        raise SpecError("pool_slots: plain objectives go either through the pool or through the jvp function "
                        "(primal_via_jvp: true); set one of them")
    if spec.pool_slots > spec.chunk:
        raise SpecError(f"pool_slots: at most chunk ({spec.chunk}) slots, since each chunk of trials runs "
                        f"through its own pool; got {spec.pool_slots}")
    check_disjoint(spec.train_cells(), spec.heldout_cells())
    if spec.per_surface:
        ts = set(spec.train_surfaces())
        for i, g in enumerate(spec.heldout):
            where = f"heldout[{i}]" if isinstance(d.get("heldout"), list) else "heldout"
            for s in g.surfaces:
                if s not in ts:
                    raise SpecError(f"{where}.surfaces: {s!r} has no training trials, so per_surface gives it no "
                                    f"gain set; train surfaces: {sorted(ts)}")
    # The parametrisation validates start values against transforms and bounds.
    from . import params as params_mod

    try:
        params_mod.Parametrization.from_spec(spec)
    except ValueError as e:
        raise SpecError(str(e)) from None
    return spec


def _is_schedule_file(path) -> bool:
    """Whether ``path`` loads as a gain schedule (``mjx-push tune``'s tuned_schedule*.json)."""
    from mjx_push import schedule as schedule_mod

    try:
        return schedule_mod.is_scheduled(schedule_mod.load_controller(path))
    except (ValueError, OSError, TypeError):
        return False


def load_spec(path) -> TuneSpec:
    """Read and validate a tuning spec YAML file (its ``extends:`` chain resolved first)."""
    d = resolve_extends(path)
    return parse_spec(d, base_dir=Path(path).parent, source=str(path))


def resolve_extends(path, _seen: tuple = ()) -> dict:
    """The spec mapping of file ``path`` with its ``extends:`` base merged under it (:func:`merge_specs`)."""
    path = Path(path)
    d = read_yaml(path, SpecError, "spec file")
    if not isinstance(d, dict):
        raise SpecError(f"{path}: expected a mapping at the top level, got {type(d).__name__}")
    key = path.resolve()
    if key in _seen:
        chain = " -> ".join(str(p) for p in (*_seen, key))
        raise SpecError(f"{path}: extends: a cycle ({chain})")
    if "extends" not in d:
        return d
    d = dict(d)
    base = d.pop("extends")
    if not isinstance(base, str) or not base:
        raise SpecError(f"{path}: extends: expected the path of a spec file, got {base!r}")
    base_path = Path(base) if Path(base).is_absolute() else path.parent / base
    try:
        parent = resolve_extends(base_path, (*_seen, key))
    except SpecError as e:
        raise SpecError(f"{path}: extends: {e}") from None
    bg = parent.get("base_gains")
    if isinstance(bg, str) and bg != "paper" and not Path(bg).is_absolute():
        parent = {**parent, "base_gains": str((base_path.parent / bg).absolute())}  # absolute: parse_spec joins a relative one again
    return merge_specs(parent, d)


def merge_specs(base: dict, over: dict) -> dict:
    """``over`` laid over ``base``: mappings merge key by key, every other value (lists too) replaces."""
    out = dict(base)
    for k, v in over.items():
        out[k] = merge_specs(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def _with_surfaces(d: dict) -> dict:
    """``d`` with a top-level ``surfaces`` list written into every train and held-out group."""
    surfaces = d.get("surfaces")
    out = {k: v for k, v in d.items() if k != "surfaces"}
    if surfaces is None:
        return out
    if isinstance(surfaces, str):
        surfaces = [surfaces]
    if not isinstance(surfaces, list) or not surfaces:
        raise SpecError(f"surfaces: expected a non-empty list of {list(experiments.SURFACES)}, got {surfaces!r}")
    for i, x in enumerate(surfaces):
        _choice(x, f"surfaces[{i}]", experiments.SURFACES)
    for k in ("train", "heldout"):
        g = out[k]
        if isinstance(g, dict):
            out[k] = {**g, "surfaces": list(surfaces)}
        elif isinstance(g, list):
            out[k] = [{**x, "surfaces": list(surfaces)} if isinstance(x, dict) else x for x in g]
    return out


def spec_to_dict(spec: TuneSpec) -> dict:
    """A JSON-ready summary of the resolved spec (for the report and the output folder)."""

    def conv(x):
        if isinstance(x, validation.Strict):
            return x.model_dump(mode="json")
        if dataclasses.is_dataclass(x) and not isinstance(x, type):
            if hasattr(x, "parts") and hasattr(x, "mass_kg"):  # an ObjectSpec
                return x.name
            return {f.name: conv(getattr(x, f.name)) for f in dataclasses.fields(x)}
        if isinstance(x, (list, tuple)):
            return [conv(y) for y in x]
        if isinstance(x, dict):
            return {str(k): conv(v) for k, v in x.items()}
        if isinstance(x, (np.generic,)):
            return x.item()
        return x

    return conv(spec)
