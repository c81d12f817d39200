"""Contact geometry between the TacTip and an object, in JAX.

Objects are unions of vertical convex polygon prisms and circular cylinders
(``scenes.objects``). Here they become a padded :class:`PrismSet` pytree so
that one jitted function serves every object, with exact signed distances (a
polygon or circle extrusion has a closed-form SDF) and outward normals. On top of that sits the
*true contact pose* ``^F p_S`` the paper's CNN estimates: the depth the
undeformed 20 mm hemisphere would reach into the object and the two contact
angles of the sensor axis against the surface normal.

Feature frame F (the paper's contact frame): origin where the tip centre sits
at zero depth, z axis along the contact normal *into* the object, x axis in the
plane of the normal and the sensor's x axis (so gamma = 0 by construction: the
CNN was trained on poses with gamma = 0, and rotation about a flat face's
normal is not observable). When the sensor is level, F's x axis is vertical.
"""

from __future__ import annotations

from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_push import geometry


@struct.dataclass
class PrismSet:
    """Padded parts in the object frame (mm): ``verts_mm (P, V, 2)``, ``nverts (P,)``, ``z_range_mm (P, 2)``,
    ``circle_mm (P, 3)``.

    Polygons are convex and counter-clockwise; a polygon with fewer than V
    vertices repeats its last vertex (zero-length edges are ignored). A row of
    ``circle_mm`` is ``(cx, cy, radius)`` for a cylinder part (its polygon is
    then a stand-in triangle that the SDF ignores) and zeros for a prism.
    """

    verts_mm: jax.Array
    nverts: jax.Array
    z_range_mm: jax.Array
    circle_mm: jax.Array


def prism_set(parts: Sequence, max_verts: int | None = None, max_parts: int | None = None) -> PrismSet:
    """Pack parts (``vertices_mm``, ``z_min_mm``, ``z_max_mm``; ``centre_mm`` and ``radius_mm`` for a
    cylinder) into a :class:`PrismSet`, of ``max_verts`` vertices and ``max_parts`` parts when given (the
    last part repeated: a union with itself, the same SDF) so that different objects share one shape."""
    parts = list(parts)
    if max_parts is not None:
        if max_parts < len(parts):
            raise ValueError(f"max_parts={max_parts} is smaller than the object's {len(parts)} parts")
        parts += [parts[-1]] * (max_parts - len(parts))
    radii = [float(getattr(p, "radius_mm", 0.0) or 0.0) for p in parts]
    polys = [np.asarray(p.vertices_mm, np.float32)[: 3 if r else None] for p, r in zip(parts, radii, strict=True)]
    n = [len(v) for v in polys]
    V = max(n) if max_verts is None else max_verts
    if V < max(n):
        raise ValueError(f"max_verts={V} is smaller than the largest part ({max(n)} vertices)")
    verts = np.zeros((len(parts), V, 2), np.float32)
    for i, v in enumerate(polys):
        verts[i, : len(v)] = v
        verts[i, len(v) :] = v[-1]
    z = np.array([[p.z_min_mm, p.z_max_mm] for p in parts], np.float32)
    circ = np.array(
        [[*p.centre_mm, r] if r else [0.0, 0.0, 0.0] for p, r in zip(parts, radii, strict=True)], np.float32
    )
    return PrismSet(jnp.asarray(verts), jnp.asarray(n, jnp.int32), jnp.asarray(z), jnp.asarray(circ))


def _safe_norm(v, axis=-1, keepdims=False):
    sq = jnp.sum(v * v, axis=axis, keepdims=keepdims)
    pos = sq > 0
    return jnp.where(pos, jnp.sqrt(jnp.where(pos, sq, 1.0)), 0.0)


def _normalize(v):
    n = _safe_norm(v, keepdims=True)
    return v / jnp.where(n > 0, n, 1.0)


def _polygon_sdf(verts, nv, p2):
    """Signed 2D distance, closest boundary point and outward normal for one convex CCW polygon."""
    V = verts.shape[0]
    idx = jnp.arange(V)
    a = verts
    b = verts[jnp.where(idx + 1 < nv, idx + 1, 0)]
    valid = idx < nv
    e = b - a
    elen2 = jnp.sum(e * e, -1)
    t = jnp.clip(jnp.sum((p2 - a) * e, -1) / jnp.where(elen2 > 0, elen2, 1.0), 0.0, 1.0)
    c = a + t[:, None] * e
    dist = _safe_norm(p2 - c)
    dist = jnp.where(valid & (elen2 > 0), dist, jnp.inf)
    i = jnp.argmin(dist)
    n_edge = _normalize(jnp.stack([e[:, 1], -e[:, 0]], -1))
    side = jnp.where(valid & (elen2 > 0), jnp.sum(n_edge * (p2 - a), -1), -jnp.inf)
    inside = jnp.max(side) <= 0
    d = jnp.where(inside, -dist[i], dist[i])
    n_out = jnp.where(inside, n_edge[i], _normalize(p2 - c[i]))
    return d, c[i], n_out


def _circle_sdf(circle, p2):
    """Signed 2D distance and outward normal of the disc ``circle = (cx, cy, r)``."""
    v = p2 - circle[:2]
    return _safe_norm(v) - circle[2], _normalize(v)


