"""A tuning spec's trial groups (``train``, ``heldout``, ``report_heldout``): grids of cells, or trials sampled
from distributions.

A **grid** group is the scenario files' grid: objects x surfaces x starts x contact offsets x angles, ``trials``
randomised trials a cell. A **sampled** group (``sample: N``) draws ``N`` trials, each with its own object,
surface, start, target, offset and angle (:mod:`mjx_push.tuning.sampling`)::

    sample: 256                     # trials drawn
    objects: [blue_square, hexagon] # built-ins (or custom objects), and/or
    generated: {count: 16}          # random convex prisms (mjx_push.tuning.generated.GeneratedObjects)
    surfaces: [planar, convex, concave]
    start_region: {margin_mm: 100, bearing_deg: [-110, 110]}   # starts anywhere on the foam (or starts: [...])
    target_region: {margin_mm: 80, distance_mm: [150, 450]}    # targets anywhere on the foam (or target: pose)
    contact_offset_range_mm: [-15, 15]                         # (or contact_offset_mm: [...] choices)
    contact_angle_range_deg: [-15, 15]                         # (or contact_angle_deg: [...] choices)

Objects and surfaces are balanced (each (object, surface) pair equally often, in a shuffled order); lists of
starts, offsets or angles are drawn from uniformly, ranges uniformly.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Annotated, Any, Literal

from pydantic import BeforeValidator, ConfigDict, Field, PlainSerializer, ValidationInfo, model_validator

from mjx_push import paper, scenario, validation
from mjx_push import placement as placement_mod
from mjx_push.scenario import Randomization
from mjx_push.scenes import objects as scene_objects
from mjx_push.validation import F32, Strict, Vec6, seq

from . import generated as generated_mod

SURFACE = Literal["planar", "convex", "concave"]
#: Group parts and the label their generated objects carry (``train0_gen3``).
PARTS = ("train", "heldout", "report_heldout")
LABELS = {"train": "train", "heldout": "heldout", "report_heldout": "report"}


def pose_label(p) -> str:
    return "[" + ", ".join(f"{x:g}" for x in p) + "]"


def _pose(v) -> tuple[float, ...]:
    ok = (
        isinstance(v, (list, tuple))
        and len(v) == 6
        and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v)
    )
    if not ok:
        raise ValueError(
            f"expected a pose [x, y, z (mm), alpha, beta, gamma (deg)] or a start name, got {validation.show(v)}"
        )
    pose = tuple(float(x) for x in v)
    why = scenario.off_foam(pose, "pose")
    if why:
        raise ValueError(why.split(": ", 1)[1])
    return pose


def _start(v) -> tuple:
    """A start: a paper start's name or a work pose on the foam, as ``(label, pose)``."""
    if isinstance(v, (list, tuple)) and len(v) == 2 and isinstance(v[0], str):  # already resolved
        return v[0], tuple(v[1])
    if isinstance(v, str):
        if v not in paper.STARTS_W:
            raise ValueError(f"{v!r} is not one of {list(paper.STARTS_W)}")
        return v, tuple(float(x) for x in paper.STARTS_W[v])
    p = _pose(v)
    return pose_label(p), p


def _target(v) -> tuple[float, ...]:
    return _pose(v)


def _object(v, info: ValidationInfo):
    try:
        return scenario.resolve_object(v, (info.context or {}).get("base_dir"))
    except validation.InputError as e:
        raise ValueError(str(e)) from None


Start = Annotated[tuple[str, Vec6], BeforeValidator(_start)]
Target = Annotated[Vec6, BeforeValidator(_target)]
ObjectField = Annotated[scene_objects.ObjectSpec, BeforeValidator(_object), PlainSerializer(lambda o: o.name)]
Pair = Annotated[tuple[F32, F32], BeforeValidator(validation.as_tuple)]


def _ordered(name: str, v, lo: float, hi: float) -> None:
    if v is not None and not lo <= v[0] <= v[1] <= hi:
        raise ValueError(f"{name}: expected [lo, hi] with {lo:g} <= lo <= hi <= {hi:g}, got {list(v)}")


class StartRegion(Strict):
    """Starts anywhere on the foam: (y, z) uniform at least ``margin_mm`` inside its edge, the heading such that
    the target's bearing from the sensor (the angle the alignment loop servos to 0) is uniform in
    ``bearing_deg`` (the paper's starts: 26.6, -105 and 45 deg)."""

    margin_mm: F32 = Field(100.0, ge=0.0, le=350.0)
    bearing_deg: Pair = (-110.0, 110.0)

    @model_validator(mode="after")
    def _ranges(self):
        _ordered("bearing_deg", self.bearing_deg, -180.0, 180.0)
        return self


class TargetRegion(Strict):
    """Targets anywhere on the foam: (y, z) uniform at least ``margin_mm`` inside its edge and ``distance_mm``
    (``[min, max]``, in the pushing plane) from the trial's start."""

    margin_mm: F32 = Field(80.0, ge=0.0, le=350.0)
    distance_mm: Pair = (150.0, 450.0)

    @model_validator(mode="after")
    def _ranges(self):
        _ordered("distance_mm", self.distance_mm, scenario.MIN_START_TARGET_MM, 2000.0)
        return self


#: Keys only a sampled group takes, each with the grid key it replaces (None: no grid counterpart).
SAMPLED_KEYS = {
    "generated": None,
    "start_region": "starts",
    "target_region": "target",
    "contact_offset_range_mm": "contact_offset_mm",
    "contact_angle_range_deg": "contact_angle_deg",
}


