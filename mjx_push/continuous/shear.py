"""Post-contact shear: what it is (:class:`Shear`), how the simulated contact gives it, and frames rendered with it.

The shear is the tip's tangential slide ``(dx, dy)`` (mm, sensor x and y) and its twist about the contact
normal (deg) relative to the object since the first touch. Where the skin sticks it lags the tip, so the
contact markers move by the opposite of the slide in the sensor frame (with the object) and turn the other
way, saturating at the skin's stick-slip limits: :func:`mjx_push.tactile.render.marker_positions` holds that
model. :func:`render` and :func:`observe` take the shear as one pytree; at zero shear their frames are the
renderer's shear-free frames bit for bit.

:func:`shear_from_contact` computes the shear from MuJoCo quantities (metres, quaternions ``w, x, y, z``,
world frame) at the first touch and now (:class:`Touch`); :func:`follow` carries the first touch along a
trajectory: it latches on the first step in contact and lets go when contact is lost.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

from mjx_push import contact, geometry
from mjx_push.tactile import preprocess as pre
from mjx_push.tactile import render as rnd


@struct.dataclass
class Shear:
    """Post-contact shear, ``jax.Array`` leaves: ``slide_mm (2,)`` (the tip's tangential slide over the
    object, sensor x and y) and ``twist_deg ()`` (the tip's turn about the contact normal), since first touch."""

    slide_mm: jax.Array
    twist_deg: jax.Array

    @classmethod
    def zero(cls, dtype=jnp.float32) -> Shear:
        """No shear: the frames of the renderer without shear."""
        return cls(jnp.zeros(2, dtype), jnp.zeros((), dtype))

    @classmethod
    def of(cls, dx_mm, dy_mm, twist_deg=0.0) -> Shear:
        """A shear from its three numbers (mm, mm, deg)."""
        return cls(jnp.asarray([dx_mm, dy_mm], jnp.float32), jnp.asarray(twist_deg, jnp.float32))


def _or_zero(shear: Shear | None) -> Shear:
    return Shear.zero() if shear is None else shear


def render(cfg: rnd.RenderConfig, T_OS_mm, prisms: contact.PrismSet, key, shear: Shear | None = None, skin=None):
    """:func:`mjx_push.tactile.render.render` with the shear as one input (None: zero): uint8 ``(H, W)``."""
    s = _or_zero(shear)
    return rnd.render(cfg, T_OS_mm, prisms, s.slide_mm, key, s.twist_deg, skin)


def observe(cfg: rnd.RenderConfig, pre_params: pre.PreprocessParams, T_OS_mm, prisms, key, shear: Shear | None = None):
    """The preprocessed image (what the CNN sees) of a sheared frame, the project's usual preprocessing."""
    return pre.preprocess_jax(render(cfg, T_OS_mm, prisms, key, shear), pre_params)


def marker_centres(cfg: rnd.RenderConfig, T_OS_mm, prisms: contact.PrismSet, shear: Shear | None = None, skin=None):
    """Noise-free marker image centres ``(M, 2)`` (col, row px) and pin tips ``(M, 3)`` (mm) under the shear."""
    s = _or_zero(shear)
    return rnd.render_markers(cfg, T_OS_mm, prisms, s.slide_mm, s.twist_deg, skin)


@struct.dataclass
class Touch:
    """MuJoCo quantities at one instant (world frame, metres): the sensor body's ``tip_pos_m (3,)`` and
    ``tip_quat (4,)`` (the mocap pose: origin at the tip centre, +z out of the tip), the object's
    ``obj_pos_m (3,)`` and ``obj_quat (4,)``, and ``normal_w (3,)``, the contact normal from the tip into the
    object (:func:`mjx_push.contact.contact_pose`'s ``-n_B``)."""

    tip_pos_m: jax.Array
    tip_quat: jax.Array
    obj_pos_m: jax.Array
    obj_quat: jax.Array
    normal_w: jax.Array


def _sensor_in_object(t: Touch):
    T_WS = geometry.mujoco_to_matrix_mm(t.tip_pos_m, t.tip_quat)
    T_WO = geometry.mujoco_to_matrix_mm(t.obj_pos_m, t.obj_quat)
    return geometry.compose(geometry.inverse(T_WO), T_WS), T_WS


def shear_from_contact(first: Touch, now: Touch) -> Shear:
    """The shear since ``first`` (mm, deg; sensor frame now), from MuJoCo poses in metres.

    Slide: the tip centre's displacement over the object since the first touch, in the sensor frame now,
    less its part along the contact normal (pressing in is depth, not shear); its sensor (x, y). Twist: the
    turn of the sensor relative to the object about the normal, the twist part of a swing-twist split of the
    relative rotation. Only the relative motion of tip and object counts.
    """
    T_OS0, _ = _sensor_in_object(first)
    T_OS, T_WS = _sensor_in_object(now)
    d_S = T_OS[:3, :3].T @ (T_OS[:3, 3] - T_OS0[:3, 3])
    n_S = T_WS[:3, :3].T @ jnp.asarray(now.normal_w, d_S.dtype)
    n_S = n_S / jnp.linalg.norm(n_S)
    d_tan = d_S - jnp.dot(d_S, n_S) * n_S
    q = geometry.matrix_to_quat(T_OS0[:3, :3].T @ T_OS[:3, :3])  # w >= 0; the axis is the same in S0 and S
    twist = 2.0 * geometry.safe_atan2(jnp.dot(q[1:], n_S), q[0])
    return Shear(d_tan[:2], jnp.degrees(twist))


def follow(first: Touch, now: Touch, was_touching, touching) -> tuple[Touch, Shear]:
    """One step along a trajectory: the first touch to carry on, and the shear now.

    The first touch is kept while contact lasts (``was_touching``), and is ``now`` otherwise, so it latches
    on the first step in contact; out of contact (``touching`` False) the shear is zero.
    """
    keep = jnp.asarray(was_touching) & jnp.asarray(touching)
    first = jax.tree_util.tree_map(lambda a, b: jnp.where(keep, a, b), first, now)
    s = shear_from_contact(first, now)
    zero = Shear.zero(s.slide_mm.dtype)
    return first, jax.tree_util.tree_map(lambda a, b: jnp.where(touching, a, b), s, zero)