def _prism_sdf(verts, nv, zr, circle, p):
    """Exact SDF of one vertical polygon or circle extrusion, with the outward normal at the closest point."""
    d_poly, _, n_poly = _polygon_sdf(verts, nv, p[:2])
    d_circ, n_circ = _circle_sdf(circle, p[:2])
    is_circle = circle[2] > 0
    d2 = jnp.where(is_circle, d_circ, d_poly)
    n2 = jnp.where(is_circle, n_circ, n_poly)
    z0, z1 = zr[0], zr[1]
    above = p[2] > 0.5 * (z0 + z1)
    dz = jnp.where(above, p[2] - z1, z0 - p[2])
    sz = jnp.where(above, 1.0, -1.0)
    corner = (d2 > 0) & (dz > 0)
    d_corner = _safe_norm(jnp.stack([d2, dz]))
    sdf = jnp.where(corner, d_corner, jnp.maximum(d2, dz))
    n_corner = _normalize(jnp.concatenate([n2 * d2, sz[None] * dz]))
    n_side = jnp.concatenate([n2, jnp.zeros(1, p.dtype)])
    n_cap = jnp.array([0.0, 0.0, 1.0], p.dtype) * sz
    normal = jnp.where(corner, n_corner, jnp.where(d2 >= dz, n_side, n_cap))
    return sdf, normal


def sdf(prisms: PrismSet, p_obj_mm):
    """Signed distance (mm) and outward unit normal of the part union at object-frame points ``(..., 3)``."""
    p = jnp.asarray(p_obj_mm, prisms.verts_mm.dtype)
    flat = p.reshape(-1, 3)

    def one(q):
        d, n = jax.vmap(_prism_sdf, in_axes=(0, 0, 0, 0, None))(
            prisms.verts_mm, prisms.nverts, prisms.z_range_mm, prisms.circle_mm, q
        )
        k = jnp.argmin(d)
        return d[k], n[k]

    d, n = jax.vmap(one)(flat)
    return d.reshape(p.shape[:-1]), n.reshape(p.shape)


def distance_np(prisms: PrismSet, p_obj_mm) -> np.ndarray:
    """:func:`sdf`'s signed distance (mm) in NumPy float32, op for op, at object-frame points ``(..., 3)``: set-up
    code (placement) evaluates it on many small batches, where a jitted call's dispatch and per-shape compiles
    would cost more than the arithmetic."""
    f32 = np.float32
    verts = np.asarray(prisms.verts_mm, f32)
    nv = np.asarray(prisms.nverts)
    zr = np.asarray(prisms.z_range_mm, f32)
    circ = np.asarray(prisms.circle_mm, f32)
    p = np.asarray(p_obj_mm, f32)
    flat = p.reshape(-1, 1, 3)  # (N, 1 part, xyz)
    idx = np.arange(verts.shape[1])
    a = verts  # (P, V, 2)
    b = np.take_along_axis(verts, np.where(idx + 1 < nv[:, None], idx + 1, 0)[..., None], 1)
    e = b - a
    elen2 = e[..., 0] * e[..., 0] + e[..., 1] * e[..., 1]
    ok = (idx < nv[:, None]) & (elen2 > 0)
    elen = np.sqrt(elen2)
    n_edge = np.stack([e[..., 1], -e[..., 0]], -1) / np.where(elen > 0, elen, f32(1))[..., None]
    q = flat[:, :, None, :2] - a  # (N, P, V, 2)
    t = np.clip((q[..., 0] * e[..., 0] + q[..., 1] * e[..., 1]) / np.where(elen2 > 0, elen2, f32(1)), f32(0), f32(1))
    r = flat[:, :, None, :2] - (a + t[..., None] * e)
    dist = np.where(ok, np.sqrt(r[..., 0] * r[..., 0] + r[..., 1] * r[..., 1]), f32(np.inf)).min(-1)
    side = np.where(ok, n_edge[..., 0] * q[..., 0] + n_edge[..., 1] * q[..., 1], f32(-np.inf)).max(-1)
    d_poly = np.where(side <= 0, -dist, dist)
    v = flat[..., :2] - circ[:, :2]
    d_circ = np.sqrt(v[..., 0] * v[..., 0] + v[..., 1] * v[..., 1]) - circ[:, 2]
    d2 = np.where(circ[:, 2] > 0, d_circ, d_poly)
    z = flat[..., 2]
    above = z > f32(0.5) * (zr[:, 0] + zr[:, 1])
    dz = np.where(above, z - zr[:, 1], zr[:, 0] - z)
    d_corner = np.sqrt(d2 * d2 + dz * dz)
    d = np.where((d2 > 0) & (dz > 0), d_corner, np.maximum(d2, dz)).min(-1)
    return d.reshape(p.shape[:-1])


def contact_pose(T_BS, T_BO, prisms: PrismSet, tip_radius_mm=20.0):
    """True ``^F p_S`` = ``(0, 0, depth [mm], alpha, beta [deg], 0)`` and the normal (base frame).

    ``T_BS``: sensor pose (tip centre, z = central axis), ``T_BO``: object pose,
    both base-frame transforms in mm. ``depth = radius - distance`` from the tip
    centre to the object: positive when the undeformed hemisphere would
    penetrate (the gel's indentation), negative when out of contact.
    """
    c_obj = geometry.transform_points(geometry.inverse(T_BO), T_BS[:3, 3])
    dist, n_obj = sdf(prisms, c_obj)
    n_B = T_BO[:3, :3] @ n_obj
    depth = tip_radius_mm - dist
    z_F = -n_B
    s_x, s_z = T_BS[:3, 0], T_BS[:3, 2]
    y_F = _normalize(jnp.cross(z_F, s_x))
    x_F = jnp.cross(y_F, z_F)
    a = jnp.stack([x_F @ s_z, y_F @ s_z, z_F @ s_z])
    alpha = jnp.arctan2(-a[1], _safe_norm(a[jnp.array([0, 2])]))
    beta = jnp.arctan2(a[0], a[2])
    zero = jnp.zeros_like(depth)
    pose = jnp.stack([zero, zero, depth, jnp.rad2deg(alpha), jnp.rad2deg(beta), zero])
    return pose, n_B
