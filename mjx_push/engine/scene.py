"""Scenes compiled for the engine: the C model, its MJX twin, the trial's static indices and contact prisms.

:func:`build_scene` builds one object's scene (planar; the surface is swapped per trial through
``hfield_data``), :func:`build_union_scene` one scene whose part slots take every listed object, so their
trials share one compiled program (:mod:`mjx_push.scenes.union`). Neither is cached: a scene's C model is
mutable (the C twin writes its surface into it), and what costs time, compiling, is cached by the engine.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from mjx_push import contact, frames, trial
from mjx_push.physics import Physics
from mjx_push.scenes import builder as scene_builder
from mjx_push.scenes import objects as scene_objects
from mjx_push.scenes import surfaces as scene_surfaces
from mjx_push.scenes import union as scene_union


@dataclasses.dataclass(frozen=True)
class Scene:
    """A compiled scene: the C model (for viewing/export, the C twin), its MJX twin, static indices and prisms."""

    mj_model: mujoco.MjModel
    mjx_model: mjx.Model
    static: trial.SceneStatic
    prisms: contact.PrismSet
    object: scene_objects.ObjectSpec
    physics: Physics = Physics()


@dataclasses.dataclass(frozen=True)
class UnionScene(Scene):
    """A union scene: one compiled program for the trials of every object in ``variants`` (``object`` is the
    first; ``prisms`` its contact geometry, padded to the union's shape)."""

    variants: dict = dataclasses.field(default_factory=dict)  # object name -> trial.ObjectVariant


def scene_static(index: scene_builder.SceneIndex, physics: Physics) -> trial.SceneStatic:
    """What a trial needs of a built scene (indices, the surface's bounds), as static values."""
    ext = scene_surfaces.surface_extent()
    corners_w = np.array([[ext.level_w_mm, y, z] for y in ext.y_range_w_mm for z in ext.z_range_w_mm], np.float64)
    corners_b = frames.work_point_to_base_np(corners_w)
    return trial.SceneStatic(
        mocap_id=index.mocap_id,
        object_body_id=index.object_body_id,
        object_qpos_adr=index.object_qpos_adr,
        object_qvel_adr=index.object_qvel_adr,
        tip_object_pair_ids=tuple(index.tip_object_pair_ids),
        object_surface_pair_ids=tuple(index.object_surface_pair_ids),
        tip_radius_mm=float(physics.tip_radius_mm),
        surface_bounds_mm=(
            float(corners_b[:, 0].min()),
            float(corners_b[:, 0].max()),
            float(corners_b[:, 1].min()),
            float(corners_b[:, 1].max()),
        ),
        surface_level_mm=float(corners_b[0, 2]),
        surface_relief_mm=float(ext.elevation_range_mm),
        hfield_shape=(int(ext.nrow), int(ext.ncol)),
    )


def build_scene(obj, physics: Physics = Physics()) -> Scene:
    """One object's scene (an ``ObjectSpec`` or a built-in name), built and put on the device."""
    spec = scene_builder.resolve_object(obj)
    mj_model, index = scene_builder.build_model(spec, "planar", physics)
    return Scene(
        mj_model, mjx.put_model(mj_model), scene_static(index, physics), contact.prism_set(spec.parts), spec, physics
    )


def build_union_scene(objs: Sequence, physics: Physics = Physics()) -> UnionScene:
    """The union scene of ``objs`` (``ObjectSpec``s or built-in names), put on the device."""
    u = scene_union.build_union(list(objs), physics)
    # Every object's contact geometry padded to the largest polygon (as prism_set counts it) and part count.
    max_verts = max(int(contact.prism_set(spec.parts).verts_mm.shape[1]) for spec in u.objects)
    variants = {}
    for spec in u.objects:
        rows = {k: jnp.asarray(v, jnp.float32) for k, v in u.rows[spec.name].items()}
        variants[spec.name] = trial.ObjectVariant(
            **rows, prisms=contact.prism_set(spec.parts, max_verts=max_verts, max_parts=u.max_parts)
        )
    first = u.objects[0]
    # the model's own mesh slots hold the first object's hulls (each trial's variant sets its own)
    mjx_model = trial.with_variant(mjx.put_model(u.mj_model), u.index.object_body_id, variants[first.name])
    return UnionScene(
        u.mj_model, mjx_model, scene_static(u.index, physics), variants[first.name].prisms, first, physics, variants
    )


def with_variant(params: trial.TrialParams, scene: UnionScene, name: str) -> trial.TrialParams:
    """``params`` (a batch of one object's trials, NumPy or JAX leaves) set to push ``name`` in the union ``scene``."""
    if name not in scene.variants:
        raise ValueError(f"object: {name!r} is not in this union scene; its objects: {list(scene.variants)}")
    n = int(np.shape(params.T_start)[0])
    v = jax.tree.map(lambda x: np.repeat(np.asarray(x)[None], n, axis=0), scene.variants[name])
    return params.replace(variant=v)
