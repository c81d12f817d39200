"""Footprint polygons: validation, convex decomposition and true (non-convex) outlines.

The contact model and MJX take convex parts only (:class:`objects.Prism`), so a footprint that is any
*simple* polygon (it does not cross or touch itself) is split into convex pieces: shapely's constrained
Delaunay triangulation (GEOS; it adds no points) followed by a Hertel-Mehlhorn merge written here, which
drops every triangulation diagonal whose removal keeps both of its ends convex and the merged piece within
:data:`objects.MAX_VERTICES_PER_PART` vertices. Hertel-Mehlhorn gives at most four times the fewest convex
pieces; diagonals are tried in an order that keeps the ones joining two reflex corners (the T block's and an
L's single cut) for last, which finds the fewest pieces for the T, L and U shapes.

Errors are ``ValueError`` messages that start with the field (``vertices_mm: ...``) and name the first
offending vertex by its index in the list as given.
"""

from __future__ import annotations

import numpy as np
import shapely
from shapely.geometry import Point, Polygon
from shapely.geometry.polygon import orient

from mjx_push.scenes import objects

#: A footprint smaller than a 10 x 10 mm square cannot carry the support feet and is smaller than the tip's
#: contact patch (mm^2).
MIN_AREA_MM2 = 100.0
#: Vertices closer than this (mm) count as one repeated point.
MIN_VERTEX_GAP_MM = 0.01
#: Most vertices a footprint may have (the self-intersection test compares every pair of edges).
MAX_FOOTPRINT_VERTICES = 256
#: A vertex whose turn (cross product) is below this fraction of the polygon's squared size is collinear
#: with its neighbours and dropped from a convex part (Prism wants strictly convex polygons).
COLLINEAR_TOL = 1e-7


