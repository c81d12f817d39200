"""Objects of several parts: non-convex footprints (decomposed into convex prisms) and lists of parts.

A part list is what a scenario file writes under ``object.parts``::

    parts:
      - {vertices_mm: [[0, 0], [80, 0], [80, 20], [0, 20]], height_mm: 40}            # any simple polygon
      - {radius_mm: 15, height_mm: 60, offset_mm: [40, 10, 40]}                         # a cylinder on top

``offset_mm`` is ``[x, y]`` or ``[x, y, z]`` (default zeros): it moves the part's polygon (or the cylinder's
centre, which is at ``[x, y]``) and sets its bottom at ``z`` above the surface. Parts must not overlap (their
mass would count twice), and one must rest on the surface (``z = 0``). The object is recentred on the area
centroid of its footprint, as every object is (``objects``); ``com_mm`` given in the parts' frame moves with it.

The mass is ``mass_kg`` if given, else the parts' volume at ``density_g_cm3`` (default: the built-in plastic
prisms' assumed 0.5 g/cm^3); the centre of mass is ``com_mm`` if given, else the parts' at uniform density.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np
import shapely

from mjx_push.scenes import catalog, objects, polygons

#: Most convex parts an object may have: each is one more mesh geom and tip pair that every MJX step collides
#: (the built-in objects have at most two).
MAX_PARTS = 16
#: Parts overlapping by more than this share of the smaller one's volume are refused.
OVERLAP_TOL = 1e-3
#: Default density (g/cm^3) when neither ``mass_kg`` nor ``density_g_cm3`` is given: the built-in prisms'.
DEFAULT_DENSITY_G_CM3 = catalog.PRISM_DENSITY_KG_PER_MM3 * 1e6
PART_KEYS = ("vertices_mm", "radius_mm", "height_mm", "offset_mm")


def positive(v, field: str) -> float:
    """``v`` as a finite float > 0, or ``ValueError`` naming ``field``."""
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
        raise ValueError(f"{field}: must be a finite number > 0, got {v!r}")
    return float(v)


#: The sizes (mm) a part's height or radius may have: a scene's contact model and MuJoCo's meshes hold for these.
SIZE_RANGE_MM = (1.0, 1000.0)


def size_mm(v, field: str) -> float:
    """``v`` as a part size in :data:`SIZE_RANGE_MM`, or ``ValueError`` naming ``field``."""
    x = positive(v, field)
    lo, hi = SIZE_RANGE_MM
    if not lo <= x <= hi:
        raise ValueError(f"{field}: must be in [{lo:g}, {hi:g}] mm, got {v!r}")
    return x


def numbers(v, field: str, lengths: Sequence[int]) -> tuple[float, ...]:
    """``v`` as a tuple of finite floats of one of ``lengths``, or ``ValueError`` naming ``field``."""
    ok = (
        isinstance(v, (list, tuple))
        and len(v) in lengths
        and all(not isinstance(x, bool) and isinstance(x, (int, float)) and math.isfinite(x) for x in v)
    )
    if not ok:
        raise ValueError(f"{field}: must be {' or '.join(map(str, lengths))} finite numbers, got {v!r}")
    return tuple(float(x) for x in v)


def part_from_mapping(d: Mapping, field: str) -> tuple:
    """The parts (one cylinder, or the convex prisms of a polygon) of one ``parts`` entry."""
    if not isinstance(d, Mapping):
        raise ValueError(f"{field}: must be a mapping with vertices_mm or radius_mm, height_mm, offset_mm")
    unknown = sorted(set(d) - set(PART_KEYS))
    if unknown:
        raise ValueError(f"{field}: unknown key(s) {unknown}; allowed: {list(PART_KEYS)}")
    if ("vertices_mm" in d) == ("radius_mm" in d):
        raise ValueError(f"{field}: needs exactly one of vertices_mm (a prism) or radius_mm (a cylinder)")
    if "height_mm" not in d:
        raise ValueError(f"{field}.height_mm: required")
    h = size_mm(d["height_mm"], f"{field}.height_mm")
    off = numbers(d.get("offset_mm", [0.0, 0.0, 0.0]), f"{field}.offset_mm", (2, 3)) + (0.0,)
    x, y, z = off[:3]
    if z < 0:
        raise ValueError(f"{field}.offset_mm: z = {z:g} mm is below the surface (must be >= 0)")
    if "radius_mm" in d:
        return (objects.Cylinder((x, y), positive(d["radius_mm"], f"{field}.radius_mm"), z, z + h),)
    v = polygons.validate_polygon(d["vertices_mm"], f"{field}.vertices_mm") + np.array([x, y])
    return polygons.footprint_prisms(v, z, z + h, f"{field}.vertices_mm")


def parts_from_list(parts, field: str = "parts") -> tuple:
    """Every part of a ``parts`` list (a list of mappings), checked for overlaps."""
    if not isinstance(parts, (list, tuple)) or not parts:
        raise ValueError(f"{field}: must be a non-empty list of parts")
    out, owner = [], []
    for i, d in enumerate(parts):
        got = part_from_mapping(d, f"{field}[{i}]")
        out += got
        owner += [i] * len(got)
    check_no_overlap(out, owner, field)
    return tuple(out)


def check_no_overlap(parts: Sequence, owner: Sequence[int], field: str) -> None:
    """``ValueError`` naming the two entries if any two parts share more than :data:`OVERLAP_TOL` of a volume."""
    shapes = [polygons.part_polygon(p) for p in parts]
    for i in range(len(parts)):
        for j in range(i + 1, len(parts)):
            a, b = parts[i], parts[j]
            dz = min(a.z_max_mm, b.z_max_mm) - max(a.z_min_mm, b.z_min_mm)
            if dz <= 0 or owner[i] == owner[j]:
                continue
            shared = shapely.intersection(shapes[i], shapes[j]).area * dz
            if shared > OVERLAP_TOL * min(a.volume_mm3, b.volume_mm3):
                raise ValueError(
                    f"{field}: entries {owner[i]} and {owner[j]} overlap by {shared:.4g} mm^3; parts "
                    "must not overlap (their mass would count twice)"
                )


def object_mass_kg(parts, mass_kg=None, density_g_cm3=None, volume_mm3=None) -> tuple[float, str]:
    """The object's mass and how it was found: ``mass_kg``, or ``volume_mm3`` (default: the parts') at
    ``density_g_cm3``."""
    if mass_kg is not None and density_g_cm3 is not None:
        raise ValueError("mass_kg: give mass_kg or density_g_cm3, not both")
    if mass_kg is not None:
        return positive(mass_kg, "mass_kg"), "given mass"
    rho = DEFAULT_DENSITY_G_CM3 if density_g_cm3 is None else positive(density_g_cm3, "density_g_cm3")
    note = "" if density_g_cm3 is not None else " (assumed, the built-in prisms')"
    volume = sum(p.volume_mm3 for p in parts) if volume_mm3 is None else volume_mm3
    return round(volume * rho * 1e-6, 6), f"mass from {rho:g} g/cm^3{note}"


def compound_object(
    name: str,
    parts,
    friction: float,
    mass_kg=None,
    density_g_cm3=None,
    com_mm=None,
    tip_friction: float = objects.SKIN_ON_PLASTIC_FRICTION,
    rgba=(0.6, 0.6, 0.6, 1.0),
    source: str = "custom object (scenario file)",
    volume_mm3=None,
) -> objects.ObjectSpec:
    """An :class:`objects.ObjectSpec` of ``parts`` (Prisms and Cylinders in one frame), recentred on its
    footprint's centroid; ``com_mm`` (that frame, mm) moves with the parts. ``volume_mm3``: the true volume
    where the parts approximate a shape (a mesh's), for a mass from a density."""
    parts = tuple(parts)
    if len(parts) > MAX_PARTS:
        raise ValueError(f"parts: {len(parts)} convex parts, more than {MAX_PARTS}; simplify the outline")
    if not any(p.z_min_mm == 0.0 for p in parts):
        raise ValueError("parts: at least one part must rest on the surface (offset_mm z = 0)")
    mass, how = object_mass_kg(parts, mass_kg, density_g_cm3, volume_mm3)
    shift = objects.footprint_centroid_mm(parts)
    com = None
    if com_mm is not None:
        c = numbers(com_mm, "com_mm", (3,))
        com = (c[0] - shift[0], c[1] - shift[1], c[2])
    return objects.ObjectSpec(
        name,
        objects.recentre_parts(parts, shift),
        mass,
        positive(friction, "friction"),
        positive(tip_friction, "tip_friction"),
        tuple(rgba),
        f"{source}; {how}",
        com,
    )


def polygon_object(name: str, vertices_mm, height_mm: float, friction: float, **kw) -> objects.ObjectSpec:
    """A prism object of any simple footprint ``vertices_mm``, split into convex parts (:func:`compound_object`'s
    keywords)."""
    h = size_mm(height_mm, "height_mm")
    return compound_object(name, polygons.footprint_prisms(vertices_mm, 0.0, h), friction, **kw)


def multipart_object(name: str, parts, friction: float, **kw) -> objects.ObjectSpec:
    """An object from a ``parts`` list of mappings (module docstring; :func:`compound_object`'s keywords)."""
    return compound_object(name, parts_from_list(parts), friction, **kw)
