"""What follows from an object's parts: its notch mark, mass properties, footprint samples and support points.

Uniform density over the parts (the built-ins' assumption) unless the object gives its centre of mass; the
support points share the object's weight evenly, as a foam bed carries a flat base.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mjx_push.scenes.objects import (
    NOTCH_LENGTH_MM,
    Cylinder,
    ObjectSpec,
    inside_convex,
    object_outline_mm,
)


def _x_axis_exit(poly) -> float | None:
    """The farthest ``t > 0`` at which the object's +x axis crosses the boundary of polygon ``poly``, or None."""
    best = None
    for a, b in zip(poly, np.roll(poly, -1, axis=0), strict=True):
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


def _inside_part(p, pts: np.ndarray) -> np.ndarray:
    """Which of ``pts`` (k, 2) lie strictly inside a part's cross-section."""
    if isinstance(p, Cylinder):
        return np.linalg.norm(pts - p.centroid_mm, axis=1) < p.radius_mm
    return inside_convex(np.asarray(p.vertices_mm, np.float64), pts)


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
