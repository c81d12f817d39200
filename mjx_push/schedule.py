"""Gain scheduling: controller gains that vary smoothly with the distance to the target.

The paper switches its target alignment off inside a 60 mm *approach zone*
(``Gains.approach_radius``) because the alignment loop destabilises the push
close to the target, and names "more sophisticated gain-scheduling methods"
as the way to dispense with the zone (Section V). A :class:`ScheduledGains`
holds two complete gain sets, ``near`` (at the target) and ``far``, and a
sigmoid blend in the distance ``d`` from the sensor to the target::

    lam(d) = sigmoid((d - blend_radius) / blend_width)
    gains(d) = near + lam(d) * (far - near)          (every Gains field)

so at ``d >> blend_radius`` the controller runs ``far`` and near the target
``near``; with ``approach_radius = 0`` in both sets the hard zone is gone and
the tuner can shape the transition. :func:`scheduled_step` computes the blended
:class:`~mjx_push.control.Gains` and calls :func:`mjx_push.control.step`
unchanged, so the controller itself is not edited. ``near == far`` reproduces
``control.step`` exactly (the blend adds ``lam * 0``).

``stop_radius`` (when a push sequence ends) is taken from ``near``: it is the
radius at which the trial stops, not a gain that varies along the way.

The trial dispatches on the controller's type (:func:`step_fn_for`), so every runner (scenario runs,
``mjx-push reproduce``, the tuner, the robot deploy) takes a schedule where it takes a gain set.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import jax
import jax.numpy as jnp
from flax import struct
from pydantic import Field

from mjx_push import control, validation

#: Gains fields in their flat layout (see :func:`gains_to_flat`): the (6,) vector fields, then the scalars.
FIELDS = control.VECTOR_FIELDS + control.SCALAR_FIELDS
FLAT_SIZE = 6 * len(control.VECTOR_FIELDS) + len(control.SCALAR_FIELDS)
CHANNELS = ("x", "y", "z", "alpha", "beta", "gamma")


def field_offset(field: str) -> int:
    """Index of ``field``'s first entry in the flat layout."""
    if field in control.VECTOR_FIELDS:
        return 6 * control.VECTOR_FIELDS.index(field)
    return 6 * len(control.VECTOR_FIELDS) + control.SCALAR_FIELDS.index(field)


def gains_to_flat(g: control.Gains) -> jax.Array:
    """``(FLAT_SIZE,)`` vector of every field, vector fields first (``control.VECTOR_FIELDS`` order)."""
    parts = [jnp.reshape(getattr(g, f), (-1,)) for f in FIELDS]
    return jnp.concatenate(parts)


def flat_to_gains(v: jax.Array) -> control.Gains:
    """Inverse of :func:`gains_to_flat` (pure, differentiable)."""
    out = {}
    for f in FIELDS:
        o = field_offset(f)
        out[f] = v[o : o + 6] if f in control.VECTOR_FIELDS else v[o]
    return control.Gains(**out)


@struct.dataclass
class ScheduledGains:
    """Two gain sets blended by a sigmoid in the distance to the target (mm)."""

    near: control.Gains
    far: control.Gains
    blend_radius: jax.Array  # () mm: lam = 1/2 here
    blend_width: jax.Array  # () mm: the sigmoid's scale (10-90 % over ~4.4 widths)

    @property
    def stop_radius(self) -> jax.Array:
        return self.near.stop_radius

    @classmethod
    def constant(cls, g: control.Gains, blend_radius=60.0, blend_width=10.0) -> ScheduledGains:
        """``g`` everywhere (``near == far``): behaves exactly like ``control.step`` with ``g``."""
        dt = g.kp.dtype
        return cls(g, g, jnp.asarray(blend_radius, dt), jnp.asarray(blend_width, dt))

    def to_dict(self) -> dict:
        return {
            "near": self.near.to_dict(),
            "far": self.far.to_dict(),
            "blend_radius_mm": float(self.blend_radius),
            "blend_width_mm": float(self.blend_width),
        }

    @classmethod
    def from_dict(cls, d: dict, dtype=jnp.float32, where: str = "schedule") -> ScheduledGains:
        """Build from :meth:`to_dict`'s mapping, validated (:class:`ScheduleModel`; ``InputError`` names the field)."""
        m = validation.validate(ScheduleModel, d, where)
        return cls(
            control.Gains.from_dict(m.near, dtype, where=f"{where}.near"),
            control.Gains.from_dict(m.far, dtype, where=f"{where}.far"),
            jnp.asarray(m.blend_radius_mm, dtype),
            jnp.asarray(m.blend_width_mm, dtype),
        )


