"""The robot abstraction's moves in MJX: a smooth straight move or tap as mocap waypoints, played step by step.

A move's substeps follow a cosine speed profile (ease in and out) from one sensor pose to the next, the tip's
mocap body on each waypoint for one ``mjx.step``. ``mjx_push.motion`` is the same in NumPy for C MuJoCo.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from mujoco import mjx

from mjx_push import geometry


def translate_z(T, dz):
    """``T`` moved by ``dz`` mm along its own z axis (the sensor's central axis)."""
    return T.at[:3, 3].add(dz * T[:3, 2])


def profile(n, dtype):
    """Cosine ease-in/out fractions of a phase of ``n`` substeps (last = 1)."""
    t = jnp.arange(1, n + 1, dtype=dtype) / n
    return 0.5 - 0.5 * jnp.cos(jnp.pi * t)


def waypoints(T0, T1, n):
    """Mocap positions (m) and quaternions along a smooth straight move from T0 to T1 (mm)."""
    s = profile(n, T0.dtype)[:, None]
    p0, q0 = geometry.matrix_mm_to_mujoco(T0)
    p1, q1 = geometry.matrix_mm_to_mujoco(T1)
    q1 = jnp.where(jnp.dot(q0, q1) < 0, -q1, q1)
    pos = (1 - s) * p0 + s * p1
    q = (1 - s) * q0 + s * q1
    return pos, q / jnp.linalg.norm(q, axis=-1, keepdims=True)


def simulate(model, data, mocap_id, pos, quat):
    """Step physics once per waypoint, the TacTip's mocap body following the waypoints."""
    return simulate_keeping(model, data, mocap_id, pos, quat, 0, 0, 0)[0]


def simulate_keeping(model, data, mocap_id, pos, quat, keep_step, adr, size):
    """:func:`simulate`, also returning ``qpos[adr:adr + size]`` after waypoint ``keep_step`` (static): one
    scan, so one traced copy of ``mjx.step``, where a mid-way observation would otherwise split it in two."""

    def sub(carry, wp):
        d, kept = carry
        i, p, q = wp
        d = d.replace(mocap_pos=d.mocap_pos.at[mocap_id].set(p), mocap_quat=d.mocap_quat.at[mocap_id].set(q))
        d = mjx.step(model, d)
        kept = jnp.where(i == keep_step, d.qpos[adr : adr + size], kept)
        return (d, kept), None

    kept0 = jnp.zeros(size, data.qpos.dtype)
    (data, kept), _ = jax.lax.scan(sub, (data, kept0), (jnp.arange(pos.shape[0]), pos, quat))
    return data, kept
