"""A union scene: several objects' collision parts on one free body, so that one compiled MJX program pushes them all.

An MJX program is compiled for one model structure, and each object's own scene
(:func:`builder.build_model`) has its own, so a run over many objects compiles
(and, on an accelerator, plays one after the other) a program per object. The
union scene holds every object's parts on the one ``object`` body, each with its
tip pair, and one set of support feet. A trial says which object it pushes
through an object *variant* (:class:`mjx_push.trial.ObjectVariant`): model
rows that put its parts and feet where its own scene has them, park every other
object's parts :data:`PARK_OFFSET_M` away (no contact can reach them) and give
the body the object's mass properties. The rows come from each object's own
compiled C model, so a trial in the union scene is the trial of the object's
own scene, plus contacts with parked parts that never engage
(``tests/test_union.py`` checks both with C MuJoCo and MJX).

The price is collision work for the parked parts on every physics step; on an
accelerator, where a small batch is latency-bound, one program for all objects
costs far less than a program per object (``benchmarks/RESULTS.md``).
"""

from __future__ import annotations

import dataclasses
from typing import Sequence

import mujoco
import numpy as np

from mjx_push.scenes import builder
from mjx_push.trial import OBJECT_BODY_FIELDS

#: Where (object body frame, m) a parked part sits relative to its place: far above the foam and the tip.
PARK_OFFSET_M = (0.0, 0.0, 5.0)


@dataclasses.dataclass(frozen=True)
class UnionModel:
    """A compiled union scene: the C model, its index, its objects and each object's variant rows (NumPy)."""

    mj_model: mujoco.MjModel
    index: builder.SceneIndex
    objects: tuple  # the ObjectSpecs, in the order given
    #: ``{object name: {"geom_pos", "geom_quat", *trial.OBJECT_BODY_FIELDS}}``, the shapes of
    #: :class:`mjx_push.trial.ObjectVariant`'s model rows.
    rows: dict
    #: Parts of the object with the most (every object's contact geometry is padded to it).
    max_parts: int


def _geom_id(model, name: str) -> int:
    return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)


def build_union(objects: Sequence, options: builder.SceneOptions = builder.SceneOptions()) -> UnionModel:
    """The union scene of ``objects`` (names or ``ObjectSpec``s, at least one, no repeats), planar surface."""
    specs = [builder._object(o) for o in objects]
    names = [s.name for s in specs]
    if not specs:
        raise ValueError("objects: need at least one object for a union scene")
    if len(set(names)) != len(names):
        raise ValueError(f"objects: each object once, got {names}")
    if options.support != "feet":
        raise ValueError(f"SceneOptions.support: a union scene needs 'feet' (each object's feet are moved into "
                         f"place), got {options.support!r}; allowed here: ['feet']")
    options = dataclasses.replace(options, include_visuals=False)
    model, index = builder.build_model(specs[0], "planar", options, also=specs[1:])
    b = index.object_body_id
    body_geoms = range(model.body_geomadr[b], model.body_geomadr[b] + model.body_geomnum[b])
    # C MuJoCo skips geom_pos / body_ipos where the compiler found a frame equal to the body's or its inertia's;
    # the variants move those frames, so every one is computed (MJX always does).
    model.geom_sameframe[list(body_geoms)] = 0
    model.body_sameframe[b] = 0
    park = np.asarray(PARK_OFFSET_M, np.float64)
    rows = {}
    for spec in specs:
        own, own_index = builder.build_model(spec, "planar", options)
        ob = own_index.object_body_id
        pos, quat = model.geom_pos.copy(), model.geom_quat.copy()
        for g in body_geoms:
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g)
            k = _geom_id(own, name)
            if k >= 0:  # this object's part or a support foot: where its own scene has it
                pos[g], quat[g] = own.geom_pos[k], own.geom_quat[k]
            else:
                pos[g] = model.geom_pos[g] + park
        rows[spec.name] = {"geom_pos": pos, "geom_quat": quat,
                           **{f: np.array(getattr(own, f)[ob]) for f in OBJECT_BODY_FIELDS}}
    return UnionModel(model, index, tuple(specs), rows, max(len(s.parts) for s in specs))


def apply_rows(model: mujoco.MjModel, index: builder.SceneIndex, rows: dict) -> None:
    """Write one object's variant rows into a C union model in place (to step it with C MuJoCo)."""
    b = index.object_body_id
    model.geom_pos[:] = rows["geom_pos"]
    model.geom_quat[:] = rows["geom_quat"]
    for f in OBJECT_BODY_FIELDS:
        getattr(model, f)[b] = rows[f]
