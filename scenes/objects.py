"""Pushed objects as unions of vertical convex prisms and round cylinders.

Every object is a rigid body built from one or more *parts*; each part is a
convex polygon in the object frame's xy-plane extruded along the object's z
axis (:class:`Prism`), or a vertical circular cylinder (:class:`Cylinder`). The object frame has z up (the supporting surface's normal), and its
origin sits on the supporting surface at the area centroid of the object's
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
from dataclasses import dataclass, field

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
                f"{where}: polygon must be strictly convex (no reflex or collinear vertex); fails at vertex {i} {tuple(a)}"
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

    def shifted(self, dx_mm: float, dy_mm: float) -> "Prism":
        return Prism(tuple((x + dx_mm, y + dy_mm) for x, y in self.vertices_mm), self.z_min_mm, self.z_max_mm)


#: Vertices of the polygon inscribed in a :class:`Cylinder` where a polygon
#: stands in for it (outlines, footprint sampling, placement, figures); the
#: physics, the mass properties and the contact geometry use the exact circle.
CYLINDER_OUTLINE_VERTICES = MAX_VERTICES_PER_PART


@dataclass(frozen=True)
class Cylinder(_Extrusion):
    """A vertical circular cylinder: radius ``radius_mm`` about ``centre_mm`` (object xy), over ``[z_min_mm, z_max_mm]``."""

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

    def shifted(self, dx_mm: float, dy_mm: float) -> "Cylinder":
        return Cylinder((self.centre_mm[0] + dx_mm, self.centre_mm[1] + dy_mm), self.radius_mm, self.z_min_mm, self.z_max_mm)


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
_CALIBRATED = f"(x {SKIN_FRICTION_CALIBRATION:g} calibrated)"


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
    if not _inside_convex(base, com[None, :2])[0]:
        raise ValueError(f"{who}: com_mm: (x, y) = ({com[0]:g}, {com[1]:g}) mm is outside the base's support "
                         "polygon; the object would topple")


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


def _x_axis_exit(poly) -> float | None:
    """The farthest ``t > 0`` at which the object's +x axis crosses the boundary of polygon ``poly``, or None."""
    best = None
    for a, b in zip(poly, np.roll(poly, -1, axis=0)):
        # Solve a + s (b - a) = (t, 0), s in [0, 1], t > 0.
        dy = b[1] - a[1]
        if abs(dy) < 1e-12:
            continue
        s = -a[1] / dy
        if -1e-12 <= s <= 1 + 1e-12:
            t = a[0] + s * (b[0] - a[0])
            if t > 0 and (best is None or t > best):
                best = t
    return best


def object_notch_mm(spec: ObjectSpec, length_mm: float = NOTCH_LENGTH_MM) -> np.ndarray:
    """Orientation notch ``(2, 2)``: from the outline's crossing of the object's +x axis, inward along -x.

    Row 0 lies on the outline, row 1 ``length_mm`` inside it (at most half-way
    to the origin), as in the paper's Figure 11 plots. Where the convex hull's
    crossing lies on no part (a non-convex object, e.g. an L), the farthest
    part's crossing is used instead, so the notch stays on the object.
    """
    best = _x_axis_exit(object_outline_mm(spec))
    if best is None:
        raise ValueError(f"ObjectSpec {spec.name!r}: outline does not enclose the origin; cannot place the notch")
    exits = [t for t in (_x_axis_exit(np.asarray(p.vertices_mm)) for p in spec.parts) if t is not None]
    if exits and max(exits) < best - 1e-9 * max(1.0, best):
        best = max(exits)
    inner = best - min(length_mm, 0.5 * best)
    return np.array([[best, 0.0], [inner, 0.0]])


@dataclass(frozen=True)
class MassProperties:
    """Rigid-body mass properties in the object frame (mm, kg)."""

    mass_kg: float
    com_mm: np.ndarray = field(repr=False)  # (3,)
    inertia_com_kg_mm2: np.ndarray = field(repr=False)  # (3, 3) about the COM, object axes
    part_masses_kg: tuple[float, ...] = ()


