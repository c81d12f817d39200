"""A union scene: one model for several objects, so that one compiled MJX program pushes them all.

An MJX program is compiled for one model structure, and each object's own scene
(:func:`builder.build_model`) has its own, so a run over many objects compiles
(and, on an accelerator, plays one after the other) a program per object. The
union scene's ``object`` body has **part slots** instead of every object's parts:
as many mesh slots as an object has prisms at most, as many cylinder slots as it
has cylinders, each with its tip pair, and one set of support feet. A trial says
which object it pushes through an object *variant*
(:class:`mjx_push.trial.ObjectVariant`): model rows that put its parts (prisms in
the mesh slots, in order, then cylinders) and feet where its own scene has them,
give the cylinder slots its radii and heights, fill the mesh slots with its
prisms' convex hulls and the body with its mass properties, and park the slots it
does not use :data:`PARK_OFFSET_M` away (no contact can reach them).

MJX collides a sphere with a mesh through the hull's faces and face normals
(``mjx.Model``'s ``mesh_convex``), arrays that a variant can set per trial once
every object's hulls are padded to one shape (a polygon's points repeat its last
one, as MJX pads them; the face list repeats its last face: the same support
maximum). So the tip meets at most three collision functions a step (mesh slot
0, mesh slot 1, the cylinders) instead of one per mesh of every object.

C MuJoCo cannot take a hull per trial: :func:`object_model` compiles the union's
structure with one object's own parts in the slots, the C model in which that
object's variant rows hold (``tests/test_union.py`` pushes it against the
object's own scene, and steps MJX's union with the variant against both).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import mujoco
import numpy as np

from mjx_push import mjx_adapter
from mjx_push.physics import Physics
from mjx_push.scenes import builder, catalog
from mjx_push.scenes import objects as objects_mod
from mjx_push.trial import OBJECT_BODY_FIELDS

#: Where (object body frame, m) a parked slot sits relative to its place: far above the foam and the tip.
PARK_OFFSET_M = (0.0, 0.0, 5.0)
#: The union's name in MJCF element names (its slot geoms are ``union_part<k>``).
UNION_NAME = "union"


@dataclasses.dataclass(frozen=True)
class UnionModel:
    """A compiled union scene: the C model, its index, its objects and each object's variant rows (NumPy)."""

    mj_model: mujoco.MjModel
    index: builder.SceneIndex
    objects: tuple  # the ObjectSpecs, in the order given
    #: ``{object name: {"geom_pos", "geom_quat", "geom_size", "mesh_face", "mesh_face_normal",
    #: *trial.OBJECT_BODY_FIELDS}}``, the shapes of :class:`mjx_push.trial.ObjectVariant`'s model rows;
    #: ``mesh_face`` is ``(mesh slots, faces, points, 3)`` (m, mesh frame), ``mesh_face_normal``
    #: ``(mesh slots, faces, 3)``.
    rows: dict
    #: Parts of the object with the most (every object's contact geometry is padded to it).
    max_parts: int
    mesh_slots: int  # prisms of the object with the most; mesh ``k`` of the model is mesh slot ``k``
    cylinder_slots: int
    physics: Physics = Physics()


def _geom_id(model, name: str) -> int:
    return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)


def _split(spec) -> tuple[list, list]:
    """An object's prisms and cylinders, each in part order, with their part indices."""
    prisms = [(i, p) for i, p in enumerate(spec.parts) if not isinstance(p, objects_mod.Cylinder)]
    cylinders = [(i, p) for i, p in enumerate(spec.parts) if isinstance(p, objects_mod.Cylinder)]
    return prisms, cylinders


def _templates(specs) -> tuple[list, list]:
    """A stand-in part for each slot (the first object's part that fills it, resting on z = 0): its geometry is
    replaced by each trial's variant."""
    meshes, cylinders = [], []
    for spec in specs:
        ps, cs = _split(spec)
        for _, p in ps[len(meshes) :]:
            meshes.append(objects_mod.Prism(p.vertices_mm, 0.0, p.height_mm))
        for _, c in cs[len(cylinders) :]:
            cylinders.append(objects_mod.Cylinder(c.centre_mm, c.radius_mm, 0.0, c.height_mm))
    return meshes, cylinders


def _slot_spec(specs, parts: Sequence) -> objects_mod.ObjectSpec:
    """The union's object: ``parts`` (mesh slots, then cylinder slots) on the first object's other fields."""
    return dataclasses.replace(specs[0], name=UNION_NAME, parts=tuple(parts))