class ScheduleModel(validation.Strict):
    """A schedule file's fields: two gain sets and the blend (mm)."""

    near: dict
    far: dict
    blend_radius_mm: validation.F32 = Field(ge=0.0)
    blend_width_mm: validation.F32 = Field(gt=0.0)


def blend_weight(sg: ScheduledGains, distance) -> jax.Array:
    """``lam(d)`` in (0, 1): 0 near the target (``near`` gains), 1 far away."""
    return jax.nn.sigmoid((distance - sg.blend_radius) / sg.blend_width)


def blended_gains(sg: ScheduledGains, distance) -> control.Gains:
    """The gains at distance ``distance`` (mm) from the target."""
    lam = blend_weight(sg, distance)
    return jax.tree.map(lambda n, f: n + lam.astype(n.dtype) * (f - n), sg.near, sg.far)


def scheduled_step(sg: ScheduledGains, state: control.ControllerState, sensor_pose, contact_pose, target_pose):
    """:func:`mjx_push.control.step` with the gains blended at the current distance to the target.

    Same signature and outputs as ``control.step`` (``sg`` in place of the gains);
    the distance is the sensor origin's to the target (``control.target_offset``).
    """
    distance, _ = control.target_offset(sensor_pose, target_pose)
    return control.step(blended_gains(sg, distance), state, sensor_pose, contact_pose, target_pose)


def save_scheduled_gains(sg: ScheduledGains, path, meta: dict | None = None) -> None:
    """Write a schedule file (JSON) atomically: ``{"schedule": {...}, "tuning": meta}``."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    body = {"schedule": sg.to_dict()}
    if meta:
        body["tuning"] = meta
    tmp.write_text(json.dumps(body, indent=2) + "\n")
    os.replace(tmp, path)


# --- a controller that is either a plain gain set or a schedule ------------------------------------------------
# Everything that runs the controller (scenario runs, `mjx-push reproduce`, the robot deploy and replay) takes
# either; these helpers keep the choice in one place.


def is_scheduled(g) -> bool:
    """Whether ``g`` is a :class:`ScheduledGains` (else a plain ``control.Gains``)."""
    return isinstance(g, ScheduledGains)


def controller_from_dict(d: dict, dtype=jnp.float32, where: str = "gains"):
    """A ``Gains`` or ``ScheduledGains`` from its ``to_dict()`` (a schedule has ``near`` and ``far`` keys)."""
    if isinstance(d, dict) and isinstance(d.get("schedule"), dict):
        return ScheduledGains.from_dict(d["schedule"], dtype, where=f"{where}.schedule")
    if isinstance(d, dict) and ("near" in d or "far" in d):
        return ScheduledGains.from_dict(d, dtype, where=where)
    if isinstance(d, dict) and isinstance(d.get("gains"), dict):
        d = d["gains"]
    return control.Gains.from_dict(d, dtype, where=where)


def load_controller(path, dtype=jnp.float32):
    """A gains file (``control.save_gains``) or a schedule file (:func:`save_scheduled_gains`, a ``schedule`` key).

    The one reader of controller files, so every runner takes either kind; a bad file raises
    ``validation.InputError`` naming the file and the field."""
    d = validation.read_yaml(path, validation.InputError, "gains file")
    try:
        return controller_from_dict(d, dtype)
    except validation.InputError as e:
        raise validation.InputError(f"gains file {path}: {e}") from None


def step_fn_for(g):
    """The controller step that takes ``g``: :func:`scheduled_step` for a schedule, else ``control.step``; the
    trial dispatches on the gains' type with it, so no caller passes a step function."""
    return scheduled_step if is_scheduled(g) else control.step


def as_scheduled(g) -> ScheduledGains:
    """``g`` itself if it is a schedule, else :meth:`ScheduledGains.constant` (runs exactly like ``g``)."""
    return g if is_scheduled(g) else ScheduledGains.constant(g)


def reference_contact(g) -> jax.Array:
    """The reference contact pose at the target (a schedule's ``near`` set; they are equal in tuned schedules)."""
    return g.near.reference_contact if is_scheduled(g) else g.reference_contact
