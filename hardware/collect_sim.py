"""``mjx-push collect-tactile --robot sim``: a kinematic robot over the simulated flat training surface.

:class:`FlatSurfaceSim` plays the :class:`~mjx_push.hardware.robot.Robot`
interface without physics (a tip pressed into a flat surface needs none) and
tracks the slide's shear; :class:`FlatSurfaceTacTip` renders its frames with
the tactile renderer the simulated data sets use.
"""

from __future__ import annotations

import functools
import time

import jax
import jax.numpy as jnp
import numpy as np

from mjx_push.hardware.robot import Robot, RobotDisconnected, as_transform, inverse_np
from mjx_push.tactile import dataset, render


class FlatSurfaceSim(Robot):
    """``--robot sim``: a kinematic robot over the simulated flat training surface, tracking the slide shear.

    The tip goes exactly where it is commanded (no physics is needed to press
    a tip into a flat surface); while it stays in contact, its tangential motion
    (sensor x, y) accumulates as the shear the renderer's stick-slip skin sees;
    leaving contact resets it. ``camera()`` is its TacTip.
    """

    def __init__(self, T_base_surface, tip_radius_mm: float = 20.0):
        self.F = as_transform(T_base_surface, "T_base_surface")
        self.R = float(tip_radius_mm)
        T_OF = np.eye(4)
        T_OF[:3, :3] = np.diag([1.0, -1.0, -1.0])  # rot_x(pi)
        T_OF[2, 3] = self.R
        self.T_base_object = self.F @ inverse_np(T_OF)  # the surface box: top face z = 0, normal +z
        self.prisms = dataset.flat_surface()
        self.T = self.F.copy()
        self.T[:3, 3] -= 30.0 * self.F[:3, 2]  # start 30 mm above the surface
        self.shear = np.zeros(2)
        self.closed = False

    def depth_mm(self, T) -> float:
        """Depth of the undeformed tip into the surface at sensor pose ``T`` (negative: clear of it)."""
        p_O = inverse_np(self.T_base_object) @ np.append(np.asarray(T)[:3, 3], 1.0)
        return self.R - float(p_O[2])

    def move_to(self, T_base_sensor_mm, *, speed_mm_s=None, accel_mm_s2=None) -> None:
        if self.closed:
            raise RobotDisconnected("simulated collection robot: closed")
        T = as_transform(T_base_sensor_mm, "T_base_sensor_mm")
        if self.depth_mm(T) > 0 and self.depth_mm(self.T) > 0:
            d = T[:3, 3] - self.T[:3, 3]
            n = self.F[:3, 2]
            d_t = d - (d @ n) * n
            self.shear = self.shear + (T[:3, :3].T @ d_t)[:2]
        else:
            self.shear = np.zeros(2)
        self.T = T

    def sensor_pose(self) -> np.ndarray:
        return self.T.copy()

    def stop(self) -> None:
        pass

    def close(self) -> None:
        self.closed = True

    def camera(self, render_cfg=None, seed: int = 0) -> FlatSurfaceTacTip:
        return FlatSurfaceTacTip(self, render_cfg, seed)


@functools.lru_cache(maxsize=4)
def _flat_render_fn(cfg):
    """Jitted ``render(cfg, T_OS, prisms, shear, key)``, shared by every simulated rig of one render config."""
    return jax.jit(lambda T_OS, prisms, shear, key: render.render(cfg, T_OS, prisms, shear, key))


class FlatSurfaceTacTip:
    """Frames of the simulated TacTip on the flat surface (``latest``: the frame-source interface)."""

    def __init__(self, rig: FlatSurfaceSim, render_cfg=None, seed: int = 0):
        self.rig = rig
        self.cfg = render_cfg or render.RenderConfig()
        self._render = _flat_render_fn(self.cfg)
        self._key = jax.random.PRNGKey(seed)
        self.frames = 0
        self.last_info: dict | None = None

    def warm_up(self) -> None:
        """Compile the renderer (seconds) so the first frame comes in time."""
        self._render(jnp.eye(4, dtype=jnp.float32), self.rig.prisms, jnp.zeros(2, jnp.float32), self._key)

    def latest(self, timeout_s: float = 1.0, newer_than: float | None = None):
        t = time.monotonic()
        T_OS = inverse_np(self.rig.T_base_object) @ self.rig.T
        self.frames += 1
        img = np.asarray(
            self._render(
                jnp.asarray(T_OS, jnp.float32),
                self.rig.prisms,
                jnp.asarray(self.rig.shear, jnp.float32),
                jax.random.fold_in(self._key, self.frames),
            )
        )
        self.last_info = {"T_object_sensor": T_OS.tolist(), "shear_mm": self.rig.shear.tolist()}
        return img, t

    def close(self) -> None:
        pass
