"""Tuning job files (``TuneSpec`` YAML): typed, documented, validated before anything is simulated.

Every key is optional except ``train``, ``heldout`` and ``free``; the comments give the defaults. Unknown keys and
bad values fail with a :class:`SpecError` naming the field (``optimizer.learning_rate``, ``train[1].surfaces[0]``)
and, where there is a fixed set, the allowed values::

    extends: null                 # a spec this one builds on (relative to this file): mjx_push.tuning.extends
    name: my_tuning               # report title and gains-file metadata
    seed: 0                       # master seed: trial pools, per-step batches, perturbations
    precision: float32            # float32 | float64 (jax_enable_x64 for the whole job)
    max_moves: 250                # moves per trial (static: one compile)
    physics: {}                   # mjx_push.physics.Physics keys (timestep_s, iterations, cone, ...)
    base_gains: paper             # paper | path to a gains file: the starting point (theta = 0)
    train:                        # a trial group or a list of them (mjx_push.tuning.groups): a grid ...
      objects: [blue_square]      #   built-in names or custom objects (as in scenario files)
      surfaces: [planar]          #   planar | convex | concave
      starts: [start1]            #   start1 | start2 | start3 (paper.STARTS_W) or work poses
      target: [0, 200, 400, 0, 0, 0]
      placement: face             #   face | corner | yaw
      contact_offset_mm: [0]      #   grid with the angles
      contact_angle_deg: [0]
      trials: 1                   #   trials per cell (object x surface x start x offset x angle)
      randomization: {}           #   scenario.Randomization keys
      seed: null                  #   group's draws; default seed * 1000 + group index
    #   ... or sampled: sample: N with start_region, target_region, generated objects and ranges (groups.py)
    heldout: ...                  # same keys; disjoint from train (mjx_push.tuning.disjoint); seeds + 500
    report_heldout: null          # groups the gains were not selected on, reported apart; seeds + 800
    heldout_separation_mm: 10     # a new set's starts and targets keep this far from training's
    heldout_new_in: [start, target, object]   # what sampled held-out and report sets must not share with training
    select: last                  # last | best_heldout: the theta the job ends with (best: lowest held-out loss)
    surfaces: null                # e.g. [convex]: replaces the surfaces of every group
    sheet: {length_mm: 700, rise_mm: 45}   # the foam sheet bent for convex / concave
    free: {...}                   # which gains are tuned (mjx_push.tuning.free)
    per_surface: false            # one gain set per training surface, chosen by the trial's surface
    schedule: null                # near/far gains blended with the distance to target (settings.ScheduleSpec)
    loss: {}                      # settings.LossSpec
    optimizer: {}                 # settings.OptimizerSpec (adam, learning_rate 0.05, cosine, clip_norm 1)
    estimator: {}                 # settings.EstimatorSpec (auto by the evidence, sigma 0.1, pairs 2, forward)
    check: {}                     # settings.CheckSpec
    report: {}                    # settings.ReportSpec (perception [oracle] | [oracle, cnn])
    batch_size: 16                # training trials per step (drawn from the train pool)
    steps: 20
    eval_every: 1                 # held-out objective every this many steps
    chunk: 8                      # trials per jitted call (pad to it: one compile); GPU: ~1024-4096
    jvp_chunk: null               # trials per forward- or reverse-mode call (default: chunk)
    primal_via_jvp: false         # evaluate plain objectives with the jvp function (one compile, slower runs)
    pool_slots: 0                 # > 0: plain objectives run each chunk through this many refilling slots
    one_program: null             # every object in one union scene (one compile); null: when objects are generated
    fast_compile: false           # CPU: cheaper XLA optimisation (~3x quicker compile, ~1.5x slower runs)
    time_budget_s: null           # stop training early so that the whole job ends within this wall time
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Literal

import jax.numpy as jnp
import numpy as np
from pydantic import ConfigDict, Field, model_validator

from mjx_push import control, paper, randomize, schedule, validation
from mjx_push import placement as placement_mod
from mjx_push.physics import Physics
from mjx_push.scenario import Sheet
from mjx_push.scenes import surfaces as scene_surfaces
from mjx_push.validation import F32, Strict, seq

from . import disjoint, evidence, extends, free, groups, params, sampling
from .errors import SpecError, TuneError
from .free import FreeEntrySpec
from .groups import Cell, ScenarioGroup
from .settings import CheckSpec, EstimatorSpec, LossSpec, OptimizerSpec, ReportSpec, ScheduleSpec, check_start_sets

__all__ = [
    "Cell",
    "CheckSpec",
    "EstimatorSpec",
    "FreeEntrySpec",
    "LossSpec",
    "OptimizerSpec",
    "ReportSpec",
    "ScenarioGroup",
    "ScheduleSpec",
    "SpecError",
    "TuneError",
    "TuneSpec",
    "load_spec",
    "parse_spec",
    "spec_to_dict",
]

#: Keys parse_spec validates itself (group lists, free entries) before the model sees them.
REQUIRED = ("train", "heldout", "free")
#: Default seeds of each part's groups: ``seed * 1000 + offset + index``.
SEED_OFFSETS = {"train": 0, "heldout": 500, "report_heldout": 800}


class TuneSpec(Strict):
    """A resolved tuning spec (see the module docstring for every key)."""

    model_config = ConfigDict(arbitrary_types_allowed=True)

    name: str = Field("tuning", min_length=1, max_length=200)
    seed: int = Field(0, ge=0, le=2**31 // 1000 - 1)
    precision: Literal["float32", "float64"] = "float32"
    max_moves: int = Field(250, ge=1, le=100_000)
    physics: Physics = Physics()
    base_gains: str = Field("paper", min_length=1, max_length=4096)
    train: tuple[ScenarioGroup, ...]
    heldout: tuple[ScenarioGroup, ...]
    report_heldout: tuple[ScenarioGroup, ...] = ()
    heldout_separation_mm: F32 = Field(10.0, ge=0.0, le=500.0)
    heldout_new_in: seq(Literal["start", "target", "object"]) = disjoint.NEW_IN
    select: Literal["last", "best_heldout"] = "last"
    free: tuple[FreeEntrySpec, ...]
    per_surface: bool = False
    schedule: ScheduleSpec | None = None
    loss: LossSpec = LossSpec()
    optimizer: OptimizerSpec = OptimizerSpec()
    estimator: EstimatorSpec = EstimatorSpec()
    check: CheckSpec = CheckSpec()
    report: ReportSpec = ReportSpec()
    batch_size: int = Field(16, ge=1, le=10_000_000)
    steps: int = Field(20, ge=0, le=1_000_000)
    eval_every: int = Field(1, ge=1, le=1_000_000)
    chunk: int = Field(8, ge=1, le=1_000_000)
    jvp_chunk: int = Field(8, ge=1, le=1_000_000)
    primal_via_jvp: bool = False
    pool_slots: int = Field(0, ge=0, le=1_000_000)
    one_program: bool | None = None
    fast_compile: bool = False
    time_budget_s: F32 | None = Field(None, gt=0.0)
    source: str | None = None
    sheet: Sheet = Sheet()

    @model_validator(mode="before")
    @classmethod
    def _jvp_chunk(cls, d):
        if isinstance(d, dict) and d.get("jvp_chunk") is None:
            d = {**d, "jvp_chunk": d.get("chunk", 8)}
        return d

    @model_validator(mode="after")
    def _consistent(self):
        if self.estimator.name == "auto":
            try:
                evidence.candidate_order(self.estimator)
            except validation.InputError as e:
                raise ValueError(str(e) if str(e).startswith("estimator.") else f"estimator.evidence: {e}") from None
        check_settings(self)
        check_trials(self)
        try:
            params.Parametrization.from_spec(self)
        except ValueError as e:
            raise ValueError(str(e)) from None
        return self

    def replace(self, **changes) -> TuneSpec:
        """A copy with ``changes``, validated like the original."""
        return TuneSpec.model_validate({**{k: getattr(self, k) for k in TuneSpec.model_fields}, **changes})

    # --- the trials ---------------------------------------------------------------------------

    @functools.cached_property
    def parts(self) -> dict[str, list[list[Cell]]]:
        """Every group's trials (``{part: [cells of each group]}``), drawn once (:mod:`.sampling`)."""
        return sampling.draw_parts(self.groups(), self.heldout_separation_mm)

    def groups(self) -> dict[str, tuple[ScenarioGroup, ...]]:
        return {"train": self.train, "heldout": self.heldout, "report_heldout": self.report_heldout}

    def cells(self, part: str) -> list[Cell]:
        return [c for cells in self.parts[part] for c in cells]

    def train_cells(self) -> list[Cell]:
        return self.cells("train")

    def heldout_cells(self) -> list[Cell]:
        return self.cells("heldout")

    def objects(self) -> list:
        """Every object of the job (train first, generated ones included), unique by name."""
        seen = {}
        for part, gs in self.groups().items():
            for i, g in enumerate(gs):
                for o in g.objects_for(f"{groups.LABELS[part]}{i}"):
                    seen.setdefault(o.name, o)
        return list(seen.values())

    def has_generated(self) -> bool:
        return any(g.generated is not None for gs in self.groups().values() for g in gs)

    def union_scene(self) -> bool:
        """Whether every object runs in one union scene (one compiled program)."""
        return self.has_generated() if self.one_program is None else self.one_program

    def train_surfaces(self) -> tuple[str, ...]:
        s = {x for g in self.train for x in g.surfaces}
        return tuple(k for k in scene_surfaces.SURFACE_KINDS if k in s)

    def base_gains_dict(self) -> dict:
        return dict(paper.TABLE1_GAINS) if self.base_gains == "paper" else control.load_gains(self.base_gains).to_dict()

    def load_base_gains(self, dtype=None) -> control.Gains:
        dtype = dtype or (jnp.float64 if self.precision == "float64" else jnp.float32)
        return control.Gains.paper(dtype) if self.base_gains == "paper" else control.load_gains(self.base_gains, dtype)


