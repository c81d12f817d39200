"""The paper's known-surface assumption: the tip moves parallel to the supporting surface.

Lloyd & Lepora (Section III.A) assume "that we know or can measure the sensor contact angle in the vertical
plane ... needed to keep it moving parallel to the surface and avoid collisions with the surface or lose
contact with the object". Tactile servoing alone does not keep the height: its beta channel turns the
sensor perpendicular to the pushed face, which on a curved surface is tilted by the slope under the
object, some 45 mm ahead of the tip. On the convex surface that tangent always points below the arc
under the tip, so a 400 mm push took the tip centre ~16 mm closer to the foam and ended it 11 mm inside
it (the scenes carry no tip-foam contact); on the concave surface it rose.

:func:`holder` realises the assumption: each commanded pose keeps the height above the surface
that the trial started with (:func:`clearance_mm` of the start pose), its orientation and its position
along the surface left as the controller made them. The surface is the trial's heightfield
(``hfield_data``), read the way MuJoCo lays it out; the functions take ``xp`` (``numpy`` or
``jax.numpy``) so that the MJX trial, the C MuJoCo twin and the NumPy baseline share them (this
module imports only NumPy). Base frame, mm.
"""

from __future__ import annotations

import numpy as np

#: Adds to a (4, 4) transform's base-z translation (the work x axis, up).
_UP_T = np.zeros((4, 4))
_UP_T[2, 3] = 1.0


def surface_height_b_mm(xp, hfield_data, x_b, y_b, bounds_mm, level_mm, relief_mm, shape):
    """Base-frame height (mm) of the foam top below base ``(x_b, y_b)``: bilinear in the heightfield.

    ``hfield_data``: ``(nrow * ncol,)`` elevation in [0, 1] (``mjx.Model.hfield_data``); columns run along
    base x from ``bounds_mm[0]`` to ``bounds_mm[1]``, rows along base y from ``bounds_mm[2]`` to
    ``bounds_mm[3]``; elevation 1 is ``relief_mm`` above ``level_mm``. Outside the field, its edge value.
    """
    nrow, ncol = shape
    data = xp.reshape(xp.asarray(hfield_data), (nrow, ncol))
    bx0, bx1, by0, by1 = bounds_mm
    u = xp.clip((x_b - bx0) / (bx1 - bx0) * (ncol - 1), 0.0, ncol - 1.0)
    v = xp.clip((y_b - by0) / (by1 - by0) * (nrow - 1), 0.0, nrow - 1.0)
    c = xp.clip(xp.floor(u), 0, ncol - 2).astype(np.int32)
    r = xp.clip(xp.floor(v), 0, nrow - 2).astype(np.int32)
    fu, fv = u - c, v - r
    top = data[r, c] * (1 - fu) + data[r, c + 1] * fu
    bottom = data[r + 1, c] * (1 - fu) + data[r + 1, c + 1] * fu
    return level_mm + relief_mm * (top * (1 - fv) + bottom * fv)


def height_fn(xp, hfield_data, static):
    """``(x_b, y_b) -> height`` for a trial's surface; ``static``: a ``trial.SceneStatic`` or its dict."""
    get = static.get if isinstance(static, dict) else lambda k: getattr(static, k)
    bounds, level, relief, shape = (
        get(k) for k in ("surface_bounds_mm", "surface_level_mm", "surface_relief_mm", "hfield_shape")
    )
    return lambda x_b, y_b: surface_height_b_mm(xp, hfield_data, x_b, y_b, bounds, level, relief, shape)


def clearance_mm(T_BS, height):
    """Height (mm) of the tip centre of ``T_BS`` (4, 4) above the surface ``height(x_b, y_b)`` below it."""
    return T_BS[2, 3] - height(T_BS[0, 3], T_BS[1, 3])


def hold_clearance(T_cmd, clearance, height):
    """``T_cmd`` (4, 4) moved along the vertical so that its tip centre is ``clearance`` mm above the surface."""
    return T_cmd + (clearance - clearance_mm(T_cmd, height)) * _UP_T.astype(T_cmd.dtype)


def holder(xp, hfield_data, static, T_start):
    """``T_cmd -> T_cmd`` held at ``T_start``'s clearance above the trial's surface (see the module docstring).

    ``hfield_data`` and ``static`` as for :func:`height_fn`; ``T_start`` (4, 4) is the trial's start pose.
    """
    height = height_fn(xp, hfield_data, static)
    clearance = clearance_mm(T_start, height)
    return lambda T_cmd: hold_clearance(T_cmd, clearance, height)