def _slot_parts(spec, n_meshes: int, n_cylinders: int) -> list:
    """The index of ``spec``'s part in each slot (mesh slots, then cylinder slots), None where it leaves one empty."""
    ps, cs = _split(spec)
    return [i for i, _ in ps] + [None] * (n_meshes - len(ps)) + [i for i, _ in cs] + [None] * (n_cylinders - len(cs))


def _filled(spec, meshes: list, cylinders: list) -> list:
    """The slot parts with ``spec``'s own prisms and cylinders in place of the stand-ins it fills."""
    stand_ins = meshes + cylinders
    return [
        stand_ins[k] if i is None else spec.parts[i]
        for k, i in enumerate(_slot_parts(spec, len(meshes), len(cylinders)))
    ]


def _compute_every_frame(model: mujoco.MjModel, b: int) -> None:
    """C MuJoCo skips geom_pos / body_ipos where the compiler found a frame equal to the body's or its inertia's;
    the variants move those frames, so every one on body ``b`` is computed (MJX always does)."""
    model.geom_sameframe[model.body_geomadr[b] : model.body_geomadr[b] + model.body_geomnum[b]] = 0
    model.body_sameframe[b] = 0


def _hulls(own: mujoco.MjModel, geoms: Sequence[int]) -> list[tuple[np.ndarray, np.ndarray]]:
    """``(faces, face normals)`` of the convex hull MJX builds for each mesh geom (``mjx.put_model``'s)."""
    out = []
    for g in geoms:
        face, normal = mjx_adapter.mesh_hull(own, int(own.geom_dataid[g]))
        out.append((np.asarray(face, np.float64), np.asarray(normal, np.float64)))
    return out


def pad_hull(face: np.ndarray, normal: np.ndarray, n_faces: int, n_points: int) -> tuple[np.ndarray, np.ndarray]:
    """A hull's faces ``(F, P, 3)`` and normals ``(F, 3)`` padded to ``(n_faces, n_points)``: each polygon repeats
    its last point (as MJX pads faces), the face list its last face (a repeat never wins the support maximum)."""
    f, p = face.shape[:2]
    if f > n_faces or p > n_points:
        raise ValueError(f"pad_hull: a hull of {f} faces x {p} points does not fit {n_faces} x {n_points}")
    face = np.concatenate([face, np.repeat(face[:, -1:], n_points - p, axis=1)], axis=1)
    face = np.concatenate([face, np.repeat(face[-1:], n_faces - f, axis=0)], axis=0)
    normal = np.concatenate([normal, np.repeat(normal[-1:], n_faces - f, axis=0)], axis=0)
    return face, normal


def build_union(objects: Sequence, physics: Physics = Physics()) -> UnionModel:
    """The union scene of ``objects`` (names or ``ObjectSpec``s, at least one, no repeats), planar surface."""
    specs = [builder.resolve_object(o) for o in objects]
    names = [s.name for s in specs]
    if not specs:
        raise ValueError("objects: need at least one object for a union scene")
    if len(set(names)) != len(names):
        raise ValueError(f"objects: each object once, got {names}")
    if physics.support != "feet":
        raise ValueError(
            f"physics.support: a union scene needs 'feet' (each object's feet are moved into "
            f"place), got {physics.support!r}; allowed here: ['feet']"
        )
    meshes, cylinders = _templates(specs)
    model, index = builder.build_model(_slot_spec(specs, meshes + cylinders), "planar", physics, visuals=False)
    if model.nmesh != len(meshes):
        raise AssertionError(f"union: {model.nmesh} meshes for {len(meshes)} mesh slots")
    b = index.object_body_id
    body_geoms = list(range(model.body_geomadr[b], model.body_geomadr[b] + model.body_geomnum[b]))
    slot_geoms = [_geom_id(model, f"{UNION_NAME}_part{k}") for k in range(len(meshes) + len(cylinders))]
    _compute_every_frame(model, b)
    park = np.asarray(PARK_OFFSET_M, np.float64)
    own_models, hulls = {}, {}
    for spec in specs:
        own, own_index = builder.build_model(spec, "planar", physics, visuals=False)
        ps, _ = _split(spec)
        own_models[spec.name] = own, own_index.object_body_id
        hulls[spec.name] = _hulls(own, [_geom_id(own, f"{spec.name}_part{i}") for i, _ in ps])
    every = [h for hs in hulls.values() for h in hs]
    n_faces = max([f.shape[0] for f, _ in every], default=1)
    n_points = max([f.shape[1] for f, _ in every], default=3)
    stand_in = [pad_hull(f, n, n_faces, n_points) for f, n in _hulls(model, slot_geoms[: len(meshes)])]
    rows = {}
    for spec in specs:
        own, ob = own_models[spec.name]
        n_prisms = len(_split(spec)[0])
        pos, quat, size = model.geom_pos.copy(), model.geom_quat.copy(), model.geom_size.copy()
        for g, part in zip(slot_geoms, _slot_parts(spec, len(meshes), len(cylinders)), strict=True):
            if part is None:  # a slot this object leaves empty
                pos[g] = model.geom_pos[g] + park
                continue
            k = _geom_id(own, f"{spec.name}_part{part}")
            pos[g], quat[g], size[g] = own.geom_pos[k], own.geom_quat[k], own.geom_size[k]
        for g in body_geoms:
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g)
            if name.startswith("foot"):
                k = _geom_id(own, name)
                pos[g], quat[g] = own.geom_pos[k], own.geom_quat[k]
        faces = [pad_hull(f, n, n_faces, n_points) for f, n in hulls[spec.name]] + stand_in[n_prisms:]
        rows[spec.name] = {
            "geom_pos": pos,
            "geom_quat": quat,
            "geom_size": size,
            "mesh_face": np.stack([f for f, _ in faces]) if faces else np.zeros((0, n_faces, n_points, 3)),
            "mesh_face_normal": np.stack([n for _, n in faces]) if faces else np.zeros((0, n_faces, 3)),
            **{f: np.array(getattr(own, f)[ob]) for f in OBJECT_BODY_FIELDS},
        }
    return UnionModel(
        model, index, tuple(specs), rows, max(len(s.parts) for s in specs), len(meshes), len(cylinders), physics
    )


