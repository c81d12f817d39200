"""Pushed objects as unions of vertical convex prisms and round cylinders.

Every object is a rigid body built from one or more *parts*; each part is a
convex polygon in the object frame's xy-plane extruded along the object's z
axis (:class:`Prism`), or a vertical circular cylinder (:class:`Cylinder`). The object frame has z up
(the supporting surface's normal), and its origin sits on the supporting surface at the area centroid of the object's
footprint (the parts that reach ``z = 0``). With uniform pressure that is the
centre of friction (CoF) the paper's controller steers through.

Why these two: a prism's convex hull is small (2n vertices, faces of at most
n <= 20 vertices), which keeps every sphere-mesh test cheap, and non-convex
objects (a mug with its handle) are several convex parts. Round bodies are
true cylinders: MJX collides the sphere tip with a cylinder geom, so the
contact normal turns smoothly around them, as on the real objects (a polygon
turns it in steps of its exterior angle, which the contact-angle servo chases).
MJX has no cylinder-heightfield collider, so objects with a :class:`Cylinder`
part rest on support feet (the builder's default), never on their meshes.

Polygons given clockwise are reversed to counter-clockwise (documented
convenience for scenario files); anything non-convex, degenerate or with more
than :data:`MAX_VERTICES_PER_PART` vertices raises ``ValueError`` naming the
field. Units: mm, kg, deg; the builder converts to metres at the MuJoCo
boundary.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

#: MJX builds each mesh face as a polygon of at most 20 vertices; a prism's
#: caps have as many vertices as its polygon.
MAX_VERTICES_PER_PART = 20

#: Relative tolerance for convexity / collinearity tests (fraction of the
#: polygon's squared size).
_CONVEX_TOL = 1e-9

_NAME_RE = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")

#: Notch length drawn inward from the outline (paper Figure 11 style), mm.
NOTCH_LENGTH_MM = 12.0


# --- polygon helpers -----------------------------------------------------------


def _cross_z(o, a, b) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def polygon_area_mm2(vertices_mm) -> float:
    """Signed area (shoelace) of a polygon ``(N, 2)``; positive when counter-clockwise."""
    v = np.asarray(vertices_mm, dtype=np.float64)
    x, y = v[:, 0], v[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def polygon_centroid_mm(vertices_mm) -> np.ndarray:
    """Area centroid ``(2,)`` of a simple polygon (either orientation)."""
    v = np.asarray(vertices_mm, dtype=np.float64)
    x, y = v[:, 0], v[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    c = x * yn - xn * y
    a = 0.5 * np.sum(c)
    return np.array([np.sum((x + xn) * c), np.sum((y + yn) * c)]) / (6.0 * a)


def convex_hull_mm(points_mm) -> np.ndarray:
    """Counter-clockwise convex hull ``(M, 2)`` of 2-D points (Andrew's monotone chain)."""
    pts = sorted({(float(p[0]), float(p[1])) for p in np.asarray(points_mm, dtype=np.float64)})
    if len(pts) < 3:
        return np.asarray(pts, dtype=np.float64)

    def half(seq):
        out: list[tuple[float, float]] = []
        for p in seq:
            while len(out) >= 2 and _cross_z(out[-2], out[-1], p) <= 0:
                out.pop()
            out.append(p)
        return out

    lower, upper = half(pts), half(reversed(pts))
    return np.asarray(lower[:-1] + upper[:-1], dtype=np.float64)


def regular_polygon(n: int, circumradius_mm: float, rotation_deg: float = 0.0) -> tuple[tuple[float, float], ...]:
    """Counter-clockwise regular ``n``-gon centred at the origin, first vertex at ``rotation_deg``."""
    if int(n) != n or n < 3 or n > MAX_VERTICES_PER_PART:
        raise ValueError(f"n: must be an integer in [3, {MAX_VERTICES_PER_PART}], got {n!r}")
    if not circumradius_mm > 0:
        raise ValueError(f"circumradius_mm: must be > 0, got {circumradius_mm!r}")
    a0 = math.radians(rotation_deg)
    return tuple(
        (circumradius_mm * math.cos(a0 + 2 * math.pi * k / n), circumradius_mm * math.sin(a0 + 2 * math.pi * k / n))
        for k in range(int(n))
    )


def rounded_rectangle(length_mm: float, width_mm: float, corner_radius_mm: float, corner_segments: int = 2):
    """Counter-clockwise rectangle (``length`` along x) with polygonal rounded corners.

    Each corner arc has ``corner_segments`` straight segments, so the polygon
    has ``4 * (corner_segments + 1)`` vertices (12 by default).
    """
    a, b, r = length_mm / 2.0, width_mm / 2.0, corner_radius_mm
    if not (0 < r < min(a, b)):
        raise ValueError(f"corner_radius_mm: must be in (0, {min(a, b)}), got {r!r}")
    centres = [(a - r, b - r), (-(a - r), b - r), (-(a - r), -(b - r)), (a - r, -(b - r))]
    verts = []
    for k, (cx, cy) in enumerate(centres):
        for s in range(corner_segments + 1):
            ang = math.pi / 2 * (k + s / corner_segments)
            verts.append((cx + r * math.cos(ang), cy + r * math.sin(ang)))
    return tuple(verts)


def _check_convex_ccw(verts: np.ndarray, where: str) -> np.ndarray:
    """Return ``verts`` counter-clockwise, or raise if they are not a strictly convex polygon."""
    n = len(verts)
    if n < 3:
        raise ValueError(f"{where}: needs at least 3 vertices, got {n}")
    if n > MAX_VERTICES_PER_PART:
        raise ValueError(f"{where}: at most {MAX_VERTICES_PER_PART} vertices per part (MJX face limit), got {n}")
    if not np.all(np.isfinite(verts)):
        raise ValueError(f"{where}: vertices must be finite numbers")
    area = polygon_area_mm2(verts)
    scale = float(np.max(np.ptp(verts, axis=0))) ** 2
    if abs(area) <= _CONVEX_TOL * max(scale, 1e-12):
        raise ValueError(f"{where}: polygon has zero area")
    if area < 0:
        verts = verts[::-1].copy()
    for i in range(n):
        o, a, b = verts[i - 1], verts[i], verts[(i + 1) % n]
        if np.allclose(o, a) or np.allclose(a, b):
            raise ValueError(f"{where}: repeated vertex at index {i}")
        if _cross_z(o, a, b) <= _CONVEX_TOL * scale:
            raise ValueError(
                f"{where}: polygon must be strictly convex (no reflex or collinear vertex); "
                f"fails at vertex {i} {tuple(a)}"
            )
    # A strictly-left-turning closed chain can still wind twice (a pentagram):
    # convex iff the turning adds up to one revolution, i.e. the hull has all n vertices.
    if len(convex_hull_mm(verts)) != n:
        raise ValueError(f"{where}: polygon self-intersects (winds more than once)")
    return verts


# --- dataclasses ---------------------------------------------------------------


def _float_array(value, field: str, what: str) -> np.ndarray:
    """``value`` as a float64 array, or ``ValueError`` naming ``field`` and what it must be."""
    try:
        return np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{field}: must be {what} ({e})") from None


class _Extrusion:
    """What every part shares: a vertical extent ``[z_min_mm, z_max_mm]`` over a cross-section of ``area_mm2``."""

    def _set_z(self) -> None:
        zmin, zmax = float(self.z_min_mm), float(self.z_max_mm)
        if not zmin >= 0:
            raise ValueError(f"z_min_mm: must be >= 0 (the object frame's z = 0 is the supporting surface), got {zmin}")
        if not zmax > zmin:
            raise ValueError(f"z_max_mm: must be > z_min_mm = {zmin}, got {zmax}")
        object.__setattr__(self, "z_min_mm", zmin)
        object.__setattr__(self, "z_max_mm", zmax)

    @property
    def height_mm(self) -> float:
        return self.z_max_mm - self.z_min_mm

    @property
    def volume_mm3(self) -> float:
        return self.area_mm2 * self.height_mm


@dataclass(frozen=True)
class Prism(_Extrusion):
    """A vertical convex prism: polygon ``vertices_mm`` (object xy) extruded over ``[z_min_mm, z_max_mm]``.

    Clockwise polygons are reversed to counter-clockwise on construction;
    non-convex or degenerate ones raise ``ValueError``.
    """

    vertices_mm: tuple[tuple[float, float], ...]
    z_min_mm: float
    z_max_mm: float

    def __post_init__(self):
        v = _float_array(self.vertices_mm, "vertices_mm", "a sequence of (x, y) pairs")
        if v.ndim != 2 or v.shape[1] != 2:
            raise ValueError(f"vertices_mm: must be a sequence of (x, y) pairs, got shape {v.shape}")
        v = _check_convex_ccw(v, "vertices_mm")
        object.__setattr__(self, "vertices_mm", tuple((float(x), float(y)) for x, y in v))
        self._set_z()

    @property
    def area_mm2(self) -> float:
        return polygon_area_mm2(self.vertices_mm)

    @property
    def centroid_mm(self) -> np.ndarray:
        return polygon_centroid_mm(self.vertices_mm)

    def shifted(self, dx_mm: float, dy_mm: float) -> Prism:
        return Prism(tuple((x + dx_mm, y + dy_mm) for x, y in self.vertices_mm), self.z_min_mm, self.z_max_mm)


#: Vertices of the polygon inscribed in a :class:`Cylinder` where a polygon
#: stands in for it (outlines, footprint sampling, placement, figures); the
#: physics, the mass properties and the contact geometry use the exact circle.
CYLINDER_OUTLINE_VERTICES = MAX_VERTICES_PER_PART


@dataclass(frozen=True)
class Cylinder(_Extrusion):
    """A vertical circular cylinder: radius ``radius_mm`` about ``centre_mm`` (object xy).

    It spans ``[z_min_mm, z_max_mm]``."""

    centre_mm: tuple[float, float]
    radius_mm: float
    z_min_mm: float
    z_max_mm: float

    def __post_init__(self):
        c = _float_array(self.centre_mm, "centre_mm", "an (x, y) pair")
        if c.shape != (2,) or not np.all(np.isfinite(c)):
            raise ValueError(f"centre_mm: must be a finite (x, y) pair, got {self.centre_mm!r}")
        r = self.radius_mm
        if isinstance(r, bool) or not (isinstance(r, (int, float)) and math.isfinite(r) and r > 0):
            raise ValueError(f"radius_mm: must be a finite number > 0, got {r!r}")
        object.__setattr__(self, "centre_mm", (float(c[0]), float(c[1])))
        object.__setattr__(self, "radius_mm", float(r))
        self._set_z()

    @property
    def area_mm2(self) -> float:
        return math.pi * self.radius_mm**2

    @property
    def centroid_mm(self) -> np.ndarray:
        return np.asarray(self.centre_mm, np.float64)

    @property
    def vertices_mm(self) -> tuple[tuple[float, float], ...]:
        """The inscribed :data:`CYLINDER_OUTLINE_VERTICES`-gon (counter-clockwise), for outlines and sampling."""
        cx, cy = self.centre_mm
        return tuple((cx + x, cy + y) for x, y in regular_polygon(CYLINDER_OUTLINE_VERTICES, self.radius_mm))

    def shifted(self, dx_mm: float, dy_mm: float) -> Cylinder:
        return Cylinder(
            (self.centre_mm[0] + dx_mm, self.centre_mm[1] + dy_mm), self.radius_mm, self.z_min_mm, self.z_max_mm
        )


#: The part types an object is made of.
PART_TYPES = (Prism, Cylinder)


def has_cylinder(spec) -> bool:
    """Whether any part of ``spec`` is a :class:`Cylinder` (it then needs support feet: no cylinder-hfield collider)."""
    return any(isinstance(p, Cylinder) for p in spec.parts)


#: Calibration of the tip-object friction: the rigid-sphere tip's effective coefficient is this times the
#: coefficient assumed for the TacTip's rubber skin on a material (about 1 on hard plastic). One factor for
#: every object, identified on the paper's flat-surface results (a sweep: ``docs/reproduce.md``, *The skin
#: friction*); the curved surfaces and the irregular objects are its out-of-sample check.
SKIN_FRICTION_CALIBRATION = 0.3


def skin_friction(assumed: float) -> float:
    """The model's tip friction for a skin-on-material coefficient ``assumed`` (x ``SKIN_FRICTION_CALIBRATION``)."""
    return round(assumed * SKIN_FRICTION_CALIBRATION, 6)


#: The TacTip skin on hard plastic: the default tip friction of every object (assumed 1.0, calibrated).
SKIN_ON_PLASTIC_FRICTION = skin_friction(1.0)
#: How an object's ``source`` names the calibration after its assumed skin coefficient.
#: How a built-in's source text marks the calibrated skin friction.
CALIBRATED_NOTE = f"(x {SKIN_FRICTION_CALIBRATION:g} calibrated)"


@dataclass(frozen=True)
class ObjectSpec:
    """A pushed object: a union of vertical convex prisms and cylinders with uniform density.

    ``friction`` is the object's sliding coefficient on the polyethylene foam
    (the same foam sheet forms every surface), ``tip_friction`` the TacTip
    skin-object coefficient. ``source`` says what comes from the paper and what
    is assumed.
    """

    name: str
    parts: tuple[Prism | Cylinder, ...]
    mass_kg: float
    friction: float
    tip_friction: float = SKIN_ON_PLASTIC_FRICTION
    rgba: tuple[float, float, float, float] = (0.6, 0.6, 0.6, 1.0)
    source: str = ""
    #: Centre of mass (object frame, mm) when it is known (a mesh's, or measured); None: the parts' at uniform
    #: density (:func:`object_mass_properties`).
    com_mm: tuple[float, float, float] | None = None

    def __post_init__(self):
        object.__setattr__(self, "parts", tuple(self.parts))
        object.__setattr__(self, "rgba", tuple(float(c) for c in self.rgba))
        if self.com_mm is not None:
            com = _float_array(self.com_mm, "com_mm", "3 numbers")
            object.__setattr__(self, "com_mm", tuple(float(c) for c in np.ravel(com)))
        validate_object(self)


def validate_object(spec: ObjectSpec) -> None:
    """Raise ``ValueError`` naming the offending field if ``spec`` is not a valid object."""
    who = f"ObjectSpec {spec.name!r}"
    if not isinstance(spec.name, str) or not _NAME_RE.match(spec.name):
        raise ValueError(f"{who}: name: must match [A-Za-z][A-Za-z0-9_]* (it names MJCF elements)")
    if len(spec.parts) == 0:
        raise ValueError(f"{who}: parts: needs at least one Prism or Cylinder")
    for i, p in enumerate(spec.parts):
        if not isinstance(p, PART_TYPES):
            raise ValueError(f"{who}: parts[{i}]: must be a Prism or a Cylinder, got {type(p).__name__}")
    if not any(p.z_min_mm == 0.0 for p in spec.parts):
        raise ValueError(f"{who}: parts: at least one part must have z_min_mm == 0 (rest on the surface)")
    for fname in ("mass_kg", "friction", "tip_friction"):
        val = getattr(spec, fname)
        if not (isinstance(val, (int, float)) and math.isfinite(val) and val > 0):
            raise ValueError(f"{who}: {fname}: must be a finite number > 0, got {val!r}")
    if len(spec.rgba) != 4 or not all(0.0 <= c <= 1.0 for c in spec.rgba):
        raise ValueError(f"{who}: rgba: must be 4 values in [0, 1], got {spec.rgba!r}")
    if spec.com_mm is not None:
        _check_com(spec, who)


def _check_com(spec: ObjectSpec, who: str) -> None:
    """A given centre of mass must be finite, within the parts' height and above the base's support polygon
    (elsewhere the object would topple at rest)."""
    com = np.asarray(spec.com_mm)
    if com.shape != (3,) or not np.all(np.isfinite(com)):
        raise ValueError(f"{who}: com_mm: must be 3 finite numbers (x, y, z mm), got {spec.com_mm!r}")
    z_top = max(p.z_max_mm for p in spec.parts)
    if not 0.0 < com[2] < z_top:
        raise ValueError(f"{who}: com_mm: z = {com[2]:g} mm must lie within the object's height (0, {z_top:g})")
    z0 = min(p.z_min_mm for p in spec.parts)
    base = convex_hull_mm(np.concatenate([np.asarray(p.vertices_mm) for p in spec.parts if p.z_min_mm == z0]))
    if not inside_convex(base, com[None, :2])[0]:
        raise ValueError(
            f"{who}: com_mm: (x, y) = ({com[0]:g}, {com[1]:g}) mm is outside the base's support "
            "polygon; the object would topple"
        )


# --- derived geometry ----------------------------------------------------------


def footprint_centroid_mm(parts) -> np.ndarray:
    """Area centroid ``(2,)`` of the parts that reach ``z = 0`` (the footprint on the surface)."""
    base = [p for p in parts if p.z_min_mm == 0.0]
    areas = np.array([p.area_mm2 for p in base])
    cents = np.array([p.centroid_mm for p in base])
    return (areas[:, None] * cents).sum(0) / areas.sum()


def recentre_parts(parts, xy_offset_mm=None) -> tuple[Prism, ...]:
    """Shift parts so that the footprint centroid is at the object origin (or by ``-xy_offset_mm``)."""
    off = footprint_centroid_mm(parts) if xy_offset_mm is None else np.asarray(xy_offset_mm, dtype=np.float64)
    return tuple(p.shifted(-float(off[0]), -float(off[1])) for p in parts)


def object_outline_mm(spec: ObjectSpec) -> np.ndarray:
    """Top-view outline ``(N, 2)``: counter-clockwise convex hull of every part's vertices (mm)."""
    return convex_hull_mm(np.concatenate([np.asarray(p.vertices_mm) for p in spec.parts]))


def inside_convex(v: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Which of ``pts`` (k, 2) lie strictly inside the counter-clockwise convex polygon ``v``."""
    e = np.roll(v, -1, axis=0) - v
    rel = pts[:, None, :] - v[None]
    return np.all(e[None, :, 0] * rel[..., 1] - e[None, :, 1] * rel[..., 0] > 1e-9, axis=1)


def polygon_prism(
    name: str,
    vertices_mm,
    height_mm: float,
    mass_kg: float,
    friction: float,
    tip_friction: float = SKIN_ON_PLASTIC_FRICTION,
    rgba=(0.6, 0.6, 0.6, 1.0),
    source: str = "custom prism (scenario file)",
    recentre: bool = True,
) -> ObjectSpec:
    """A one-part prism object from a polygon (either orientation), recentred on its area centroid."""
    if not (isinstance(height_mm, (int, float)) and height_mm > 0):
        raise ValueError(f"height_mm: must be > 0, got {height_mm!r}")
    parts = (Prism(tuple(map(tuple, vertices_mm)), 0.0, float(height_mm)),)
    if recentre:
        parts = recentre_parts(parts)
    return ObjectSpec(name, parts, mass_kg, friction, tip_friction, tuple(rgba), source)


def cylinder_object(
    name: str,
    radius_mm: float,
    height_mm: float,
    mass_kg: float,
    friction: float,
    tip_friction: float = SKIN_ON_PLASTIC_FRICTION,
    rgba=(0.6, 0.6, 0.6, 1.0),
    source: str = "custom cylinder (scenario file)",
) -> ObjectSpec:
    """A one-part round object: a cylinder of ``radius_mm`` centred on the object origin."""
    if not (isinstance(height_mm, (int, float)) and height_mm > 0):
        raise ValueError(f"height_mm: must be > 0, got {height_mm!r}")
    part = Cylinder((0.0, 0.0), radius_mm, 0.0, float(height_mm))
    return ObjectSpec(name, (part,), mass_kg, friction, tip_friction, tuple(rgba), source)
