"""Specs that build on others: ``extends: base.yaml`` and the top-level ``surfaces:`` shortcut.

``extends: base.yaml`` (relative to the file) reads the base spec, itself free to extend another, and lays this
file over it: mappings merge key by key (``free: {kp: false}`` drops a base's free field), any other value,
lists included, replaces the base's. A relative ``base_gains`` stays relative to the file that names it.
A top-level ``surfaces:`` list replaces the surfaces of every train, held-out and report group.
"""

from __future__ import annotations

from pathlib import Path

from mjx_push import validation

from .errors import SpecError
from .groups import PARTS

SURFACE_KINDS = ("planar", "convex", "concave")


def resolve_extends(path, _seen: tuple = ()) -> dict:
    """The spec mapping of file ``path`` with its ``extends:`` base merged under it (:func:`merge_specs`)."""
    path = Path(path)
    d = validation.read_yaml(path, SpecError, "spec file")
    if not isinstance(d, dict):
        raise SpecError(f"{path}: expected a mapping at the top level, got {type(d).__name__}")
    key = path.resolve()
    if key in _seen:
        chain = " -> ".join(str(p) for p in (*_seen, key))
        raise SpecError(f"{path}: extends: a cycle ({chain})")
    if "extends" not in d:
        return d
    d = dict(d)
    base = d.pop("extends")
    if not isinstance(base, str) or not base:
        raise SpecError(f"{path}: extends: expected the path of a spec file, got {validation.show(base)}")
    base_path = Path(base) if Path(base).is_absolute() else path.parent / base
    try:
        parent = resolve_extends(base_path, (*_seen, key))
    except SpecError as e:
        raise SpecError(f"{path}: extends: {e}") from None
    bg = parent.get("base_gains")
    if isinstance(bg, str) and bg != "paper" and not Path(bg).is_absolute():
        # absolute: parse_spec joins a relative one to the child's folder
        parent = {**parent, "base_gains": str((base_path.parent / bg).absolute())}
    return merge_specs(parent, d)


def merge_specs(base: dict, over: dict) -> dict:
    """``over`` laid over ``base``: mappings merge key by key, every other value (lists too) replaces."""
    out = dict(base)
    for k, v in over.items():
        out[k] = merge_specs(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def with_surfaces(d: dict) -> dict:
    """``d`` with a top-level ``surfaces`` list written into every train, held-out and report group."""
    surfaces = d.get("surfaces")
    out = {k: v for k, v in d.items() if k != "surfaces"}
    if surfaces is None:
        return out
    if isinstance(surfaces, str):
        surfaces = [surfaces]
    if not isinstance(surfaces, list) or not surfaces:
        raise SpecError(
            f"surfaces: expected a non-empty list of {list(SURFACE_KINDS)}, got {validation.show(surfaces)}"
        )
    for i, x in enumerate(surfaces):
        if x not in SURFACE_KINDS:
            raise SpecError(f"surfaces[{i}]: {validation.show(x)} is not one of {list(SURFACE_KINDS)}")
    for k in PARTS:
        g = out.get(k)
        if isinstance(g, dict):
            out[k] = {**g, "surfaces": list(surfaces)}
        elif isinstance(g, list):
            out[k] = [{**x, "surfaces": list(surfaces)} if isinstance(x, dict) else x for x in g]
    return out