def object_model(u: UnionModel, name: str, surface="planar") -> tuple[mujoco.MjModel, builder.SceneIndex]:
    """The union's structure with object ``name``'s own parts in the slots, its variant rows applied: the C
    MuJoCo model of a union trial of ``name`` (C MuJoCo cannot take a variant's hulls)."""
    specs = {s.name: s for s in u.objects}
    if name not in specs:
        raise ValueError(f"object: {name!r} is not in this union scene; its objects: {list(specs)}")
    meshes, cylinders = _templates(u.objects)
    model, index = builder.build_model(
        _slot_spec(u.objects, _filled(specs[name], meshes, cylinders)), surface, u.physics, visuals=False
    )
    b = index.object_body_id
    _compute_every_frame(model, b)
    rows = u.rows[name]
    model.geom_pos[:] = rows["geom_pos"]
    model.geom_quat[:] = rows["geom_quat"]
    model.geom_size[:] = rows["geom_size"]
    for f in OBJECT_BODY_FIELDS:
        getattr(model, f)[b] = rows[f]
    return model, index


def _most_vertices(spec) -> int:
    """The largest polygon of ``spec``'s contact geometry (``contact.prism_set`` counts a cylinder as 3)."""
    return max(3 if isinstance(p, objects_mod.Cylinder) else len(p.vertices_mm) for p in spec.parts)


def slot_misfit(u: UnionModel, obj) -> str | None:
    """Why object ``obj`` (a name or ``ObjectSpec``) cannot be a variant of ``u``'s compiled program without
    changing its shapes (slots, padded hulls, padded contact geometry), or None if it fits."""
    spec = obj if isinstance(obj, objects_mod.ObjectSpec) else catalog.get_object(obj)
    ps, cs = _split(spec)
    if len(ps) > u.mesh_slots or len(cs) > u.cylinder_slots:
        return (
            f"{len(ps)} prisms and {len(cs)} cylinders; the union has {u.mesh_slots} mesh and "
            f"{u.cylinder_slots} cylinder slots"
        )
    if len(spec.parts) > u.max_parts:
        return f"{len(spec.parts)} parts; the union's contact geometry has {u.max_parts}"
    most = max(_most_vertices(s) for s in u.objects)
    if _most_vertices(spec) > most:
        return f"a part of {_most_vertices(spec)} vertices; the union's largest has {most}"
    _, n_faces, n_points, _ = next(iter(u.rows.values()))["mesh_face"].shape
    own, _ = builder.build_model(spec, "planar", u.physics, visuals=False)
    for f, _ in _hulls(own, [_geom_id(own, f"{spec.name}_part{i}") for i, _ in ps]):
        if f.shape[0] > n_faces or f.shape[1] > n_points:
            return f"a hull of {f.shape[0]} faces x {f.shape[1]} points; the union pads hulls to {n_faces} x {n_points}"
    return None