def _where(part: str, i: int, many: bool) -> str:
    return f"{part}[{i}]" if many else part


def check_settings(s: TuneSpec) -> None:
    """Checks across the settings (``ValueError`` naming the field)."""
    o = s.optimizer
    if o.schedule == "warmup_cosine" and o.warmup_steps >= max(s.steps, 1):
        raise ValueError(f"optimizer.warmup_steps: must be < steps ({s.steps}), got {o.warmup_steps}")
    if s.pool_slots and s.primal_via_jvp:
        raise ValueError(
            "pool_slots: plain objectives go either through the pool or through the jvp function "
            "(primal_via_jvp: true); set one of them"
        )
    if s.pool_slots > s.chunk:
        raise ValueError(
            f"pool_slots: at most chunk ({s.chunk}) slots, since each chunk of trials runs "
            f"through its own pool; got {s.pool_slots}"
        )
    if s.schedule is not None:
        try:
            check_start_sets(s.schedule, s.base_gains_dict())
        except validation.InputError as e:
            raise ValueError(str(e)) from None
    tseeds = {g.seed for g in s.train}
    for part in ("heldout", "report_heldout"):
        gs = getattr(s, part)
        for i, g in enumerate(gs):
            if g.seed in tseeds:
                raise ValueError(
                    f"{_where(part, i, len(gs) > 1)}.seed: {g.seed} is also a train group's seed; "
                    "held-out draws must differ"
                )
    if s.per_surface:
        ts = set(s.train_surfaces())
        for part in ("heldout", "report_heldout"):
            gs = getattr(s, part)
            for i, g in enumerate(gs):
                for x in g.surfaces:
                    if x not in ts:
                        raise ValueError(
                            f"{_where(part, i, len(gs) > 1)}.surfaces: {x!r} has no training trials, "
                            f"so per_surface gives it no gain set; train surfaces: {sorted(ts)}"
                        )


