"""Mesh files (STL, OBJ, PLY) as pushed objects: a 2.5D decomposition into stacked vertical convex prisms.

The contact model (``mjx_push.contact``), the tactile renderer and MJX's tip-object collisions all take unions
of vertical convex prisms and cylinders, so a mesh becomes one (its +z is up; it rests on its lowest point):

1. the mesh is cut by ``levels`` horizontal planes (slice centres over its height); each cut is a set of
   polygons, their holes filled (the tip pushes from outside; a mug's cavity is solid here);
2. consecutive cuts that differ by at most ``tolerance_mm`` (Hausdorff distance of their outlines) form one
   height band, which ends at the mesh vertex height between its last cut and the next band's first (a step in
   the mesh is then exact); a band's footprint is the union of its cuts;
3. each piece of a band's footprint that is round within ``tolerance_mm`` becomes a cylinder (as the built-in
   round objects are: MJX collides the tip with it smoothly); the others are split into convex prisms over the
   band's height (:mod:`polygons`).

An extrusion (an L bracket standing on its flange) is exact; a body of revolution becomes a stack of
cylinders. :class:`MeshFit` says how close the parts are: their volume against the mesh's, the
Hausdorff distance of the top-view outlines, and the worst over the cuts of each cut against the parts there.
The mass and centre of mass come from the mesh itself (uniform density), not from its approximation.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import shapely
import trimesh
from shapely.geometry import Polygon

from mjx_push.scenes import compound, objects, polygons

MESH_SUFFIXES = (".stl", ".obj", ".ply")
#: More triangles than this: simplify the mesh first (the silhouette is a union of every triangle).
MAX_FACES = 200_000
#: Largest extent (mm): the foam sheet is 800 mm across, and a bigger object leaves no room to push it.
MAX_EXTENT_MM = 400.0
#: Smallest extent (mm): below it the mesh is flat or tiny (often a mesh in metres read as mm: use ``scale``).
MIN_EXTENT_MM = 5.0
DEFAULT_LEVELS = 64
DEFAULT_TOLERANCE_MM = 1.0
#: Outline points per segment length when measuring Hausdorff distances (shapely's ``densify`` fraction).
HAUSDORFF_DENSIFY = 0.05


class MeshError(ValueError):
    """A mesh file that cannot become an object; the message names the file and the problem."""


@dataclasses.dataclass(frozen=True)
class MeshFit:
    """How closely an object's parts match the mesh they approximate (mm, mm^3)."""

    path: str
    mesh_volume_mm3: float
    parts_volume_mm3: float
    #: (parts - mesh) / mesh volume.
    volume_rel_error: float
    #: Hausdorff distance between the mesh's silhouette seen from above and the parts' (outlines, mm).
    footprint_hausdorff_mm: float
    #: The worst, over the cuts, of the Hausdorff distance between the mesh's cut and the parts at that height.
    section_hausdorff_mm: float
    bands: int
    parts: int
    #: Footprint pieces below ``polygons.MIN_AREA_MM2`` left out.
    dropped: int


def load_mesh(path, scale: float = 1.0) -> trimesh.Trimesh:
    """The mesh at ``path`` in mm (its coordinates times ``scale``), lowest point at z = 0, outward normals;
    :class:`MeshError` naming the file if it is missing, unreadable, degenerate, not watertight or too large."""
    p = Path(path)
    if p.suffix.lower() not in MESH_SUFFIXES:
        raise MeshError(f"{p}: unsupported mesh format {p.suffix!r}; allowed: {list(MESH_SUFFIXES)}")
    if not p.is_file():
        raise MeshError(f"{p}: mesh file not found")
    try:
        mesh = trimesh.load(p, force="mesh", process=True)
    except Exception as e:  # trimesh raises many kinds for a bad file
        raise MeshError(f"{p}: cannot be read as a {p.suffix.lower()} mesh ({type(e).__name__}: {e})") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise MeshError(f"{p}: holds no triangles")
    if len(mesh.faces) > MAX_FACES:
        raise MeshError(f"{p}: {len(mesh.faces)} triangles, more than {MAX_FACES}; simplify the mesh first")
    if not np.all(np.isfinite(mesh.vertices)):
        raise MeshError(f"{p}: has non-finite vertex coordinates")
    mesh.apply_scale(float(scale))
    ext = mesh.extents
    if ext.min() < MIN_EXTENT_MM:
        raise MeshError(
            f"{p}: degenerate: extents {_mm(ext)} mm at scale {scale:g}, the smallest below "
            f"{MIN_EXTENT_MM:g} mm (flat, or in metres: then set scale: 1000)"
        )
    if ext.max() > MAX_EXTENT_MM:
        raise MeshError(
            f"{p}: too large: extents {_mm(ext)} mm at scale {scale:g}, the largest above "
            f"{MAX_EXTENT_MM:g} mm (the foam is 800 mm across; check scale)"
        )
    if not mesh.is_watertight:
        open_edges = len(trimesh.grouping.group_rows(mesh.edges_sorted, require_count=1))
        raise MeshError(f"{p}: not watertight ({open_edges} open edges); close its holes so it has a volume")
    if not mesh.is_winding_consistent:
        raise MeshError(f"{p}: triangles are not consistently wound (inside and outside are mixed up)")
    if mesh.volume < 0:
        mesh.invert()
    if mesh.volume < 1e-6 * float(np.prod(ext)):
        raise MeshError(f"{p}: degenerate: volume {mesh.volume:.4g} mm^3 for extents {_mm(ext)} mm")
    mesh.apply_translation([0.0, 0.0, -mesh.bounds[0, 2]])
    return mesh


