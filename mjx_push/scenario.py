"""Scenarios: users' own push experiments, in YAML or in code, validated before any simulation.

Example (every key but ``object`` optional; defaults are the paper's Experiment 1 set-up)::

    name: my_push
    surface: planar                 # planar | convex | concave
    object: blue_square             # a built-in name, or a custom prism or cylinder:
    #  object: {name: wedge, vertices_mm: [[-30,-20],[30,-20],[0,40]], height_mm: 50,
    #           mass_kg: 0.15, friction: 0.5, tip_friction: 0.3}
    #  object: {name: can, radius_mm: 33, height_mm: 120, mass_kg: 0.2, friction: 0.4}
    start: [0, 0, 0, 0, 0, 0]       # sensor start, work frame (mm, deg); (y, z) on the foam:
    target: [0, 200, 400, 0, 0, 0]  #   y in [-300, 500], z in [-200, 600] mm (scenes.surfaces.surface_extent)
    target_heading_deg: 45          # optional: the object's goal heading, scored at the end (mjx_push.target_pose)
    placement: face                 # face | corner | yaw
    contact_offset_mm: [-10, 0, 10] # a number or a list (a grid with the angles)
    contact_angle_deg: 0            # a number or a list
    trials: 10                      # per (offset, angle) cell
    seed: 0
    perception: oracle              # oracle | cnn
    gains: paper                    # paper | path to a gains file or a schedule file (mjx-push tune's tuned_*.json)
    max_moves: 250
    randomization: {friction_rel_sd: 0.1, mass_rel_sd: 0.1, com_offset_sd_mm: 2.0,
                    offset_jitter_mm: 1.0, angle_jitter_deg: 1.0, perception_noise_scale: 1.0,
                    tip_friction_scale: 1.0}
    physics: {timestep_s: 0.005, iterations: 10, ls_iterations: 10, tip_timeconst_s: 0.045, cone: elliptic}
    sheet: {length_mm: 700, rise_mm: 45}   # the foam sheet bent for convex / concave (length calibrated; rise: paper)

On a curved surface the start height (work x) is raised by the surface's height at the start, as the paper did.
Whatever validates here runs: each cell's object placement is tried (at its offset and angle and
:data:`JITTER_SDS` jitter standard deviations either side) before anything is simulated.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BeforeValidator, ConfigDict, Field, ValidationInfo, field_validator, model_validator

from mjx_push import control, frames, paper, placement, randomize, schedule, trial, validation
from mjx_push.physics import Physics
from mjx_push.scenes import footprint, object_files
from mjx_push.scenes import objects as scene_objects
from mjx_push.scenes import surfaces as scene_surfaces
from mjx_push.validation import F32, Seed, Strict, Vec6

PERCEPTIONS = ("oracle", "cnn")
#: The placement is tried this many jitter standard deviations either side of each cell (the draws are clipped
#: there: :func:`mjx_push.randomize.jitter`).
JITTER_SDS = randomize.JITTER_SDS
#: The start and the target must be at least this far apart in the pushing plane (mm): twice the stop radius.
MIN_START_TARGET_MM = 2 * paper.STOP_RADIUS_MM
#: The most (offset, angle) cells and trials one scenario may ask for.
MAX_CELLS = 10_000
MAX_TRIALS = 1_000_000


class ScenarioError(validation.InputError):
    """A scenario file or mapping is invalid; the message names the field."""


class Randomization(Strict):
    """Per-trial domain randomisation (all drawn from the scenario seed).

    Friction and mass are scaled by ``1 + N(0, rel_sd)`` (clipped to [0.5, 1.5]); the centre of mass moves by
    ``N(0, com_offset_sd_mm)`` in the object's horizontal plane; the placement's offset and angle get
    ``N(0, jitter)``; perception noise is the paper's CNN error times ``perception_noise_scale``.
    ``tip_friction_scale`` multiplies the object's tip friction before that draw (1: the calibrated default;
    1 / ``scenes.objects.SKIN_FRICTION_CALIBRATION``: the assumed skin coefficients; ``docs/reproduce.md``).
    """

    friction_rel_sd: F32 = Field(0.1, ge=0.0, le=0.5)
    mass_rel_sd: F32 = Field(0.1, ge=0.0, le=0.5)
    com_offset_sd_mm: F32 = Field(2.0, ge=0.0, le=50.0)
    offset_jitter_mm: F32 = Field(1.0, ge=0.0, le=20.0)
    angle_jitter_deg: F32 = Field(1.0, ge=0.0, le=20.0)
    perception_noise_scale: F32 = Field(1.0, ge=0.0, le=100.0)
    tip_friction_scale: F32 = Field(1.0, gt=0.0, le=10.0)

    def replace(self, **changes) -> Randomization:
        return Randomization.model_validate({**dict(self), **changes})


class Sheet(Strict):
    """The foam sheet bent over the former for the curved surfaces (the planar one ignores it).

    The paper gives the rise but not the length; the default length is calibrated
    (``scenes.surfaces.DEFAULT_SHEET_LENGTH_MM``, ``docs/reproduce.md``). Set both to model your own former.
    """

    length_mm: F32 = Field(scene_surfaces.DEFAULT_SHEET_LENGTH_MM, gt=0.0, le=10_000.0)
    rise_mm: F32 = Field(paper.SHEET_RISE_MM, gt=0.0)

    @model_validator(mode="after")
    def _bends(self):
        try:
            scene_surfaces.bent_surfaces(self.length_mm, self.rise_mm)
        except ValueError as e:
            raise ValueError(str(e).replace("sheet_length_mm", "length_mm")) from None
        return self

    def surfaces(self) -> dict:
        """``{kind: scenes.surfaces.SurfaceSpec}`` for this sheet."""
        return scene_surfaces.bent_surfaces(self.length_mm, self.rise_mm)

    @property
    def is_default(self) -> bool:
        return self == Sheet()


def parse_sheet(v, field: str = "sheet", error=None) -> Sheet:
    """A :class:`Sheet` from a mapping ``{length_mm, rise_mm}`` (None: the default); errors name ``field.KEY`` and
    are raised as ``error`` (default :class:`ScenarioError`)."""
    return validation.validate(Sheet, v, field, error or ScenarioError)


def off_foam(pose, field: str) -> str | None:
    """Why work ``pose`` (mm, deg) cannot be a start or target: its (y, z) off the foam sheet; None if it is on it.

    Every surface is one heightfield of fixed extent (``scenes.surfaces.surface_extent``); a target beyond it
    would ask the object to leave the foam, and a start beyond it puts the tip over nothing.
    """
    ext = scene_surfaces.surface_extent()
    if bool(ext.contains(pose[1], pose[2])):
        return None
    (y0, y1), (z0, z1) = ext.y_range_w_mm, ext.z_range_w_mm
    return (
        f"{field}: work (y, z) = ({pose[1]:g}, {pose[2]:g}) mm is off the foam surface, which spans "
        f"y in [{y0:g}, {y1:g}] and z in [{z0:g}, {z1:g}] mm"
    )


def _numbers(v: Any) -> Any:
    return (v,) if isinstance(v, (int, float)) and not isinstance(v, bool) else (tuple(v) if isinstance(v, list) else v)


def resolve_object(v: Any, base_dir=None) -> scene_objects.ObjectSpec:
    """A scenario's ``object`` in any form (:mod:`mjx_push.scenes.object_files`: a built-in name, an object
    file, a polygon, a cylinder, parts, a mesh) or an ``ObjectSpec``; ``ScenarioError`` names the field."""
    if isinstance(v, scene_objects.ObjectSpec):
        return v
    try:
        return object_files.object_from_mapping(v, base_dir)
    except ValueError as e:
        msg = str(e)
        raise ScenarioError(msg if msg.startswith("object") else f"object: {msg}") from None


Numbers = Annotated[tuple[F32, ...], BeforeValidator(_numbers), Field(min_length=1, max_length=1000)]


class Scenario(Strict):
    """One push experiment: an object on a surface pushed from a start to a target, over a grid of contact
    offsets x angles, ``trials`` randomised trials a cell. Build one in code with keyword arguments (the same
    names and checks as the YAML keys) or read one with :func:`load_scenario`."""

    model_config = ConfigDict(arbitrary_types_allowed=True)

    name: str = Field("scenario", min_length=1, max_length=100, pattern=r"^[A-Za-z0-9_.+-]+$")
    surface: Literal["planar", "convex", "concave"] = "planar"
    object: scene_objects.ObjectSpec
    start: Vec6 = paper.STARTS_W["start1"]
    target: Vec6 = paper.TARGET_W
    #: The object's goal heading (deg, as the trial records' ``object_heading_deg``): scores each trial's final
    #: yaw error, goal distance and Push-T coverage (``mjx_push.target_pose``); None: not scored.
    target_heading_deg: F32 | None = Field(None, ge=-180.0, le=180.0)
    placement: Literal["face", "corner", "yaw"] = "face"
    contact_offset_mm: Numbers = (0.0,)
    contact_angle_deg: Numbers = (0.0,)
    trials: int = Field(10, ge=1, le=MAX_TRIALS)
    seed: Seed = 0
    perception: Literal["oracle", "cnn"] = "oracle"
    #: ``paper`` or a path to a gains or schedule file (relative to the scenario file when read from one).
    gains: str = Field("paper", min_length=1, max_length=4096)
    max_moves: int = Field(250, ge=1, le=100_000)
    randomization: Randomization = Randomization()
    physics: Physics = Physics()
    sheet: Sheet = Sheet()

    @field_validator("object", mode="before")
    @classmethod
    def _object(cls, v, info: ValidationInfo):
        try:
            return resolve_object(v, (info.context or {}).get("base_dir"))
        except ScenarioError as e:
            raise ValueError(str(e).removeprefix("object: ").removeprefix("object.")) from None

    @field_validator("start", "target")
    @classmethod
    def _on_foam(cls, v, info: ValidationInfo):
        why = off_foam(v, info.field_name)
        if why:
            raise ValueError(why.split(": ", 1)[1])
        return v

    @field_validator("gains")
    @classmethod
    def _gains_file(cls, v: str, info: ValidationInfo):
        if v == "paper":
            return v
        p = Path(v)
        base = (info.context or {}).get("base_dir")
        if not p.is_absolute() and base is not None:
            p = Path(base) / p
        try:
            schedule.load_controller(p)
        except validation.InputError as e:
            raise ValueError(str(e)) from None
        return str(p)

    @model_validator(mode="after")
    def _runs(self):
        check_runs(self)
        return self

    def replace(self, **changes) -> Scenario:
        """A copy with ``changes``, validated like the original."""
        return Scenario.model_validate({**dict(self), **changes})

    @property
    def surface_spec(self):
        """The :class:`scenes.surfaces.SurfaceSpec` this scenario pushes on (its kind, bent from its sheet)."""
        return self.sheet.surfaces()[self.surface]

    @property
    def n_trials(self) -> int:
        return len(self.contact_offset_mm) * len(self.contact_angle_deg) * self.trials

    def cells(self):
        """``(offset_mm, angle_deg)`` of every trial, in trial order."""
        return [(o, a) for o in self.contact_offset_mm for a in self.contact_angle_deg for _ in range(self.trials)]

    def placement_for(self, offset_mm, angle_deg) -> placement.Placement:
        return placement.Placement(mode=self.placement, offset_mm=float(offset_mm), angle_deg=float(angle_deg))

    def trial_specs(self) -> list[randomize.TrialSpec]:
        """Every trial before randomisation, in trial order."""
        surface = self.surface_spec
        return [
            randomize.TrialSpec(surface, self.start, self.target, self.placement_for(o, a)) for o, a in self.cells()
        ]

    def controller(self):
        """The scenario's controller: ``Gains.paper()``, its gains file, or its schedule file (``ScheduledGains``)."""
        return control.Gains.paper() if self.gains == "paper" else schedule.load_controller(self.gains)

    def trial_config(self, **overrides) -> trial.TrialConfig:
        """The trial's static settings: this scenario's move budget, each motion phase as long at its timestep."""
        cfg = trial.for_timestep(trial.TrialConfig(max_moves=self.max_moves), self.physics.timestep_s)
        return dataclasses.replace(cfg, **overrides)

    def draw(self, scene) -> trial.TrialParams:
        """Every trial's randomised inputs (:func:`mjx_push.randomize.draw_params`) in ``scene``."""
        return randomize.draw_params(scene, self.trial_specs(), self.controller(), self.randomization, self.seed)


