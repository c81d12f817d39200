"""Drawing a spec's trials: grid groups' cells, and sampled groups' trials from their distributions.

:func:`draw_parts` draws the training groups first, then the held-out ones and then the report's, each sampled
group redrawing any start or target within ``separation_mm`` of one an earlier part drew (so held-out
starts and targets are never training ones, nor the report's the held-out ones). Every draw comes from the
group's seed: the same spec gives the same trials.

Geometry (work frame, mm and degrees; :mod:`mjx_push.frames`): the sensor's axis points along ``(-sin a, cos a)``
in the work (y, z) plane for a start heading ``a``, so a target at angle ``phi = atan2(dy, dz)`` from the start
has the bearing ``phi + a``: a drawn bearing ``b`` sets ``a = b - phi``.
"""

from __future__ import annotations

import math

import numpy as np

from mjx_push import placement as placement_mod
from mjx_push import scenario
from mjx_push.scenes import surfaces as scene_surfaces

from .groups import LABELS, PARTS, Cell, ScenarioGroup, grid_cells, pose_label

#: Draws allowed per start or target before a region is called too small.
MAX_TRIES = 10_000


def wrap_deg(a: float) -> float:
    return (a + 180.0) % 360.0 - 180.0


class Excluded:
    """Work (y, z) points a part's draws keep ``separation_mm`` away from."""

    def __init__(self, separation_mm: float):
        self.sep = float(separation_mm)
        self.points = np.zeros((0, 2))

    def add(self, yz) -> None:
        self.points = np.concatenate([self.points, np.asarray(yz, np.float64).reshape(-1, 2)])

    def near(self, y: float, z: float) -> bool:
        if not len(self.points) or self.sep <= 0:
            return False
        return bool(np.min(np.hypot(self.points[:, 0] - y, self.points[:, 1] - z)) < self.sep)


def _in_foam(rng, margin: float):
    ext = scene_surfaces.surface_extent()
    (y0, y1), (z0, z1) = ext.y_range_w_mm, ext.z_range_w_mm
    return float(rng.uniform(y0 + margin, y1 - margin)), float(rng.uniform(z0 + margin, z1 - margin))


def _draw_start_yz(rng, region, excluded: Excluded, where: str, target=None):
    """A start's (y, z); with a fixed ``target`` at least ``scenario.MIN_START_TARGET_MM`` from it."""
    for _ in range(MAX_TRIES):
        y, z = _in_foam(rng, region.margin_mm)
        far = target is None or math.hypot(y - target[1], z - target[2]) >= scenario.MIN_START_TARGET_MM
        if far and not excluded.near(y, z):
            return round(y, 1), round(z, 1)
    raise ValueError(
        f"{where}.start_region: no start {excluded.sep:g} mm from every earlier part's start in "
        f"{MAX_TRIES} draws; lower heldout_separation_mm or the margin"
    )


def _draw_target_yz(rng, region, start_yz, excluded: Excluded, where: str):
    lo, hi = region.distance_mm
    for _ in range(MAX_TRIES):
        y, z = _in_foam(rng, region.margin_mm)
        d = math.hypot(y - start_yz[0], z - start_yz[1])
        if lo <= d <= hi and not excluded.near(y, z):
            return round(y, 1), round(z, 1)
    raise ValueError(
        f"{where}.target_region: no target {lo:g}-{hi:g} mm from a start, on the foam inside "
        f"{region.margin_mm:g} mm and {excluded.sep:g} mm from earlier parts' targets in "
        f"{MAX_TRIES} draws; widen distance_mm or lower the margins"
    )


def _choice(rng, values):
    return values[int(rng.integers(len(values)))]


def _value(rng, rng_pair, choices) -> float:
    if rng_pair is not None:
        lo, hi = rng_pair
        return round(float(rng.uniform(lo, hi)), 3) if hi > lo else float(lo)
    return float(_choice(rng, choices))


def _start_and_target(rng, g: ScenarioGroup, starts_ex: Excluded, targets_ex: Excluded, where: str):
    """One trial's ``(start name, start pose, target pose)``."""
    if g.start_region is None:
        name, start = _choice(rng, g.starts)
        start_yz = (start[1], start[2])
    else:
        fixed = None if g.target_region is not None else g.target
        start_yz, start, name = _draw_start_yz(rng, g.start_region, starts_ex, where, fixed), None, None
    if g.target_region is None:
        target = tuple(g.target)
    else:
        ty, tz = _draw_target_yz(rng, g.target_region, start_yz, targets_ex, where)
        target = (0.0, ty, tz, 0.0, 0.0, 0.0)
    if start is None:
        phi = math.degrees(math.atan2(target[1] - start_yz[0], target[2] - start_yz[1]))
        bearing = float(rng.uniform(*g.start_region.bearing_deg))
        start = (0.0, start_yz[0], start_yz[1], round(wrap_deg(bearing - phi), 2), 0.0, 0.0)
        name = pose_label(start)
    return name, start, target


def sampled_cells(g: ScenarioGroup, label: str, starts_ex: Excluded, targets_ex: Excluded, where: str):
    """The ``g.sample`` trials of a sampled group, with balanced objects and surfaces."""
    rng = np.random.default_rng([int(g.seed), 23])
    objects = g.objects_for(label)
    combos = [(o, s) for o in objects for s in g.surfaces]
    q, r = divmod(g.sample, len(combos))  # every pair q times, r of them once more
    order = rng.permutation(
        np.concatenate([np.tile(np.arange(len(combos)), q), rng.choice(len(combos), r, replace=False)]).astype(int)
    )
    out = []
    for k in order:
        obj, surface = combos[int(k)]
        name, start, target = _start_and_target(rng, g, starts_ex, targets_ex, where)
        pl = placement_mod.Placement(
            g.placement,
            _value(rng, g.contact_offset_range_mm, g.contact_offset_mm),
            _value(rng, g.contact_angle_range_deg, g.contact_angle_deg),
        )
        out.append(Cell(obj, surface, name, start, target, pl))
    return out


def draw_parts(groups: dict, separation_mm: float) -> dict[str, list[list[Cell]]]:
    """``{part: [cells of each group]}`` for ``groups`` (``{part: (ScenarioGroup, ...)}``), parts in the order of
    :data:`~mjx_push.tuning.groups.PARTS`; a later part's sampled starts and targets keep ``separation_mm`` from
    every earlier part's."""
    starts_ex, targets_ex = Excluded(separation_mm), Excluded(separation_mm)
    out = {}
    for part in PARTS:
        drawn = []
        for i, g in enumerate(groups.get(part, ())):
            label = f"{LABELS[part]}{i}"
            where = f"{part}[{i}]"
            cells = sampled_cells(g, label, starts_ex, targets_ex, where) if g.sampled else grid_cells(g, label)
            drawn.append(cells)
        for cells in drawn:  # a part's groups exclude the earlier parts' points only, not each other's
            starts_ex.add([(c.start[1], c.start[2]) for c in cells])
            targets_ex.add([(c.target[1], c.target[2]) for c in cells])
        out[part] = drawn
    return out