def _mm(x) -> str:
    return " x ".join(f"{v:.4g}" for v in x)


def cut(mesh: trimesh.Trimesh, z: float):
    """The mesh's cross-section at height ``z`` as a shapely (Multi)Polygon with its holes filled.

    Each crossing edge's point is computed once, so the cut's segments share their end points exactly and
    shapely's polygonize joins them into rings. ``z`` is nudged off any vertex height."""
    eps = 1e-6 * float(mesh.extents.max())
    d = mesh.vertices[:, 2] - z
    while np.any(np.abs(d) < eps):
        d = d - 3 * eps
    e = mesh.edges_unique
    crossing = (d[e[:, 0]] < 0) != (d[e[:, 1]] < 0)
    t = d[e[:, 0]] / np.where(crossing, d[e[:, 0]] - d[e[:, 1]], 1.0)
    v0, v1 = mesh.vertices[e[:, 0], :2], mesh.vertices[e[:, 1], :2]
    points = v0 + t[:, None] * (v1 - v0)
    fe = mesh.faces_unique_edges
    hit = crossing[fe]
    faces = np.flatnonzero(hit.sum(1) == 2)
    if not len(faces):
        return Polygon()
    segs = fe[faces][hit[faces]].reshape(-1, 2)
    rings = shapely.polygonize(shapely.linestrings(points[segs]))
    return shapely.union_all([Polygon(g.exterior) for g in rings.geoms if g.area > 0])


def _hausdorff(a, b) -> float:
    if a.is_empty and b.is_empty:
        return 0.0
    if a.is_empty or b.is_empty:
        return float("inf")
    return float(shapely.hausdorff_distance(a.boundary, b.boundary, densify=HAUSDORFF_DENSIFY))


def _bands(cuts, tolerance_mm: float) -> list[tuple[int, int]]:
    """``(first, last)`` cut of each run of consecutive cuts within ``tolerance_mm`` of the run's first."""
    out, start = [], 0
    for i in range(1, len(cuts) + 1):
        if i == len(cuts) or _hausdorff(cuts[i], cuts[start]) > tolerance_mm:
            out.append((start, i - 1))
            start = i
    return out


def as_circle(g: Polygon, tolerance_mm: float) -> tuple[tuple[float, float], float] | None:
    """``(centre, radius)`` of the disc of ``g``'s area about its centroid if every point of ``g``'s outline is
    within ``tolerance_mm`` of that circle, else None."""
    c = np.asarray(g.centroid.coords[0])
    r = float(np.sqrt(g.area / np.pi))
    ring = np.asarray(shapely.segmentize(g.exterior, max(tolerance_mm, 1e-3)).coords)
    if np.max(np.abs(np.linalg.norm(ring - c, axis=1) - r)) > tolerance_mm:
        return None
    return (float(c[0]), float(c[1])), r


def _band_parts(footprint, z0: float, z1: float, tolerance_mm: float, where: str) -> tuple[list, int]:
    """One band's parts: a cylinder for each round footprint piece (MJX collides the tip with it smoothly), convex
    prisms of the rest simplified by ``tolerance_mm / 2``; and how many pieces were too small to keep."""
    parts, dropped = [], 0
    for g in getattr(footprint, "geoms", [footprint]):
        if g.is_empty or g.area < polygons.MIN_AREA_MM2:
            dropped += int(not g.is_empty)
            continue
        circle = as_circle(g, tolerance_mm)
        if circle is not None:
            parts.append(objects.Cylinder(circle[0], circle[1], z0, z1))
            continue
        ring = np.asarray(g.simplify(tolerance_mm / 2).exterior.coords)[:-1]
        try:
            parts += polygons.footprint_prisms(ring, z0, z1, where)
        except ValueError as e:
            raise MeshError(f"{e}; try another tolerance_mm") from None
    return parts, dropped


def _boundary(heights: np.ndarray, i: int, dz: float) -> float:
    """Where the band boundary between cuts ``i - 1`` and ``i`` goes: the mesh vertex height between the two cuts
    nearest half-way (a cross-section changes shape only at a vertex height: a step's is exact), else half-way."""
    if i == 0:
        return 0.0
    near = heights[(heights > (i - 0.5) * dz) & (heights < (i + 0.5) * dz)]
    return float(near[np.argmin(np.abs(near - i * dz))]) if len(near) else i * dz


