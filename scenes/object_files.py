"""A scenario's ``object:`` in every form it may take, turned into an :class:`objects.ObjectSpec`.

Forms (every length in mm)::

    object: blue_square                                  # a built-in (catalog.BUILTIN_OBJECTS)
    object: objects/t_block.yaml                         # an object file holding one of the mappings below
    object: {name: blue_square, friction: 0.4}           # a built-in with its mass or frictions changed
    object: {name: ell, vertices_mm: [[0, 0], [80, 0], [80, 30], [30, 30], [30, 100], [0, 100]],
             height_mm: 50, friction: 0.5}               # any simple polygon (split into convex prisms)
    object: {name: can, radius_mm: 33, height_mm: 120, friction: 0.4}                # a cylinder
    object: {name: caddy, parts: [{vertices_mm: ..., height_mm: 40}, {radius_mm: 15, height_mm: 60,
             offset_mm: [40, 10, 40]}], friction: 0.5}   # several parts (scenes.compound)
    object: {name: bracket, mesh: l_bracket.stl, scale: 1, friction: 0.5}          # a mesh file (scenes.meshes)

Every custom form takes ``friction`` (required: sliding on the foam), ``tip_friction`` (default: skin on
plastic, calibrated), ``mass_kg`` or ``density_g_cm3`` (default: 0.5 g/cm^3, the built-in prisms'),
``com_mm`` (default: uniform density) and ``rgba``. A mesh also takes ``scale`` (mm per mesh unit),
``tolerance_mm`` and ``levels`` (its 2.5D decomposition). Relative paths are relative to the file that names
them. Errors are :class:`ObjectError` naming the field (``object.parts[1].radius_mm: ...``).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from mjx_push.scenes import catalog, compound, meshes, objects
from mjx_push.validation import read_yaml

SHAPE_KEYS = ("vertices_mm", "radius_mm", "parts", "mesh")
COMMON_KEYS = ("name", "friction", "tip_friction", "mass_kg", "density_g_cm3", "com_mm", "rgba")
SHAPE_EXTRA_KEYS = {
    "vertices_mm": ("height_mm",),
    "radius_mm": ("height_mm",),
    "parts": (),
    "mesh": ("scale", "tolerance_mm", "levels"),
}
BUILTIN_OVERRIDES = ("name", "friction", "tip_friction", "mass_kg", "rgba")
OBJECT_FILE_SUFFIXES = (".yaml", ".yml")


class ObjectError(ValueError):
    """A scenario's ``object`` is invalid; the message names the field (and the file it came from)."""


def _builtin(name: str, field: str) -> objects.ObjectSpec:
    if name not in catalog.BUILTIN_OBJECTS:
        raise ObjectError(
            f"{field}: unknown built-in {name!r}; allowed: {sorted(catalog.BUILTIN_OBJECTS)}, a path "
            f"to an object file ({'/'.join(OBJECT_FILE_SUFFIXES)}) or a mapping"
        )
    return catalog.BUILTIN_OBJECTS[name]


def _path(value, field: str, base_dir) -> Path:
    if not isinstance(value, str) or not value:
        raise ObjectError(f"{field}: must be a file path, got {value!r}")
    p = Path(value)
    return p if p.is_absolute() or base_dir is None else Path(base_dir) / p


def _object_file(value: str, field: str, base_dir) -> objects.ObjectSpec:
    p = _path(value, field, base_dir)
    if not p.is_file():
        raise ObjectError(f"{field}: object file not found: {p}")
    d = read_yaml(p, ObjectError, "object file")
    if not isinstance(d, dict):
        raise ObjectError(f"{field}: {p}: must hold a mapping (an object), got {type(d).__name__}")
    d.setdefault("name", p.stem)
    return _from_mapping(d, f"{field} ({value})", p.parent)


