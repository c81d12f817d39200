"""Randomly generated convex prisms: objects no built-in is, drawn from a seed, for tuning that generalises.

A spec's sampled group (:mod:`mjx_push.tuning.groups`) may ask for ``generated: {count: 8, ...}``: each object
is an irregular convex polygon (``sides`` corners at jittered angles and radii around a circle of a drawn
circumradius, then its convex hull) extruded to a drawn height, with a mass from a drawn density and a drawn
foam friction (:func:`mjx_push.scenes.objects.polygon_prism`). A shape is redrawn until the tip can push one of
its faces: every edge at least :data:`MIN_EDGE_MM` long and the footprint's inradius at least
:data:`MIN_INRADIUS_MM`. The same seed gives the same objects; names carry the group's label, so objects of
different groups never share a name.
"""

from __future__ import annotations

import math
from typing import Annotated

import numpy as np
from pydantic import BeforeValidator, Field, model_validator

from mjx_push import validation
from mjx_push.scenes import catalog
from mjx_push.scenes import objects as scene_objects
from mjx_push.validation import F32, Strict, Vec

#: A generated footprint's shortest edge (mm): shorter faces would put the 20 mm tip on a corner.
MIN_EDGE_MM = 15.0
#: The footprint's smallest distance from its centroid to an edge (mm): thinner bodies topple or slip past.
MIN_INRADIUS_MM = 15.0
#: Angular jitter of each corner, as a share of the even spacing 2 pi / sides.
ANGLE_JITTER = 0.35
#: Redraws allowed per object before the ranges are called infeasible.
MAX_ATTEMPTS = 200


class GeneratedObjects(Strict):
    """How a group's random convex prisms are drawn; each range ``[lo, hi]`` is sampled uniformly.

    * ``count``: objects to generate; ``sides``: the corner count's range (3-12);
    * ``circumradius_mm``: the circle the corners sit near (they are drawn at ``radius_jitter`` x it to it);
    * ``height_mm``, ``density_g_cm3`` (the mass follows from the volume), ``friction`` (object on foam);
    * ``tip_friction``: the TacTip skin on it (default the built-ins' calibrated value).
    """

    count: int = Field(8, ge=1, le=1000)
    sides: Annotated[tuple[int, int], BeforeValidator(validation.as_tuple)] = (3, 8)
    circumradius_mm: Vec = (35.0, 60.0)
    radius_jitter: F32 = Field(0.75, ge=0.3, le=1.0)
    height_mm: Vec = (40.0, 60.0)
    density_g_cm3: Vec = (0.3, 0.7)
    friction: Vec = (0.4, 0.6)
    tip_friction: F32 = Field(scene_objects.SKIN_ON_PLASTIC_FRICTION, gt=0.0, le=5.0)

    @model_validator(mode="after")
    def _ranges(self):
        checks = (
            ("sides", 3, 12),
            ("circumradius_mm", 20.0, 150.0),
            ("height_mm", 10.0, 300.0),
            ("density_g_cm3", 0.05, 5.0),
            ("friction", 0.05, 2.0),
        )
        for name, lo, hi in checks:
            v = getattr(self, name)
            if len(v) != 2 or not lo <= v[0] <= v[1] <= hi:
                raise ValueError(f"{name}: expected [lo, hi] with {lo:g} <= lo <= hi <= {hi:g}, got {list(v)}")
        return self

    def replace(self, **changes) -> GeneratedObjects:
        return GeneratedObjects.model_validate({**dict(self), **changes})


def _uniform(rng: np.random.Generator, pair) -> float:
    lo, hi = pair
    return float(lo if lo == hi else rng.uniform(lo, hi))


def _inradius_mm(v: np.ndarray) -> float:
    """Smallest distance from the area centroid to an edge line of the convex polygon ``v`` (counter-clockwise)."""
    c = scene_objects.polygon_centroid_mm(v)
    e = np.roll(v, -1, axis=0) - v
    n = np.stack([e[:, 1], -e[:, 0]], 1) / np.linalg.norm(e, axis=1, keepdims=True)
    return float(np.min(np.sum((v - c) * n, 1)))


def footprint(rng: np.random.Generator, g: GeneratedObjects) -> np.ndarray:
    """One generated footprint ``(k, 2)`` (mm, counter-clockwise, convex), or ``ValueError`` if the ranges allow
    none that the tip can push."""
    for _ in range(MAX_ATTEMPTS):
        n = int(rng.integers(g.sides[0], g.sides[1] + 1))
        r = _uniform(rng, g.circumradius_mm)
        base = 2 * math.pi * np.arange(n) / n + rng.uniform(0, 2 * math.pi)
        ang = base + rng.uniform(-ANGLE_JITTER, ANGLE_JITTER, n) * 2 * math.pi / n
        rad = r * rng.uniform(g.radius_jitter, 1.0, n)
        pts = np.stack([rad * np.cos(ang), rad * np.sin(ang)], 1)
        hull = scene_objects.convex_hull_mm(pts)
        if len(hull) < 3:
            continue
        edges = np.linalg.norm(np.roll(hull, -1, axis=0) - hull, axis=1)
        if edges.min() >= MIN_EDGE_MM and _inradius_mm(hull) >= MIN_INRADIUS_MM:
            return hull
    raise ValueError(
        f"no convex footprint with edges >= {MIN_EDGE_MM:g} mm and an inradius >= "
        f"{MIN_INRADIUS_MM:g} mm in {MAX_ATTEMPTS} draws; widen circumradius_mm or sides"
    )


def generate(g: GeneratedObjects, seed: int, label: str) -> tuple[scene_objects.ObjectSpec, ...]:
    """``g.count`` objects named ``{label}_gen{k}``, every draw from ``seed``."""
    rng = np.random.default_rng([int(seed), 29])
    out = []
    for k in range(g.count):
        v = footprint(rng, g)
        h = _uniform(rng, g.height_mm)
        rho = _uniform(rng, g.density_g_cm3)
        mu = _uniform(rng, g.friction)
        area = scene_objects.polygon_area_mm2(v)
        mass = round(area * h * rho * 1e-6, 4)
        colour = tuple(float(c) for c in rng.uniform(0.3, 0.9, 3)) + (1.0,)
        out.append(
            scene_objects.polygon_prism(
                f"{label}_gen{k}",
                np.round(v, 3),
                round(h, 3),
                mass,
                round(mu, 4),
                g.tip_friction,
                colour,
                source=f"generated convex prism ({len(v)} sides, seed {seed}, object {k})",
            )
        )
    return tuple(out)


def fingerprint(obj: scene_objects.ObjectSpec) -> tuple:
    """What makes two objects the same to a held-out check: their parts' geometry (to 0.01 mm) and mass."""
    parts = []
    for p in obj.parts:
        if isinstance(p, scene_objects.Cylinder):
            geom = (*np.round(p.centre_mm, 2).tolist(), round(p.radius_mm, 2))
        else:
            geom = tuple(np.round(np.asarray(p.vertices_mm), 2).ravel().tolist())
        parts.append((type(p).__name__, geom, round(p.z_min_mm, 2), round(p.z_max_mm, 2)))
    return tuple(parts), round(obj.mass_kg, 4)


def is_builtin(obj: scene_objects.ObjectSpec) -> bool:
    return catalog.BUILTIN_OBJECTS.get(obj.name) == obj