def mesh_parts(
    mesh: trimesh.Trimesh, path, tolerance_mm: float = DEFAULT_TOLERANCE_MM, levels: int = DEFAULT_LEVELS
) -> tuple[tuple, MeshFit]:
    """The 2.5D parts of a mesh from :func:`load_mesh` (its frame, mm) and how well they fit it."""
    height = float(mesh.bounds[1, 2])
    dz = height / levels
    cuts = [cut(mesh, (i + 0.5) * dz) for i in range(levels)]
    parts, dropped, band_shapes = [], 0, []
    bands = _bands(cuts, tolerance_mm)
    heights = np.unique(mesh.vertices[:, 2])
    for k, (i, j) in enumerate(bands):
        z0, z1 = _boundary(heights, i, dz), _boundary(heights, j + 1, dz)
        footprint = shapely.union_all(cuts[i : j + 1])
        got, n = _band_parts(footprint, z0, z1, tolerance_mm, f"{path}: band {k} (z {z0:.4g}-{z1:.4g} mm)")
        parts += got
        dropped += n
        band_shapes += [shapely.union_all([polygons.part_polygon(p) for p in got])] * (j - i + 1)
    if len(parts) > compound.MAX_PARTS:
        raise MeshError(
            f"{path}: decomposes into {len(parts)} convex parts in {len(bands)} height bands, more "
            f"than {compound.MAX_PARTS}; raise tolerance_mm (now {tolerance_mm:g}) or lower levels"
        )
    if not parts:
        raise MeshError(f"{path}: no cross-section of at least {polygons.MIN_AREA_MM2:g} mm^2")
    top = shapely.union_all([polygons.part_polygon(p) for p in parts])
    parts_volume = sum(p.volume_mm3 for p in parts)
    fit = MeshFit(
        path=str(path),
        mesh_volume_mm3=float(mesh.volume),
        parts_volume_mm3=float(parts_volume),
        volume_rel_error=float(parts_volume / mesh.volume - 1.0),
        footprint_hausdorff_mm=_hausdorff(silhouette(mesh), top),
        section_hausdorff_mm=max(_hausdorff(c, s) for c, s in zip(cuts, band_shapes, strict=True)),
        bands=len(bands),
        parts=len(parts),
        dropped=dropped,
    )
    return tuple(parts), fit


def silhouette(mesh: trimesh.Trimesh):
    """The mesh seen from above: the union of its triangles projected onto the xy-plane, without the sliver
    holes (below ``polygons.MIN_AREA_MM2``) that rounding leaves between projected triangles."""
    tri = mesh.vertices[mesh.faces][:, :, :2]
    a, b = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    area = 0.5 * np.abs(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])  # 2-D cross product (NumPy 2 removes np.cross's)
    keep = area > 1e-9 * float(mesh.extents[:2].max()) ** 2
    u = shapely.union_all(shapely.polygons(tri[keep]))
    return shapely.union_all(
        [
            Polygon(g.exterior, [r for r in g.interiors if Polygon(r).area >= polygons.MIN_AREA_MM2])
            for g in getattr(u, "geoms", [u])
        ]
    )


def mesh_object(
    path,
    name: str,
    friction: float,
    scale: float = 1.0,
    tolerance_mm: float = DEFAULT_TOLERANCE_MM,
    levels: int = DEFAULT_LEVELS,
    mass_kg=None,
    density_g_cm3=None,
    com_mm=None,
    tip_friction: float = objects.SKIN_ON_PLASTIC_FRICTION,
    rgba=(0.6, 0.6, 0.6, 1.0),
) -> tuple[objects.ObjectSpec, MeshFit]:
    """An object from a mesh file (its parts: :func:`mesh_parts`) and its :class:`MeshFit`.

    Mass: ``mass_kg``, or the mesh's volume at ``density_g_cm3``; centre of mass: ``com_mm`` (the mesh's frame
    in mm, z from its lowest point), or the mesh's own at uniform density."""
    if not (isinstance(levels, int) and not isinstance(levels, bool) and 2 <= levels <= 512):
        raise ValueError(f"levels: must be an integer in [2, 512], got {levels!r}")
    tol = compound.positive(tolerance_mm, "tolerance_mm")
    mesh = load_mesh(path, compound.positive(scale, "scale"))
    parts, fit = mesh_parts(mesh, path, tol, levels)
    com = tuple(map(float, mesh.center_mass)) if com_mm is None else com_mm
    source = (
        f"mesh {Path(path).name} at scale {scale:g}: {fit.parts} convex parts in {fit.bands} height bands "
        f"(volume {fit.volume_rel_error:+.1%}, top-view Hausdorff {fit.footprint_hausdorff_mm:.2f} mm)"
    )
    spec = compound.compound_object(
        name, parts, friction, mass_kg, density_g_cm3, com, tip_friction, rgba, source, volume_mm3=fit.mesh_volume_mm3
    )
    return spec, fit