def _as_points(vertices_mm, field: str) -> np.ndarray:
    """``vertices_mm`` as a finite ``(N, 2)`` float array, or ``ValueError`` naming ``field`` (holes refused)."""
    if (
        isinstance(vertices_mm, (list, tuple))
        and vertices_mm
        and all(isinstance(r, (list, tuple)) and r and isinstance(r[0], (list, tuple)) for r in vertices_mm)
    ):
        raise ValueError(
            f"{field}: holes are not supported: give one outline, a list of [x, y] points "
            f"(got {len(vertices_mm)} rings); split a holed object into parts instead"
        )
    try:
        v = np.asarray(vertices_mm, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{field}: must be a list of [x, y] points in mm, got {vertices_mm!r}") from None
    if v.ndim != 2 or v.shape[1] != 2:
        raise ValueError(f"{field}: must be a list of [x, y] points in mm, got shape {v.shape}")
    bad = np.flatnonzero(~np.all(np.isfinite(v), axis=1))
    if len(bad):
        raise ValueError(f"{field}: vertex {bad[0]} is not finite: {_pt(v[bad[0]])}")
    if not 3 <= len(v) <= MAX_FOOTPRINT_VERTICES:
        raise ValueError(f"{field}: needs 3 to {MAX_FOOTPRINT_VERTICES} vertices, got {len(v)}")
    return v


def _first_repeat(v: np.ndarray) -> tuple[int, int] | None:
    """``(j, i)`` with ``i < j`` for the first vertex ``j`` within :data:`MIN_VERTEX_GAP_MM` of an earlier ``i``."""
    d = np.linalg.norm(v[:, None] - v[None], axis=-1)
    close = np.tril(d < MIN_VERTEX_GAP_MM, k=-1)
    rows = np.flatnonzero(close.any(1))
    if not len(rows):
        return None
    j = int(rows[0])
    return j, int(np.flatnonzero(close[j])[0])


def _pt(p) -> str:
    return f"({float(p[0]):g}, {float(p[1]):g})"


def _cross(o, a, b):
    return (a[..., 0] - o[..., 0]) * (b[..., 1] - o[..., 1]) - (a[..., 1] - o[..., 1]) * (b[..., 0] - o[..., 0])


def _segments_meet(p, q, r, s, tol: float) -> np.ndarray:
    """Whether closed segments ``p-q`` and ``r-s`` (broadcast arrays ``(..., 2)``) share a point."""
    d1, d2 = _cross(r, s, p), _cross(r, s, q)
    d3, d4 = _cross(p, q, r), _cross(p, q, s)
    proper = (((d1 > tol) & (d2 < -tol)) | ((d1 < -tol) & (d2 > tol))) & (
        ((d3 > tol) & (d4 < -tol)) | ((d3 < -tol) & (d4 > tol))
    )

    def on(a, b, c, d):  # c collinear with a-b and within its box
        lo, hi = np.minimum(a, b) - 1e-12, np.maximum(a, b) + 1e-12
        return (np.abs(d) <= tol) & np.all((c >= lo) & (c <= hi), axis=-1)

    return proper | on(r, s, p, d1) | on(r, s, q, d2) | on(p, q, r, d3) | on(p, q, s, d4)


def _first_crossing(v: np.ndarray) -> tuple[int, int] | None:
    """``(k, j)``: the first edge ``k`` (vertex ``k`` to ``k + 1``) that meets an earlier non-adjacent edge ``j``,
    or a vertex ``k`` where the outline doubles back on itself (``j == k``); None for a simple polygon."""
    n = len(v)
    a, b = v, np.roll(v, -1, axis=0)
    tol = 1e-12 * float(np.max(np.ptp(v, axis=0))) ** 2
    prev = np.roll(v, 1, axis=0)
    spike = (np.abs(_cross(prev, v, b)) <= tol) & (np.sum((v - prev) * (b - v), axis=1) < 0)
    meet = _segments_meet(a[:, None], b[:, None], a[None], b[None], tol)
    k, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    adjacent = (np.abs(k - j) <= 1) | (np.abs(k - j) == n - 1)
    hit = meet & ~adjacent & (j < k)
    first_edge = next((int(e) for e in range(n) if hit[e].any() or spike[(e + 1) % n]), None)
    if first_edge is None:
        return None
    if hit[first_edge].any():
        return first_edge, int(np.flatnonzero(hit[first_edge])[0])
    return first_edge, first_edge


def validate_polygon(vertices_mm, field: str = "vertices_mm", min_area_mm2: float = MIN_AREA_MM2) -> np.ndarray:
    """The footprint as a counter-clockwise ``(N, 2)`` array, or ``ValueError`` naming ``field`` and the vertex.

    Refused: fewer than 3 or more than :data:`MAX_FOOTPRINT_VERTICES` points, non-finite or repeated points,
    an outline that crosses, touches or doubles back on itself, holes, and an area below ``min_area_mm2``.
    Clockwise outlines are reversed (indices in errors refer to the list as given).
    """
    v = _as_points(vertices_mm, field)
    rep = _first_repeat(v)
    if rep is not None:
        j, i = rep
        raise ValueError(
            f"{field}: vertex {j} {_pt(v[j])} repeats vertex {i} {_pt(v[i])}; every point must "
            f"be distinct (do not close the outline by repeating the first point)"
        )
    cross = _first_crossing(v)
    if cross is not None:
        k, j = cross
        n = len(v)
        if j == k:
            raise ValueError(
                f"{field}: the outline doubles back on itself at vertex {(k + 1) % n} "
                f"{_pt(v[(k + 1) % n])}; the polygon must be simple"
            )
        raise ValueError(
            f"{field}: the outline crosses itself: edge {k}-{(k + 1) % n} meets edge {j}-{j + 1}; "
            f"first offending vertex {(k + 1) % n} {_pt(v[(k + 1) % n])}; the polygon must be simple"
        )
    area = objects.polygon_area_mm2(v)
    if abs(area) < min_area_mm2:
        raise ValueError(f"{field}: area {abs(area):.4g} mm^2 is below the minimum {min_area_mm2:g} mm^2")
    return v if area > 0 else v[::-1].copy()


def drop_collinear(v: np.ndarray) -> np.ndarray:
    """A ring ``(N, 2)`` without the vertices that lie on the line through their neighbours."""
    v = np.asarray(v, np.float64)
    tol = COLLINEAR_TOL * float(np.max(np.ptp(v, axis=0))) ** 2
    keep = list(range(len(v)))
    changed = True
    while changed and len(keep) > 3:
        changed = False
        for k in range(len(keep)):
            o, a, b = v[keep[k - 1]], v[keep[k]], v[keep[(k + 1) % len(keep)]]
            if abs(float(_cross(o, a, b))) <= tol:
                del keep[k]
                changed = True
                break
    return v[keep]


def triangles(v: np.ndarray) -> list[list[int]]:
    """Counter-clockwise index triples of a constrained Delaunay triangulation of the simple CCW polygon ``v``."""
    index = {(float(x), float(y)): i for i, (x, y) in enumerate(v)}
    out = []
    for tri in shapely.constrained_delaunay_triangles(Polygon(v)).geoms:
        try:
            ids = [index[(float(x), float(y))] for x, y in list(tri.exterior.coords)[:3]]
        except KeyError:
            raise ValueError(
                "vertices_mm: the triangulation added a point; the outline is too close to touching itself"
            ) from None
        if _cross(v[ids[0]], v[ids[1]], v[ids[2]]) < 0:
            ids.reverse()
        out.append(ids)
    return out


def _convex_ring(ids: list[int], v: np.ndarray, tol: float) -> bool:
    p = v[ids]
    return bool(np.all(_cross(np.roll(p, 1, axis=0), p, np.roll(p, -1, axis=0)) >= -tol))


def _merged(p: list[int], q: list[int], a: int, b: int) -> list[int]:
    """Pieces ``p`` (holding edge a->b) and ``q`` (holding b->a) joined across their shared diagonal."""
    i, j = p.index(b), q.index(a)
    p_ba = p[i:] + p[:i]  # b ... a
    q_ab = q[j:] + q[:j]  # a ... b
    return p_ba + q_ab[1:-1]


def _edges(ids: list[int]):
    return zip(ids, ids[1:] + ids[:1], strict=True)


def _split_to(ids: list[int], max_vertices: int) -> list[list[int]]:
    """A convex piece cut along chords into the fewest pieces of at most ``max_vertices`` (each cut of a piece of
    ``s`` vertices takes ``s - 2`` from the rest), halving the count at each cut so that pieces stay compact."""
    m = len(ids)
    if m <= max_vertices:
        return [ids]
    k = -(-(m - 2) // (max_vertices - 2))
    s = round((m - 2) * (k // 2) / k) + 2
    return _split_to(ids[:s], max_vertices) + _split_to(ids[s - 1 :] + ids[:1], max_vertices)


def convex_parts(vertices_ccw, max_vertices: int = objects.MAX_VERTICES_PER_PART) -> list[np.ndarray]:
    """Convex pieces (counter-clockwise ``(M, 2)`` arrays, each of at most ``max_vertices`` strictly convex
    vertices) whose union is the simple CCW polygon ``vertices_ccw`` (:func:`validate_polygon`'s output).

    The Hertel-Mehlhorn merge runs without the vertex limit; a merged piece above it is then cut in halves
    (a 64-gon: four pieces, where merging up to the limit left seventeen)."""
    if max_vertices < 4:
        raise ValueError(f"max_vertices: must be >= 4, got {max_vertices}")
    v = drop_collinear(vertices_ccw)  # they change no shape, and would end diagonals where none is needed
    tol = COLLINEAR_TOL * float(np.max(np.ptp(v, axis=0))) ** 2
    reflex = set(np.flatnonzero(_cross(np.roll(v, 1, axis=0), v, np.roll(v, -1, axis=0)) < -tol).tolist())
    pieces = dict(enumerate(triangles(v)))
    owner = {e: k for k, ids in pieces.items() for e in _edges(ids)}
    diagonals = [(a, b) for (a, b) in owner if a < b and (b, a) in owner]
    # Diagonals with fewer reflex ends first (those joining two reflex corners are the ones worth keeping),
    # then the longest first.
    diagonals.sort(key=lambda e: ((e[0] in reflex) + (e[1] in reflex), -float(np.linalg.norm(v[e[0]] - v[e[1]]))))
    for a, b in diagonals:
        kp, kq = owner[(a, b)], owner[(b, a)]
        merged = _merged(pieces[kp], pieces[kq], a, b)
        if not _convex_ring(merged, v, tol):
            continue
        for e in _edges(pieces[kq]):
            owner[e] = kp
        del owner[(a, b)], owner[(b, a)], pieces[kq]
        pieces[kp] = merged
    return [drop_collinear(v[part]) for ids in pieces.values() for part in _split_to(ids, max_vertices)]


def footprint_prisms(
    vertices_mm, z_min_mm: float, z_max_mm: float, field: str = "vertices_mm", min_area_mm2: float = MIN_AREA_MM2
) -> tuple[objects.Prism, ...]:
    """The convex prisms over ``[z_min_mm, z_max_mm]`` whose union is the validated footprint ``vertices_mm``."""
    v = validate_polygon(vertices_mm, field, min_area_mm2)
    return tuple(objects.Prism(tuple(map(tuple, p)), z_min_mm, z_max_mm) for p in convex_parts(v))


#: Segments of a quarter circle where a cylinder's cross-section becomes a shapely polygon.
CIRCLE_QUAD_SEGMENTS = 32


def part_polygon(part):
    """A part's cross-section as a shapely polygon (a cylinder's circle as a 128-gon)."""
    if isinstance(part, objects.Cylinder):
        return Point(part.centre_mm).buffer(part.radius_mm, quad_segs=CIRCLE_QUAD_SEGMENTS)
    return Polygon(part.vertices_mm)


def union_outlines_mm(parts) -> list[np.ndarray]:
    """Counter-clockwise outer rings ``(N, 2)`` of the union of ``parts``' cross-sections, largest first, without
    collinear vertices (holes of the union are left out)."""
    u = shapely.union_all([part_polygon(p) for p in parts])
    polys = sorted(getattr(u, "geoms", [u]), key=lambda g: -g.area)
    return [drop_collinear(np.asarray(orient(g, 1.0).exterior.coords)[:-1]) for g in polys if g.area > 0]


def footprint_outline_mm(spec) -> np.ndarray:
    """The true outline ``(N, 2)`` of the parts resting on the surface (the largest ring if they are apart)."""
    z0 = min(p.z_min_mm for p in spec.parts)
    return union_outlines_mm([p for p in spec.parts if p.z_min_mm == z0])[0]


def top_view_outlines_mm(spec) -> list[np.ndarray]:
    """The true outlines of the object seen from above (every part), for figures: a T block is drawn as a T,
    not as the triangle-like convex hull :func:`objects.object_outline_mm` gives."""
    return union_outlines_mm(spec.parts)