def _push_distance_mm(sc: Scenario) -> float:
    d = np.asarray(frames.work_point_to_base_np(sc.target[:3])) - frames.work_point_to_base_np(sc.start[:3])
    return float(np.linalg.norm(d[:2]))


def check_runs(sc: Scenario) -> None:
    """What the run would reject, rejected now: cells, start-target distance, support and every placement."""
    cells = len(sc.contact_offset_mm) * len(sc.contact_angle_deg)
    if cells > MAX_CELLS or sc.n_trials > MAX_TRIALS:
        raise ValueError(
            f"trials: {cells} cells x {sc.trials} trials = {sc.n_trials}, more than {MAX_TRIALS} "
            f"(or {cells} cells, more than {MAX_CELLS})"
        )
    if _push_distance_mm(sc) < MIN_START_TARGET_MM:
        raise ValueError(
            f"target: {_push_distance_mm(sc):.1f} mm from the start; it must be at least "
            f"{MIN_START_TARGET_MM:g} mm away (twice the {paper.STOP_RADIUS_MM:g} mm stop radius)"
        )
    if sc.physics.support == "mesh" and scene_objects.has_cylinder(sc.object):
        raise ValueError(
            f"physics.support: 'mesh' cannot carry {sc.object.name!r}, which has a cylinder part (MJX "
            "has no cylinder-heightfield collider); use 'feet'"
        )
    if sc.physics.support == "feet":
        try:
            footprint.support_points_mm(sc.object, sc.physics.support_points)
        except ValueError as e:
            raise ValueError(f"physics.support_points: {e}") from None
    check_placements(sc)


