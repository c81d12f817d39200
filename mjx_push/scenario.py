"""Scenario files: users' own push experiments, in YAML, validated before any simulation.

Example (every key but ``object`` optional; defaults are the paper's
Experiment 1 set-up)::

    name: my_push
    surface: planar                 # planar | convex | concave
    object: blue_square             # a built-in name, or a custom prism or cylinder:
    #  object: {name: wedge, vertices_mm: [[-30,-20],[30,-20],[0,40]], height_mm: 50,
    #           mass_kg: 0.15, friction: 0.5, tip_friction: 0.3}
    #  object: {name: can, radius_mm: 33, height_mm: 120, mass_kg: 0.2, friction: 0.4}
    start: [0, 0, 0, 0, 0, 0]       # sensor start, work frame (mm, deg); (y, z) on the foam:
    target: [0, 200, 400, 0, 0, 0]  #   y in [-300, 500], z in [-200, 600] mm (scenes.surfaces.surface_extent)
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

On a curved surface the start height (work x) is raised by the surface's
height at the start, as the paper did.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any


from mjx_push import placement as placement_mod
from mjx_push.scenes import objects as scene_objects
from mjx_push.scenes import surfaces as scene_surfaces
from mjx_push.yamlio import read_yaml

PERCEPTIONS = ("oracle", "cnn")


class ScenarioError(ValueError):
    """A scenario file or mapping is invalid; the message names the field."""


@dataclasses.dataclass(frozen=True)
class Randomization:
    """Per-trial domain randomisation (all drawn from the scenario seed).

    Friction and mass are scaled by ``1 + N(0, rel_sd)`` (clipped to
    [0.5, 1.5]); the centre of mass moves by ``N(0, com_offset_sd_mm)`` in
    the object's horizontal plane; the placement's offset and angle get
    ``N(0, jitter)``; perception noise is the paper's CNN error times
    ``perception_noise_scale``. ``tip_friction_scale`` multiplies the
    object's tip friction before that draw (1: the calibrated default;
    1 / ``scenes.objects.SKIN_FRICTION_CALIBRATION`` = 3.33: the assumed
    skin coefficients, e.g. for the curved surfaces: ``docs/reproduce.md``).
    """

    friction_rel_sd: float = 0.1
    mass_rel_sd: float = 0.1
    com_offset_sd_mm: float = 2.0
    offset_jitter_mm: float = 1.0
    angle_jitter_deg: float = 1.0
    perception_noise_scale: float = 1.0
    tip_friction_scale: float = 1.0


@dataclasses.dataclass(frozen=True)
class Physics:
    """MJX model settings exposed for speed/accuracy trade-offs (solver iterations, timestep)."""

    timestep_s: float = 0.005
    #: Newton iterations: at 4 (and 4 line-search iterations) an early physics pushed unevenly in
    #: float32 (the object alternately stuck and over-slid on the foam); at 10 it tracks C MuJoCo. At
    #: the current physics 4/6 keeps the default's accuracy and runs 1.55x as fast on a GPU
    #: (benchmarks/RESULTS.md, *Speed settings against accuracy on one H200*).
    iterations: int = 10
    ls_iterations: int = 10
    #: Time constant (s) of the soft TacTip-object contact (MuJoCo solref, damping ratio 1):
    #: sets the gel's indentation while pushing. In Experiment 1 on the GPU (benchmarks/results/) 0.045 s
    #: gave a mean depth of 2.67 mm at the observation and no lost contact; 0.0175 s gave 0.11 mm and
    #: lost contact in 15 % of trials.
    tip_timeconst_s: float = 0.045
    #: Friction cone. ``elliptic`` (default): under the pyramidal cone MuJoCo's friction shares the soft
    #: TacTip contact's normal softness and the pushed face creeps back under the tip by ~2/3 of every
    #: target-alignment move (``benchmarks/tip_creep.py``: 0.66 of 1.04 mm a move; elliptic 0.12 mm).
    #: ``pyramidal`` is the one with finite forward-mode tangents in MJX 3.17 (``jax.jvp`` through a
    #: trial, the tuner's pathwise estimator); the elliptic cone's tangents are NaN.
    cone: str = "elliptic"
    #: Tip-object contact dimensionality: 3 = point contact with sliding friction; 4 (default) adds the
    #: skin patch's torsional friction (5 mm); 6 also rolling friction of ``tip_rolling_mm``, the patch
    #: resisting the pushed face rolling about the tip (scenes/builder.py SceneOptions).
    tip_condim: int = 4
    tip_rolling_mm: float = 0.1
    #: How the object rests on the foam: ``feet`` (``support_points`` equal-area support spheres, close to
    #: the uniform pressure of a flat base) or ``mesh`` (MJX keeps only the footprint's 4 extreme corners).
    support: str = "feet"
    support_points: int = 9


@dataclasses.dataclass(frozen=True)
class Sheet:
    """The foam sheet bent over the former for the curved surfaces (the planar one ignores it).

    The paper gives the rise (45 mm) but not the length; the default length is calibrated
    (``scenes.surfaces.DEFAULT_SHEET_LENGTH_MM``, ``docs/reproduce.md``). Set both to model your own former.
    """

    length_mm: float = scene_surfaces.DEFAULT_SHEET_LENGTH_MM
    rise_mm: float = scene_surfaces.PAPER_SAGITTA_MM

    def surfaces(self) -> dict:
        """``{kind: scenes.surfaces.SurfaceSpec}`` for this sheet (``ValueError`` naming the field if out of range)."""
        return scene_surfaces.bent_surfaces(self.length_mm, self.rise_mm)

    @property
    def is_default(self) -> bool:
        return self == Sheet()


def parse_sheet(v, field: str = "sheet", error=None) -> Sheet:
    """A :class:`Sheet` from a mapping ``{length_mm, rise_mm}`` (None: the default), checked; errors name
    ``field.length_mm`` / ``field.rise_mm`` and are raised as ``error`` (default :class:`ScenarioError`)."""
    error = error or ScenarioError
    try:
        sheet = _dataclass_from(Sheet, v, field)
    except ScenarioError as e:
        raise error(str(e)) from None
    try:
        sheet.surfaces()
    except ValueError as e:
        msg = str(e).replace("sheet_length_mm", "length_mm")
        raise error(f"{field}.{msg}") from None
    return sheet


@dataclasses.dataclass(frozen=True)
class Scenario:
    name: str
    surface: str
    object: Any  # scenes.objects.ObjectSpec
    start: tuple[float, ...]
    target: tuple[float, ...]
    placement: str
    contact_offset_mm: tuple[float, ...]
    contact_angle_deg: tuple[float, ...]
    trials: int
    seed: int
    perception: str
    gains: str
    max_moves: int
    randomization: Randomization
    physics: Physics
    sheet: Sheet = Sheet()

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

    def placement_for(self, offset_mm, angle_deg) -> placement_mod.Placement:
        return placement_mod.Placement(mode=self.placement, offset_mm=float(offset_mm), angle_deg=float(angle_deg))


_TOP_KEYS = {
    "name", "surface", "object", "start", "target", "placement", "contact_offset_mm", "contact_angle_deg",
    "trials", "seed", "perception", "gains", "max_moves", "randomization", "physics", "sheet",
}
_CUSTOM_OBJECT_KEYS = {"name", "vertices_mm", "radius_mm", "height_mm", "mass_kg", "friction", "tip_friction", "rgba"}


def _number(v, field):
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ScenarioError(f"{field}: expected a number, got {v!r}")
    return float(v)


def _int(v, field, lo=None, hi=None):
    if isinstance(v, bool) or not isinstance(v, int):
        raise ScenarioError(f"{field}: expected an integer, got {v!r}")
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        raise ScenarioError(f"{field}: must be in [{lo}, {hi}], got {v}")
    return v


def _pose(v, field):
    if not isinstance(v, (list, tuple)) or len(v) != 6:
        raise ScenarioError(f"{field}: expected a pose [x, y, z (mm), alpha, beta, gamma (deg)], got {v!r}")
    return tuple(_number(x, f"{field}[{i}]") for i, x in enumerate(v))


def off_foam(pose, field: str) -> str | None:
    """Why work ``pose`` (mm, deg) cannot be a start or target: its (y, z) off the foam sheet; None if it is on it.

    Every surface is one heightfield of fixed extent (``scenes.surfaces.surface_extent``); a target beyond it
    would ask the object to leave the foam, and a start beyond it puts the tip over nothing.
    """
    ext = scene_surfaces.surface_extent()
    if bool(ext.contains(pose[1], pose[2])):
        return None
    (y0, y1), (z0, z1) = ext.y_range_w_mm, ext.z_range_w_mm
    return (f"{field}: work (y, z) = ({pose[1]:g}, {pose[2]:g}) mm is off the foam surface, which spans "
            f"y in [{y0:g}, {y1:g}] and z in [{z0:g}, {z1:g}] mm")


def _on_foam(v, field):
    pose = _pose(v, field)
    why = off_foam(pose, field)
    if why:
        raise ScenarioError(why)
    return pose


def _list_of_numbers(v, field):
    vals = v if isinstance(v, (list, tuple)) else [v]
    if len(vals) == 0:
        raise ScenarioError(f"{field}: must not be empty")
    return tuple(_number(x, f"{field}[{i}]") for i, x in enumerate(vals))


def _dataclass_from(cls, v, field):
    if v is None:
        return cls()
    if not isinstance(v, dict):
        raise ScenarioError(f"{field}: expected a mapping, got {v!r}")
    names = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(v) - set(names))
    if unknown:
        raise ScenarioError(f"{field}: unknown key(s) {unknown}; allowed: {sorted(names)}")
    out = {}
    for k, x in v.items():
        if k == "cone":
            if x not in ("pyramidal", "elliptic"):
                raise ScenarioError(f"{field}.cone: {x!r} is not one of ['pyramidal', 'elliptic']")
            out[k] = x
        elif k == "support":
            if x not in ("feet", "mesh"):
                raise ScenarioError(f"{field}.support: {x!r} is not one of ['feet', 'mesh']")
            out[k] = x
        elif k == "support_points" and (isinstance(x, bool) or not isinstance(x, int) or not 3 <= x <= 32):
            raise ScenarioError(f"{field}.support_points: expected an integer in [3, 32], got {x!r}")
        elif k == "tip_condim":
            if x not in (3, 4, 6) or isinstance(x, bool):
                raise ScenarioError(f"{field}.tip_condim: {x!r} is not one of [3, 4, 6]")
            out[k] = int(x)
        elif names[k].type in ("int", int):
            out[k] = _int(x, f"{field}.{k}", lo=1)
        else:
            out[k] = _number(x, f"{field}.{k}")
            if out[k] < 0:
                raise ScenarioError(f"{field}.{k}: must be >= 0, got {out[k]}")
    obj = cls(**out)
    if isinstance(obj, Randomization) and not obj.tip_friction_scale > 0:
        raise ScenarioError(f"{field}.tip_friction_scale: must be > 0, got {obj.tip_friction_scale}")
    if isinstance(obj, Physics) and not (1e-4 <= obj.timestep_s <= 0.05):
        raise ScenarioError(f"{field}.timestep_s: must be in [0.0001, 0.05] s, got {obj.timestep_s}")
    if isinstance(obj, Physics) and not (2 * obj.timestep_s <= obj.tip_timeconst_s <= 1.0):
        raise ScenarioError(f"{field}.tip_timeconst_s: must be in [2 * timestep_s, 1.0] s, got {obj.tip_timeconst_s}")
    return obj


def _object(v):
    if isinstance(v, str):
        if v not in scene_objects.BUILTIN_OBJECTS:
            raise ScenarioError(f"object: unknown built-in {v!r}; allowed: {sorted(scene_objects.BUILTIN_OBJECTS)} "
                                "or a custom prism mapping")
        return scene_objects.BUILTIN_OBJECTS[v]
    if not isinstance(v, dict):
        raise ScenarioError(f"object: expected a built-in name or a mapping, got {v!r}")
    unknown = sorted(set(v) - _CUSTOM_OBJECT_KEYS)
    if unknown:
        raise ScenarioError(f"object: unknown key(s) {unknown}; allowed: {sorted(_CUSTOM_OBJECT_KEYS)}")
    if ("vertices_mm" in v) == ("radius_mm" in v):
        raise ScenarioError("object: a custom object needs exactly one of vertices_mm (a prism) or radius_mm (a cylinder)")
    for k in ("height_mm", "mass_kg", "friction"):
        if k not in v:
            raise ScenarioError(f"object.{k}: required for a custom object")
    kw = {k: v[k] for k in ("tip_friction", "rgba") if k in v}
    try:
        if "radius_mm" in v:
            return scene_objects.cylinder_object(
                str(v.get("name", "custom")), _number(v["radius_mm"], "object.radius_mm"),
                _number(v["height_mm"], "object.height_mm"), _number(v["mass_kg"], "object.mass_kg"),
                _number(v["friction"], "object.friction"), **kw)
        return scene_objects.polygon_prism(
            str(v.get("name", "custom")),
            [tuple(_number(c, f"object.vertices_mm[{i}]") for c in p) for i, p in enumerate(v["vertices_mm"])],
            _number(v["height_mm"], "object.height_mm"),
            _number(v["mass_kg"], "object.mass_kg"),
            _number(v["friction"], "object.friction"),
            **kw,
        )
    except ScenarioError:
        raise
    except (ValueError, TypeError) as e:
        raise ScenarioError(f"object: {e}") from None


def parse_scenario(d: dict, base_dir: Path | None = None) -> Scenario:
    """Validate a scenario mapping; every error names its field and the allowed values."""
    if not isinstance(d, dict):
        raise ScenarioError(f"scenario: expected a mapping at the top level, got {type(d).__name__}")
    unknown = sorted(set(d) - _TOP_KEYS)
    if unknown:
        raise ScenarioError(f"scenario: unknown key(s) {unknown}; allowed: {sorted(_TOP_KEYS)}")
    if "object" not in d:
        raise ScenarioError("object: required (a built-in name or a custom prism)")
    surface = d.get("surface", "planar")
    if surface not in scene_surfaces.SURFACE_KINDS:
        raise ScenarioError(f"surface: {surface!r} is not one of {list(scene_surfaces.SURFACE_KINDS)}")
    placement = d.get("placement", "face")
    if placement not in placement_mod.PLACEMENT_MODES:
        raise ScenarioError(f"placement: {placement!r} is not one of {list(placement_mod.PLACEMENT_MODES)}")
    perception = d.get("perception", "oracle")
    if perception not in PERCEPTIONS:
        raise ScenarioError(f"perception: {perception!r} is not one of {list(PERCEPTIONS)}")
    gains = d.get("gains", "paper")
    if not isinstance(gains, str):
        raise ScenarioError(f"gains: expected 'paper' or a path to a gains or schedule file, got {gains!r}")
    if gains != "paper":
        p = Path(gains)
        if not p.is_absolute() and base_dir is not None:
            p = base_dir / p
        if not p.is_file():
            raise ScenarioError(f"gains: file not found: {p}")
        from mjx_push import schedule

        try:
            schedule.load_controller(p)
        except (ValueError, OSError, TypeError) as e:
            raise ScenarioError(f"gains: {p}: {e}") from None
        gains = str(p)
    name = d.get("name", "scenario")
    if not isinstance(name, str) or not name:
        raise ScenarioError(f"name: expected a non-empty string, got {name!r}")
    obj = _object(d["object"])
    physics = _dataclass_from(Physics, d.get("physics"), "physics")
    if physics.support == "mesh" and scene_objects.has_cylinder(obj):
        raise ScenarioError(f"physics.support: 'mesh' cannot carry {obj.name!r}, which has a cylinder part (MJX has no "
                            "cylinder-heightfield collider); use 'feet'")
    return Scenario(
        name=name,
        surface=surface,
        object=obj,
        start=_on_foam(d.get("start", [0, 0, 0, 0, 0, 0]), "start"),
        target=_on_foam(d.get("target", [0, 200, 400, 0, 0, 0]), "target"),
        placement=placement,
        contact_offset_mm=_list_of_numbers(d.get("contact_offset_mm", 0.0), "contact_offset_mm"),
        contact_angle_deg=_list_of_numbers(d.get("contact_angle_deg", 0.0), "contact_angle_deg"),
        trials=_int(d.get("trials", 10), "trials", lo=1, hi=1_000_000),
        seed=_int(d.get("seed", 0), "seed", lo=0),
        perception=perception,
        gains=gains,
        max_moves=_int(d.get("max_moves", 250), "max_moves", lo=1, hi=100_000),
        randomization=_dataclass_from(Randomization, d.get("randomization"), "randomization"),
        physics=physics,
        sheet=parse_sheet(d.get("sheet")),
    )


def load_scenario(path) -> Scenario:
    """Read and validate a scenario YAML file."""
    d = read_yaml(path, ScenarioError, "scenario file")
    return parse_scenario(d, base_dir=Path(path).parent)