def _with_overrides(d: dict, field: str) -> objects.ObjectSpec:
    unknown = sorted(set(d) - set(BUILTIN_OVERRIDES))
    if unknown:
        raise ObjectError(
            f"{field}: unknown key(s) {unknown} for a built-in; allowed: {list(BUILTIN_OVERRIDES)}, "
            f"or one of {list(SHAPE_KEYS)} for an object of your own"
        )
    spec = _builtin(d["name"], f"{field}.name")
    changes = {k: d[k] for k in BUILTIN_OVERRIDES[1:] if k in d}
    for k in ("friction", "tip_friction", "mass_kg"):
        if k in changes:
            changes[k] = compound.positive(changes[k], k)
    if "rgba" in changes:
        changes["rgba"] = compound.numbers(changes["rgba"], "rgba", (4,))
    return dataclasses.replace(spec, **changes)


def _custom(d: dict, shape: str, field: str, base_dir) -> objects.ObjectSpec:
    allowed = COMMON_KEYS + (shape,) + SHAPE_EXTRA_KEYS[shape]
    unknown = sorted(set(d) - set(allowed))
    if unknown:
        raise ObjectError(f"{field}: unknown key(s) {unknown}; allowed with {shape}: {sorted(allowed)}")
    for k in ("friction",) + (("height_mm",) if shape in ("vertices_mm", "radius_mm") else ()):
        if k not in d:
            raise ObjectError(f"{field}.{k}: required for a custom object")
    name = d.get("name", "custom")
    kw = {k: d[k] for k in ("tip_friction", "mass_kg", "density_g_cm3", "com_mm") if k in d}
    if "rgba" in d:
        kw["rgba"] = compound.numbers(d["rgba"], "rgba", (4,))
    if shape == "vertices_mm":
        return compound.polygon_object(name, d["vertices_mm"], d["height_mm"], d["friction"], **kw)
    if shape == "parts":
        return compound.multipart_object(name, d["parts"], d["friction"], **kw)
    if shape == "radius_mm":
        r, h = compound.size_mm(d["radius_mm"], "radius_mm"), compound.size_mm(d["height_mm"], "height_mm")
        return compound.compound_object(name, (objects.Cylinder((0.0, 0.0), r, 0.0, h),), d["friction"], **kw)
    mesh_kw = {k: d[k] for k in ("scale", "tolerance_mm", "levels") if k in d}
    spec, _ = meshes.mesh_object(_path(d["mesh"], "mesh", base_dir), name, d["friction"], **mesh_kw, **kw)
    return spec


def _from_mapping(d: dict, field: str, base_dir) -> objects.ObjectSpec:
    shapes = [k for k in SHAPE_KEYS if k in d]
    if not shapes and "name" not in d:
        raise ObjectError(f"{field}: needs a built-in name or exactly one of {list(SHAPE_KEYS)}")
    if len(shapes) > 1:
        raise ObjectError(
            f"{field}: needs exactly one of vertices_mm (a prism of any simple polygon), radius_mm "
            f"(a cylinder), parts (several parts) or mesh (a mesh file); got {shapes}"
        )
    try:
        return _custom(d, shapes[0], field, base_dir) if shapes else _with_overrides(d, field)
    except ObjectError:
        raise
    except meshes.MeshError as e:
        raise ObjectError(f"{field}.mesh: {e}") from None
    except (ValueError, TypeError) as e:
        msg = str(e)
        if msg.startswith("ObjectSpec "):  # objects.validate_object's "ObjectSpec 'name': field: ..."
            msg = msg.split(": ", 1)[1]
        raise ObjectError(f"{field}.{msg}") from None


def object_from_mapping(d, base_dir=None) -> objects.ObjectSpec:
    """The :class:`objects.ObjectSpec` a scenario's ``object:`` value ``d`` describes (module docstring);
    ``base_dir``: the scenario file's folder, for relative paths. :class:`ObjectError` names the field."""
    if isinstance(d, str):
        if d.lower().endswith(OBJECT_FILE_SUFFIXES):
            return _object_file(d, "object", base_dir)
        return _builtin(d, "object")
    if not isinstance(d, dict):
        raise ObjectError(f"object: expected a built-in name, an object file or a mapping, got {d!r}")
    return _from_mapping(d, "object", base_dir)