def check_trials(s: TuneSpec) -> None:
    """The drawn trials: disjointness (:mod:`.disjoint`) and, for sampled groups, every object placeable at the
    extremes of the group's offsets and angles (+- the jitter's clip), as scenario files are checked."""
    names = {}
    for o in s.objects():
        if names.setdefault(o.name, o) != o:
            raise ValueError(f"objects: two different objects are named {o.name!r}")
    disjoint.check_parts(s.parts, s.groups(), s.heldout_separation_mm, s.heldout_new_in)
    T = randomize.start_matrix(paper.STARTS_W["start1"], "planar")
    for part, gs in s.groups().items():
        for i, g in enumerate(gs):
            if g.sampled:
                _check_placements(g, T, _where(part, i, len(gs) > 1), f"{groups.LABELS[part]}{i}")


def _check_placements(g: ScenarioGroup, T, where: str, label: str) -> None:
    r = g.randomization
    do, da = randomize.JITTER_SDS * r.offset_jitter_mm, randomize.JITTER_SDS * r.angle_jitter_deg
    (o0, o1), (a0, a1) = g.offset_extremes(), g.angle_extremes()
    corners = [(o0 - do, a0 - da), (o0 - do, a1 + da), (o1 + do, a0 - da), (o1 + do, a1 + da)]
    for obj in g.objects_for(label):
        pls = [placement_mod.Placement(g.placement, o, a) for o, a in corners]
        try:
            placement_mod.place_objects(np.stack([T] * len(pls)), obj, ["planar"] * len(pls), pls)
        except ValueError as e:
            raise ValueError(
                f"{where}: {obj.name} cannot be placed at the extremes of its offsets "
                f"[{o0:g}, {o1:g}] mm and angles [{a0:g}, {a1:g}] deg (+-{randomize.JITTER_SDS:g} "
                f"jitter sds): {e}"
            ) from None


