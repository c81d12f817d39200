"""The built-in objects: the paper's five prisms (Experiments 1 and 2) and five irregular everyday objects
(Experiment 3), as unions of vertical prisms and cylinders with their assumed masses and frictions."""

from __future__ import annotations

import math

from mjx_push.scenes.objects import (
    CALIBRATED_NOTE,
    SKIN_ON_PLASTIC_FRICTION,
    Cylinder,
    ObjectSpec,
    Prism,
    recentre_parts,
    regular_polygon,
    rounded_rectangle,
    skin_friction,
)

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
    "assumed: {dims}, 50 mm tall, mass from 0.5 g/cm^3 (3D-printed plastic), foam friction 0.5, skin friction 1.0 "
    + CALIBRATED_NOTE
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
        "150 mm tall + 34 mm cap to 190 mm, YCB mass 0.603 kg, uniform density; foam friction 0.45, skin 0.9 "
        + CALIBRATED_NOTE,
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
        "60 x 30 mm trigger head to 230 mm pointing +x, 0.25 kg (part-filled), PET on foam 0.4, skin 0.8 "
        + CALIBRATED_NOTE,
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
        "foam friction 0.55, skin 0.9 " + CALIBRATED_NOTE + "; solid (not hollow) inertia",
    )
    toy = (
        Prism(
            tuple((45.0 * math.cos(2 * math.pi * k / 12), 35.0 * math.sin(2 * math.pi * k / 12)) for k in range(12)),
            0.0,
            60.0,
        ),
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
        "(a 60 mm cylinder) to 110 mm, 0.06 kg; rigid here (its compliance is not modelled), foam friction 0.6, "
        "skin 1.2 " + CALIBRATED_NOTE,
    )
    objs["rubiks_cube"] = ObjectSpec(
        "rubiks_cube",
        recentre_parts((Prism(regular_polygon(4, 28.5 * math.sqrt(2), 45.0), 0.0, 57.0),)),
        0.1,
        0.45,
        skin_friction(0.9),
        (0.9, 0.9, 0.9, 1.0),
        "paper: Rubik's cube (Fig. 7e); assumed: standard 57 mm cube, 0.1 kg, ABS on foam 0.45, skin 0.9 "
        + CALIBRATED_NOTE,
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