class ScenarioGroup(Strict):
    """A grid of cells (``trials`` a cell) or, with ``sample``, that many trials drawn from distributions."""

    model_config = ConfigDict(arbitrary_types_allowed=True)

    objects: seq(ObjectField) | None = Field(None, min_length=1, max_length=1000)
    surfaces: seq(SURFACE) = Field(("planar",), min_length=1)
    starts: seq(Start) = Field((("start1", paper.STARTS_W["start1"]),), min_length=1, max_length=100_000)
    target: Target = paper.TARGET_W
    placement: Literal["face", "corner", "yaw"] = "face"
    contact_offset_mm: scenario.Numbers = (0.0,)
    contact_angle_deg: scenario.Numbers = (0.0,)
    trials: int = Field(1, ge=1, le=1_000_000)
    randomization: Randomization = Randomization()
    seed: int = Field(0, ge=0, le=validation.SEED_MAX)
    sample: int | None = Field(None, ge=1, le=1_000_000)
    generated: generated_mod.GeneratedObjects | None = None
    start_region: StartRegion | None = None
    target_region: TargetRegion | None = None
    contact_offset_range_mm: Pair | None = None
    contact_angle_range_deg: Pair | None = None

    @model_validator(mode="after")
    def _kind(self):
        given = self.model_fields_set
        if self.sample is None:
            for k in SAMPLED_KEYS:
                if getattr(self, k) is not None:
                    raise ValueError(
                        f"{k}: only a sampled group draws from distributions; add sample: N (the trials to draw)"
                    )
        else:
            if "trials" in given:
                raise ValueError("trials: a sampled group draws `sample` trials; trials (a cell's) is for grids")
            for k, grid in SAMPLED_KEYS.items():
                if grid is not None and getattr(self, k) is not None and grid in given:
                    raise ValueError(f"{k}: give {k} or {grid}, not both")
        if self.objects is None and self.generated is None and self.sample is not None:
            raise ValueError("objects: a sampled group needs objects, generated objects or both")
        names = [o.name for o in self.objects or ()]
        if len(set(names)) != len(names):
            raise ValueError(f"objects: duplicate object names {names}")
        _ordered("contact_offset_range_mm", self.contact_offset_range_mm, -200.0, 200.0)
        _ordered("contact_angle_range_deg", self.contact_angle_range_deg, -90.0, 90.0)
        return self

    @property
    def sampled(self) -> bool:
        return self.sample is not None

    def objects_for(self, label: str) -> tuple[scene_objects.ObjectSpec, ...]:
        """The group's objects: the named ones (grids default to the blue square), then its generated ones."""
        named = self.objects if self.objects is not None else (() if self.sampled else (_blue_square(),))
        return tuple(named) + generated_objects(self.generated, self.seed, label)

    def offset_extremes(self) -> tuple[float, float]:
        r = self.contact_offset_range_mm
        return (r[0], r[1]) if r is not None else (min(self.contact_offset_mm), max(self.contact_offset_mm))

    def angle_extremes(self) -> tuple[float, float]:
        r = self.contact_angle_range_deg
        return (r[0], r[1]) if r is not None else (min(self.contact_angle_deg), max(self.contact_angle_deg))


@functools.lru_cache(maxsize=256)
def generated_objects(g, seed: int, label: str) -> tuple:
    return () if g is None else generated_mod.generate(g, seed, label)


def _blue_square():
    return scenario.resolve_object("blue_square")


@dataclasses.dataclass(frozen=True)
class Cell:
    """One trial before randomisation; its identity (``key``) decides train/held-out disjointness."""

    object: Any  # scenes.objects.ObjectSpec
    surface: str
    start_name: str
    start: tuple[float, ...]
    target: tuple[float, ...]
    placement: placement_mod.Placement

    @property
    def key(self):
        return (
            self.object.name,
            self.surface,
            self.start,
            self.target,
            self.placement.mode,
            self.placement.offset_mm,
            self.placement.angle_deg,
        )

    def label(self) -> str:
        p = self.placement
        return (
            f"{self.object.name}/{self.surface}/{self.start_name}/{p.mode}"
            f" offset {p.offset_mm:g} mm angle {p.angle_deg:g} deg"
        )


def grid_cells(g: ScenarioGroup, label: str) -> list[Cell]:
    """Every trial's cell of a grid group, in trial order (object-major)."""
    out = []
    for obj in g.objects_for(label):
        for s in g.surfaces:
            for name, pose in g.starts:
                for o in g.contact_offset_mm:
                    for a in g.contact_angle_deg:
                        c = Cell(obj, s, name, pose, g.target, placement_mod.Placement(g.placement, o, a))
                        out.extend([c] * g.trials)
    return out


def parse_groups(v, part: str, seed_base: int, base_dir=None, error=validation.InputError) -> tuple:
    """The groups of ``part`` (a mapping or a list of them); errors name ``part`` or ``part[i]`` and the field.
    A group without a ``seed`` gets ``seed_base + i``."""
    if v is None:
        raise error(f"{part}: required (a scenario group mapping or a list of them)")
    items = v if isinstance(v, list) else [v]
    if not items:
        raise error(f"{part}: must not be empty")
    out = []
    for i, g in enumerate(items):
        where = f"{part}[{i}]" if isinstance(v, list) else part
        if not isinstance(g, dict):
            raise error(f"{where}: expected a mapping, got {validation.show(g)}")
        if g.get("seed") is None:
            g = {**g, "seed": seed_base + i}
        try:
            out.append(ScenarioGroup.model_validate(g, context={"base_dir": base_dir}))
        except validation.ValidationError as e:
            raise error(validation.describe(e, where, ScenarioGroup)) from None
    return tuple(out)