# --- parsing ------------------------------------------------------------------------------------------------


def _base_gains(base, base_dir) -> str:
    if not isinstance(base, str):
        raise SpecError(f"base_gains: expected 'paper' or a path to a gains file, got {validation.show(base)}")
    if base == "paper":
        return base
    p = Path(base)
    if not p.is_absolute() and base_dir is not None:
        p = Path(base_dir) / p
    try:
        control.load_gains(p)
    except (ValueError, OSError) as e:
        if _is_schedule_file(p):
            raise SpecError(
                f"base_gains: {p} is a gain schedule (near and far sets); base_gains takes one plain "
                "gains file. Evaluate a schedule by giving its sets under schedule: (near: {...}, "
                "far: {...}, blend_radius_mm, blend_width_mm), as cpu_concave_schedule_heldout.yaml "
                "does"
            ) from None
        raise SpecError(f"base_gains: {p}: {e}") from None
    return str(p)


def _is_schedule_file(path) -> bool:
    """Whether ``path`` loads as a gain schedule (``mjx-push tune``'s tuned_schedule*.json)."""
    try:
        return schedule.is_scheduled(schedule.load_controller(path))
    except (ValueError, OSError, TypeError):
        return False


def _evidence_relative(es, base_dir):
    """``estimator`` with a relative ``evidence`` file joined to the spec's folder."""
    if (
        isinstance(es, dict)
        and isinstance(es.get("evidence"), str)
        and es["evidence"] != "default"
        and base_dir is not None
        and not Path(es["evidence"]).is_absolute()
    ):
        return {**es, "evidence": str(Path(base_dir) / es["evidence"])}
    return es


def _top_level(d) -> dict:
    if not isinstance(d, dict):
        raise SpecError(f"spec: expected a mapping at the top level, got {type(d).__name__}")
    if "extends" in d:
        raise SpecError("extends: only a spec file can extend another (load_spec resolves it)")
    allowed = set(TuneSpec.model_fields) - {"source"} | {"surfaces"}
    unknown = sorted(set(d) - allowed)
    if unknown:
        raise SpecError(f"spec: unknown key(s) {unknown}; allowed: {sorted(allowed)}")
    for k in REQUIRED:
        if k not in d:
            raise SpecError(f"{k}: required")
    return extends.with_surfaces(d)


def parse_spec(d: dict, base_dir: Path | None = None, source: str | None = None) -> TuneSpec:
    """Validate a spec mapping; every error names its field and the allowed values."""
    d = dict(_top_level(d))
    for k in ("physics", "sheet", "loss", "optimizer", "estimator", "check", "report"):
        if k in d and d[k] is None:
            del d[k]  # an empty block: the defaults
    seed = d.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**31 // 1000:
        raise SpecError(f"seed: must be an integer in [0, {2**31 // 1000 - 1}], got {validation.show(seed)}")
    d["base_gains"] = _base_gains(d.get("base_gains", "paper"), base_dir)
    for part, off in SEED_OFFSETS.items():
        if part in d and d[part] is not None:
            d[part] = groups.parse_groups(d[part], part, seed * 1000 + off, base_dir, SpecError)
    if d.get("report_heldout") is None:
        d.pop("report_heldout", None)
    sch = d.get("schedule")
    d["schedule"] = (
        None
        if sch is None or sch is False
        else validation.validate(ScheduleSpec, {} if sch is True else sch, "schedule", SpecError)
    )
    d["free"] = free.parse_free(d.get("free"), d["schedule"] is not None, SpecError)
    if "estimator" in d:
        d["estimator"] = _evidence_relative(d["estimator"], base_dir)
    try:
        return TuneSpec.model_validate({**d, "source": source})
    except validation.ValidationError as e:
        raise SpecError(validation.describe(e, model=TuneSpec, root="spec")) from None


def load_spec(path) -> TuneSpec:
    """Read and validate a tuning spec YAML file (its ``extends:`` chain resolved first)."""
    d = extends.resolve_extends(path)
    return parse_spec(d, base_dir=Path(path).parent, source=str(path))


def spec_to_dict(spec: TuneSpec) -> dict:
    """A JSON-ready summary of the resolved spec (for the report, the output folder and resume checks)."""
    return spec.model_dump(mode="json")
