"""The paper's Experiments 1-3 as trial lists (one batch per object: surfaces and starts vary per trial).

Experiment 1: blue square prism, planar, start 1, contact offsets
(-30..30 mm) x angles (-20, 0, 20 deg) x 10 = 210 trials. Experiment 2: five
prisms x three starts x three surfaces x 10, each with an external corner
centred on the tip. Experiment 3: five irregular objects x 10 random
orientations, start 2, planar, with the paper's beta servo gains zeroed
(:func:`gains_for`). Beyond the paper, :func:`robustness_map`: Experiment 1's
set-up over a dense grid of contact offsets x angles, one trial per point.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from mjx_push import control, paper, randomize, schedule
from mjx_push.placement import Placement
from mjx_push.scenario import Randomization
from mjx_push.scenes import catalog
from mjx_push.scenes import surfaces as scene_surfaces

TARGET_W = paper.TARGET_W
STARTS_W = paper.STARTS_W
EXP1_OFFSETS_MM = paper.EXP1_OFFSETS_MM
EXP1_ANGLES_DEG = paper.EXP1_ANGLES_DEG
SURFACES = ("planar", "convex", "concave")


@dataclasses.dataclass(frozen=True)
class Batch:
    """One compiled batch: an object and its trials, each labelled with its cell."""

    experiment: str
    object: str
    specs: tuple[randomize.TrialSpec, ...]
    cells: tuple[dict, ...]


#: Each experiment's title in reports.
TITLES = {
    "exp1": "Experiment 1: contact offset and angle, blue square, planar",
    "exp2": "Experiment 2: five prisms x three starts x three surfaces",
    "exp3": "Experiment 3: irregular everyday objects, start 2, planar",
    "map": "Robustness map: y_targ over contact offset x angle",
}
#: The robustness map's grid spans Experiment 1's offsets and angles.
MAP_OFFSET_RANGE_MM = (EXP1_OFFSETS_MM[0], EXP1_OFFSETS_MM[-1])
MAP_ANGLE_RANGE_DEG = (EXP1_ANGLES_DEG[0], EXP1_ANGLES_DEG[-1])
#: Experiment names, in run order.
EXPERIMENTS = ("exp1", "exp2", "exp3", "map")


def slope_at_target_deg(surface) -> float:
    """How steep (deg, unsigned) ``surface`` (a kind or ``SurfaceSpec``) is under the experiments' target."""
    return abs(float(scene_surfaces.slope_deg(surface, TARGET_W[2])))


def exp1(trials: int = 10, offsets=EXP1_OFFSETS_MM, angles=EXP1_ANGLES_DEG) -> list[Batch]:
    specs, cells = [], []
    for off in offsets:
        for ang in angles:
            for _ in range(trials):
                specs.append(randomize.TrialSpec("planar", STARTS_W["start1"], TARGET_W, Placement("face", off, ang)))
                cells.append({"offset_mm": off, "angle_deg": ang})
    return [Batch("exp1", "blue_square", tuple(specs), tuple(cells))]


def exp2(trials: int = 10, objects=catalog.PRISM_OBJECTS, surfaces=SURFACES, starts=tuple(STARTS_W)) -> list[Batch]:
    out = []
    for name in objects:
        specs, cells = [], []
        for surface in surfaces:
            for start in starts:
                pose = STARTS_W[start]
                for _ in range(trials):
                    specs.append(randomize.TrialSpec(surface, pose, TARGET_W, Placement("corner")))
                    cells.append({"surface": surface, "start": start})
        out.append(Batch("exp2", name, tuple(specs), tuple(cells)))
    return out


def exp3(trials: int = 10, seed: int = 3, objects=catalog.IRREGULAR_OBJECTS) -> list[Batch]:
    # Orientations are drawn for the built-in objects in their fixed order (then any others), so a run of a
    # subset (e.g. one process per object) gets the same orientations for each object as the full run.
    rng = np.random.default_rng(seed)
    order = list(catalog.IRREGULAR_OBJECTS) + [n for n in objects if n not in catalog.IRREGULAR_OBJECTS]
    yaws_of = {name: rng.uniform(-180.0, 180.0, trials) for name in order}
    out = []
    for name in objects:
        yaws = yaws_of[name]
        specs = tuple(
            randomize.TrialSpec("planar", STARTS_W["start2"], TARGET_W, Placement("yaw", 0.0, float(y))) for y in yaws
        )
        out.append(Batch("exp3", name, specs, tuple({"yaw_deg": float(y)} for y in yaws)))
    return out


def robustness_map(
    n_offsets: int = 41, n_angles: int = 41, object: str = "blue_square", surface: str = "planar", start: str = "start1"
) -> list[Batch]:
    """Experiment 1's push over an ``n_offsets x n_angles`` grid of contact offsets and angles, one trial a point."""
    offsets = np.linspace(*MAP_OFFSET_RANGE_MM, n_offsets) if n_offsets > 1 else np.zeros(1)
    angles = np.linspace(*MAP_ANGLE_RANGE_DEG, n_angles) if n_angles > 1 else np.zeros(1)
    specs, cells = [], []
    for off in offsets:
        for ang in angles:
            place = Placement("face", float(off), float(ang))
            specs.append(randomize.TrialSpec(surface, STARTS_W[start], TARGET_W, place))
            cells.append({"offset_mm": float(off), "angle_deg": float(ang)})
    return [Batch("map", object, tuple(specs), tuple(cells))]


def gains_for(experiment: str, base: control.Gains | schedule.ScheduledGains | None = None):
    """Table 1's gains (or ``base``); for Experiment 3 with the fifth diagonal elements of kp and ki (beta) zeroed.

    The paper (Section III.E): for irregular objects, pitching was "prevented here by zeroing the
    corresponding elements of the tactile servoing gains, i.e., the fifth diagonal elements of Kp and Ki".
    A gain schedule (``base`` with ``near`` and ``far`` sets) has both sets zeroed.
    """
    g = control.Gains.paper() if base is None else base
    if experiment != "exp3":
        return g
    if schedule.is_scheduled(g):
        return g.replace(near=gains_for(experiment, g.near), far=gains_for(experiment, g.far))
    return g.replace(kp=g.kp.at[4].set(0.0), ki=g.ki.at[4].set(0.0))


def randomization_for(experiment: str) -> Randomization:
    """Default domain randomisation; the robustness map drops the offset/angle jitter (the grid is the variable)."""
    if experiment == "map":
        return Randomization().replace(offset_jitter_mm=0.0, angle_jitter_deg=0.0)
    return Randomization()