def _polygon_moments(v: np.ndarray):
    """Area integrals of 1, x, y, x^2, y^2, xy over a CCW polygon."""
    x, y = v[:, 0], v[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    c = x * yn - xn * y
    a = c.sum() / 2
    sx = ((x + xn) * c).sum() / 6
    sy = ((y + yn) * c).sum() / 6
    sxx = ((x * x + x * xn + xn * xn) * c).sum() / 12
    syy = ((y * y + y * yn + yn * yn) * c).sum() / 12
    sxy = ((x * yn + 2 * x * y + 2 * xn * yn + xn * y) * c).sum() / 24
    return a, sx, sy, sxx, syy, sxy


def _part_moments(p):
    """Area integrals of 1, x, y, x^2, y^2, xy over a part's cross-section (exact for both part types)."""
    if isinstance(p, Cylinder):
        (cx, cy), a = p.centre_mm, p.area_mm2
        q = a * p.radius_mm**2 / 4.0  # integral of x'^2 (or y'^2) over a disc about its centre
        return a, a * cx, a * cy, a * cx * cx + q, a * cy * cy + q, a * cx * cy
    return _polygon_moments(np.asarray(p.vertices_mm))


def object_mass_properties(spec: ObjectSpec) -> MassProperties:
    """Mass, COM and inertia of the union of parts at uniform density (``mass_kg`` split by volume).

    Parts are assumed not to overlap (overlap would be counted twice). With ``spec.com_mm`` given, the COM is
    that point and the inertia the uniform body's about it.
    """
    vols = np.array([p.volume_mm3 for p in spec.parts])
    rho = spec.mass_kg / vols.sum()  # kg / mm^3
    m1 = np.zeros(3)  # first moments
    m2 = np.zeros((3, 3))  # second moments  integral r r^T dm
    for p in spec.parts:
        a, sx, sy, sxx, syy, sxy = _part_moments(p)
        z0, z1 = p.z_min_mm, p.z_max_mm
        h = z1 - z0
        sz1 = (z1**2 - z0**2) / 2
        sz2 = (z1**3 - z0**3) / 3
        m1 += rho * np.array([h * sx, h * sy, a * sz1])
        m2 += rho * np.array(
            [
                [h * sxx, h * sxy, sx * sz1],
                [h * sxy, h * syy, sy * sz1],
                [sx * sz1, sy * sz1, a * sz2],
            ]
        )
    com = m1 / spec.mass_kg
    second_com = m2 - spec.mass_kg * np.outer(com, com)
    inertia = np.trace(second_com) * np.eye(3) - second_com
    if spec.com_mm is not None:  # the uniform body's inertia about the given centre (parallel axes)
        d = np.asarray(spec.com_mm) - com
        inertia = inertia + spec.mass_kg * (float(d @ d) * np.eye(3) - np.outer(d, d))
        com = np.asarray(spec.com_mm, np.float64)
    return MassProperties(
        mass_kg=float(spec.mass_kg),
        com_mm=com,
        inertia_com_kg_mm2=inertia,
        part_masses_kg=tuple(float(rho * v) for v in vols),
    )


def _inside_convex(v: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Which of ``pts`` (k, 2) lie strictly inside the counter-clockwise convex polygon ``v``."""
    e = np.roll(v, -1, axis=0) - v
    rel = pts[:, None, :] - v[None]
    return np.all(e[None, :, 0] * rel[..., 1] - e[None, :, 1] * rel[..., 0] > 1e-9, axis=1)


def _inside_part(p, pts: np.ndarray) -> np.ndarray:
    """Which of ``pts`` (k, 2) lie strictly inside a part's cross-section."""
    if isinstance(p, Cylinder):
        return np.linalg.norm(pts - p.centroid_mm, axis=1) < p.radius_mm
    return _inside_convex(np.asarray(p.vertices_mm, np.float64), pts)


def _part_bounds(p) -> tuple[np.ndarray, np.ndarray]:
    if isinstance(p, Cylinder):
        return p.centroid_mm - p.radius_mm, p.centroid_mm + p.radius_mm
    v = np.asarray(p.vertices_mm, np.float64)
    return v.min(0), v.max(0)


def footprint_samples_mm(spec: ObjectSpec, n: int = 4000) -> np.ndarray:
    """About ``n`` points on a uniform grid over the footprint of the parts resting on the surface (mm)."""
    z0 = min(p.z_min_mm for p in spec.parts)
    ground = [p for p in spec.parts if p.z_min_mm == z0]
    bounds = [_part_bounds(p) for p in ground]
    lo = np.min([b[0] for b in bounds], axis=0)
    hi = np.max([b[1] for b in bounds], axis=0)
    h = np.sqrt(sum(p.area_mm2 for p in ground) / n)
    gx, gy = (np.arange(lo[i] + h / 2, hi[i], h) for i in range(2))
    grid = np.stack(np.meshgrid(gx, gy, indexing="ij"), -1).reshape(-1, 2)
    return grid[np.any([_inside_part(p, grid) for p in ground], axis=0)]


def support_points_mm(spec: ObjectSpec, n: int = 9, iterations: int = 50) -> np.ndarray:
    """``n`` points (object xy, mm) that share the object's weight evenly, as a foam bed carries a flat base.

    The footprint of the parts resting on the surface (lowest ``z_min_mm``) is
    sampled on a fine grid and split into ``n`` compact cells of about equal
    area by k-means (deterministic: farthest-point start); the cell centroids
    are the points. Each stands for an equal share of the footprint, so the
    friction moment of the base approaches that of a uniform pressure (80 mm
    square, 9 points: mean lever arm 28.6 mm vs 30.5 mm uniform; its 4 corners
    alone, all that MJX's hfield-mesh collider keeps, give 56.6 mm).
    """
    if n < 3:
        raise ValueError(f"n: must be >= 3, got {n!r}")
    pts = footprint_samples_mm(spec)
    if len(pts) < n:
        raise ValueError(f"{spec.name}: footprint too small for {n} support points")
    cen = [pts[np.argmin(np.linalg.norm(pts - pts.mean(0), axis=1))]]
    for _ in range(n - 1):
        d = np.min(np.linalg.norm(pts[:, None] - np.asarray(cen)[None], axis=2), axis=1)
        cen.append(pts[np.argmax(d)])
    cen = np.asarray(cen)
    for _ in range(iterations):
        label = np.argmin(np.linalg.norm(pts[:, None] - cen[None], axis=2), axis=1)
        cen = np.stack([pts[label == k].mean(0) for k in range(n)])
    return cen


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


# --- built-in objects ----------------------------------------------------------

#: Prism height (mm): assumed; the paper shows ~50 mm tall plastic prisms (Figure 6).
PRISM_HEIGHT_MM = 50.0
#: Effective density of the 3D-printed plastic prisms (kg/mm^3): assumed
#: 0.5 g/cm^3 (PLA at partial infill); the paper gives no masses.
PRISM_DENSITY_KG_PER_MM3 = 0.5e-6
#: Plastic-on-PE-foam sliding coefficient (assumed, 0.4-0.6 typical).
PLASTIC_ON_FOAM_FRICTION = 0.5


def _prism_object(name, vertices, rgba, source) -> ObjectSpec:
    """A built-in prism of Experiments 1-2 from its polygon, or a :class:`Cylinder` when ``vertices`` is a radius."""
    if isinstance(vertices, (int, float)):
        part = Cylinder((0.0, 0.0), float(vertices), 0.0, PRISM_HEIGHT_MM)
    else:
        part = Prism(vertices, 0.0, PRISM_HEIGHT_MM)
    mass = round(part.volume_mm3 * PRISM_DENSITY_KG_PER_MM3, 3)
    return ObjectSpec(
        name,
        recentre_parts((part,)),
        mass,
        PLASTIC_ON_FOAM_FRICTION,
        SKIN_ON_PLASTIC_FRICTION,
        rgba,
        source,
    )


_PRISM_NOTE = (
    "paper: prism-shaped plastic object of Experiments 1-2 (Figure 6, no dimensions given); "
    "assumed: {dims}, 50 mm tall, mass from 0.5 g/cm^3 (3D-printed plastic), foam friction 0.5, skin friction 1.0 " + _CALIBRATED
)


def _builtin_objects() -> dict[str, ObjectSpec]:
    objs: dict[str, ObjectSpec] = {}
    objs["blue_square"] = _prism_object(
        "blue_square",
        regular_polygon(4, 40.0 * math.sqrt(2), 45.0),
        (0.15, 0.35, 0.85, 1.0),
        _PRISM_NOTE.format(dims="80 x 80 mm square (largest prism, ~60 mm approach zone - 20 mm tip)"),
    )
    objs["red_square"] = _prism_object(
        "red_square",
        regular_polygon(4, 30.0 * math.sqrt(2), 45.0),
        (0.85, 0.15, 0.15, 1.0),
        _PRISM_NOTE.format(dims="60 x 60 mm square (paper: smaller than the blue square)"),
    )
    objs["yellow_triangle"] = _prism_object(
        "yellow_triangle",
        regular_polygon(3, 80.0 / math.sqrt(3), 0.0),
        (0.95, 0.8, 0.1, 1.0),
        _PRISM_NOTE.format(dims="equilateral triangle, 80 mm sides"),
    )
    objs["circle"] = _prism_object(
        "circle",
        40.0,
        (0.2, 0.65, 0.3, 1.0),
        _PRISM_NOTE.format(dims="80 mm diameter cylinder"),
    )
    objs["hexagon"] = _prism_object(
        "hexagon",
        regular_polygon(6, 40.0, 0.0),
        (0.6, 0.35, 0.75, 1.0),
        _PRISM_NOTE.format(dims="regular hexagon, 80 mm across corners"),
    )

    # Irregular everyday objects of Experiment 3 (paper Figure 7): shapes and
    # masses are assumed (YCB-like where a YCB counterpart exists).
    mustard = (
        Prism(rounded_rectangle(95.0, 58.0, 15.0), 0.0, 150.0),
        Prism(regular_polygon(8, 17.0, 22.5), 150.0, 190.0),
    )
    objs["mustard_bottle"] = ObjectSpec(
        "mustard_bottle",
        recentre_parts(mustard),
        0.603,
        0.45,
        skin_friction(0.9),
        (0.95, 0.8, 0.05, 1.0),
        "paper: plastic mustard bottle (Fig. 7a); assumed YCB 006-like: 95 x 58 mm rounded-rectangle body "
        "150 mm tall + 34 mm cap to 190 mm, YCB mass 0.603 kg, uniform density; foam friction 0.45, skin 0.9 " + _CALIBRATED,
    )
    spray = (
        Cylinder((0.0, 0.0), 36.0, 0.0, 170.0),
        Prism(((-20.0, -15.0), (40.0, -15.0), (40.0, 15.0), (-20.0, 15.0)), 170.0, 230.0),
    )
    objs["spray_bottle"] = ObjectSpec(
        "spray_bottle",
        recentre_parts(spray),
        0.25,
        0.4,
        skin_friction(0.8),
        (0.75, 0.85, 0.95, 0.6),
        "paper: transparent spray bottle (Fig. 7b); assumed: 72 mm round body (a cylinder) 170 mm tall, "
        "60 x 30 mm trigger head to 230 mm pointing +x, 0.25 kg (part-filled), PET on foam 0.4, skin 0.8 " + _CALIBRATED,
    )
    mug = (
        Cylinder((0.0, 0.0), 41.0, 0.0, 95.0),
        Prism(((40.5, -7.0), (72.0, -7.0), (72.0, 7.0), (40.5, 7.0)), 15.0, 80.0),
    )
    objs["mug"] = ObjectSpec(
        "mug",
        recentre_parts(mug),
        0.35,
        0.55,
        skin_friction(0.9),
        (0.92, 0.92, 0.88, 1.0),
        "paper: ceramic mug (Fig. 7c); assumed: 82 mm round body (a cylinder) 95 mm tall + solid 14 mm wide "
        "handle block (its convex hull) reaching 72 mm from the axis at z 15-80 mm on +x, 0.35 kg, "
        "foam friction 0.55, skin 0.9 " + _CALIBRATED + "; solid (not hollow) inertia",
    )
    toy = (
        Prism(tuple((45.0 * math.cos(2 * math.pi * k / 12), 35.0 * math.sin(2 * math.pi * k / 12)) for k in range(12)), 0.0, 60.0),
        Cylinder((0.0, 0.0), 30.0, 60.0, 110.0),
    )
    objs["soft_toy"] = ObjectSpec(
        "soft_toy",
        recentre_parts(toy),
        0.06,
        0.6,
        skin_friction(1.2),
        (0.85, 0.55, 0.3, 1.0),
        "paper: foam soft toy (Fig. 7d); assumed: 90 x 70 mm elliptical body (12-gon) 60 mm tall + 60 mm head "
        "(a 60 mm cylinder) to 110 mm, 0.06 kg; rigid here (its compliance is not modelled), foam friction 0.6, skin 1.2 " + _CALIBRATED,
    )
    objs["rubiks_cube"] = ObjectSpec(
        "rubiks_cube",
        recentre_parts((Prism(regular_polygon(4, 28.5 * math.sqrt(2), 45.0), 0.0, 57.0),)),
        0.1,
        0.45,
        skin_friction(0.9),
        (0.9, 0.9, 0.9, 1.0),
        "paper: Rubik's cube (Fig. 7e); assumed: standard 57 mm cube, 0.1 kg, ABS on foam 0.45, skin 0.9 " + _CALIBRATED,
    )
    return objs


#: The paper's five prisms (Experiments 1-2) and five everyday objects (Experiment 3).
BUILTIN_OBJECTS: dict[str, ObjectSpec] = _builtin_objects()

PRISM_OBJECTS = ("blue_square", "red_square", "yellow_triangle", "circle", "hexagon")
IRREGULAR_OBJECTS = ("mustard_bottle", "spray_bottle", "mug", "soft_toy", "rubiks_cube")


def get_object(name: str) -> ObjectSpec:
    """Built-in object by name, or ``ValueError`` listing the allowed names."""
    try:
        return BUILTIN_OBJECTS[name]
    except KeyError:
        raise ValueError(f"object: unknown built-in object {name!r}; allowed: {sorted(BUILTIN_OBJECTS)}") from None