def check_placements(sc: Scenario) -> None:
    """Place the object at every cell, and at :data:`JITTER_SDS` jitter sds either side; fail naming the cell."""
    r = sc.randomization
    do, da = JITTER_SDS * r.offset_jitter_mm, JITTER_SDS * r.angle_jitter_deg
    surface = sc.surface_spec
    T = randomize.start_matrix(sc.start, surface)
    rows = [
        (i, j, o + so * do, a + sa * da)
        for i, o in enumerate(sc.contact_offset_mm)
        for j, a in enumerate(sc.contact_angle_deg)
        for so, sa in ((0, 0), (-1, -1), (1, 1), (-1, 1), (1, -1))
    ]
    for i, j, o, a in rows:
        try:
            placement.place_object(T, sc.object, surface, sc.placement_for(o, a))
        except ValueError as e:
            raise ValueError(
                f"contact_offset_mm[{i}] / contact_angle_deg[{j}]: the object cannot be placed at "
                f"offset {o:g} mm, angle {a:g} deg (the cell +-{JITTER_SDS:g} jitter sds): {e}"
            ) from None


def parse_scenario(d: dict, base_dir: Path | None = None) -> Scenario:
    """Validate a scenario mapping; every error names its field and the allowed values."""
    if not isinstance(d, dict):
        raise ScenarioError(f"scenario: expected a mapping at the top level, got {validation.show(d)}")
    if "object" not in d:
        raise ScenarioError("object: required (a built-in name or a custom object)")
    d = {**d, "object": resolve_object(d["object"], base_dir)}  # its errors name the object's own fields
    try:
        return Scenario.model_validate(d, context={"base_dir": base_dir})
    except validation.ValidationError as e:
        raise ScenarioError(validation.describe(e, model=Scenario, root="scenario")) from None


def load_scenario(path) -> Scenario:
    """Read and validate a scenario YAML file."""
    d = validation.read_yaml(path, ScenarioError, "scenario file")
    return parse_scenario(d, base_dir=Path(path).parent)
