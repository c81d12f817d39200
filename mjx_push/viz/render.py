"""A recorded trial's scene through MuJoCo's own renderer: an oblique view and a view from above.

The scene is the run's model (``engine.build_scene(object, physics)``, the trial's surface in its heightfield);
each frame puts the object's free joint and the TacTip's mocap body at the recorded (or interpolated) poses.
Drawn into both views, on the foam: the sensor's path so far (blue), the object's (orange), the object's
outline every few moves (as in the paper's Figure 9b) and the 20 mm target circle (green).
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

from mjx_push import engine, frames
from mjx_push.scenes import objects as scene_objects
from mjx_push.scenes import polygons as scene_polygons
from mjx_push.scenes import surfaces as scene_surfaces
from mjx_push.viz import gl
from mjx_push.viz.record import RecordedTrial

#: The stop radius drawn around the target (``Gains.paper().stop_radius``), mm.
TARGET_RADIUS_MM = 20.0
SENSOR_RGBA = np.array([0.12, 0.47, 0.71, 1.0], np.float32)
OBJECT_RGBA = np.array([1.0, 0.5, 0.05, 0.9], np.float32)
OUTLINE_RGBA = np.array([0.3, 0.3, 0.45, 0.6], np.float32)
TARGET_RGBA = np.array([0.17, 0.63, 0.17, 1.0], np.float32)
#: Lines drawn this far (mm) above the foam so that they are not buried in it.
LIFT_MM = 1.0
OBLIQUE_FOVY_DEG = 45.0


def quat_mul(a, b) -> np.ndarray:
    """Hamilton products ``a * b`` of quaternions ``(..., 4)`` (w, x, y, z)."""
    aw, ax, ay, az = np.moveaxis(np.asarray(a, np.float64), -1, 0)
    bw, bx, by, bz = np.moveaxis(np.asarray(b, np.float64), -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        -1,
    )


def slerp(q0, q1, s) -> np.ndarray:
    """Spherical interpolation from unit quaternion ``q0`` (``s = 0``) to ``q1`` (``s = 1``), the short way."""
    q0, q1 = np.asarray(q0, np.float64), np.asarray(q1, np.float64)
    d = float(np.dot(q0, q1))
    if d < 0:
        q1, d = -q1, -d
    if d > 0.9995:  # nearly equal: the normalised chord is exact to float precision
        q = q0 + s * (q1 - q0)
        return q / np.linalg.norm(q)
    th = np.arccos(d)
    return (np.sin((1 - s) * th) * q0 + np.sin(s * th) * q1) / np.sin(th)


def work_to_mujoco(pos_w_mm, quat_w) -> tuple[np.ndarray, np.ndarray]:
    """Work-frame poses (mm, quaternions ``(..., 4)``) as MuJoCo world (= robot base) poses: metres, quaternions."""
    T = frames.work_frame_np()
    q_bw = np.zeros(4)
    mujoco.mju_mat2Quat(q_bw, np.ascontiguousarray(T[:3, :3]).ravel())
    pos = (np.asarray(pos_w_mm, np.float64) @ T[:3, :3].T + T[:3, 3]) / 1000.0
    return pos, quat_mul(q_bw, quat_w)


def on_foam_m(surface, yz_w_mm) -> np.ndarray:
    """Base-frame points (m) :data:`LIFT_MM` above the foam at work ``(y, z)`` points ``(n, 2)``."""
    yz = np.asarray(yz_w_mm, np.float64).reshape(-1, 2)
    x = scene_surfaces.surface_x_w_mm(surface, yz[:, 0], yz[:, 1]) + LIFT_MM
    return frames.work_point_to_base_np(np.column_stack([x, yz])) / 1000.0


def outline_yz(obj, pos_w_mm, quat_w, ring=None) -> np.ndarray:
    """The object's outline ``(m, 2)`` at one recorded pose, in work ``(y, z)`` (its base in the foam's plane):
    ``ring`` (object xy, mm; one of ``polygons.top_view_outlines_mm``), or the convex hull."""
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, np.asarray(quat_w, np.float64))
    o = scene_objects.object_outline_mm(obj) if ring is None else np.asarray(ring, np.float64)
    pts = np.column_stack([o, np.zeros(len(o))]) @ R.reshape(3, 3).T + pos_w_mm
    return pts[:, 1:3]


@dataclasses.dataclass(frozen=True)
class Overlay:
    """What is drawn on the foam, precomputed per trial (base frame, m)."""

    sensor_path: np.ndarray  # (n, 3) under each recorded sensor pose
    object_path: np.ndarray  # (n, 3)
    outlines: tuple  # (move index, (m, 3) closed loop) every few moves
    target_ring: np.ndarray  # (k, 3) closed loop


def overlay(rt: RecordedTrial, outline_every: int = 10, ring_points: int = 48) -> Overlay:
    mv = rt.moves
    every = sorted(set(range(0, rt.n_moves, outline_every)) | {rt.n_moves - 1})  # the final pose too
    rings = scene_polygons.top_view_outlines_mm(rt.object)  # the true outline: a T block as a T, not its hull
    loops = tuple(
        (k, on_foam_m(rt.surface, outline_yz(rt.object, mv["object_pos_w"][k], mv["object_quat_w"][k], r)))
        for k in every
        for r in rings
    )
    a = np.linspace(0, 2 * np.pi, ring_points + 1)
    ring = np.asarray(rt.target_w[1:3]) + TARGET_RADIUS_MM * np.column_stack([np.cos(a), np.sin(a)])
    sensor = on_foam_m(rt.surface, mv["sensor_pos_w"][:, 1:3]) + [0, 0, LIFT_MM / 1000]  # above the object's path
    return Overlay(sensor, on_foam_m(rt.surface, mv["object_pos_w"][:, 1:3]), loops, on_foam_m(rt.surface, ring))


_ZERO3, _EYE9 = np.zeros(3), np.eye(3).ravel()


def _segment(scn, a, b, radius_m: float, rgba) -> None:
    """Append a capsule from ``a`` to ``b`` to the scene (ignored once the scene is full)."""
    if scn.ngeom >= scn.maxgeom or (a[0] == b[0] and a[1] == b[1] and a[2] == b[2]):
        return
    g = scn.geoms[scn.ngeom]
    mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_CAPSULE, _ZERO3, _ZERO3, _EYE9, rgba)
    mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_CAPSULE, radius_m, a, b)
    scn.ngeom += 1


def _polyline(scn, pts, radius_m, rgba) -> None:
    for a, b in zip(pts[:-1], pts[1:], strict=True):
        _segment(scn, a, b, radius_m, rgba)


@dataclasses.dataclass(frozen=True)
class View:
    """A fixed free camera and its projection: ``fovy`` in degrees (perspective) or metres (orthographic)."""

    camera: mujoco.MjvCamera
    orthographic: bool
    fovy: float


def views(ov: Overlay, aspect: float, margin_m: float = 0.03) -> tuple[View, View]:
    """Cameras framing the whole trial: oblique (from behind the start and to one side, in perspective) and from
    above (orthographic, work +z up the image and work +y to the right, the paper's Figure 9b)."""
    pts = np.concatenate([ov.sensor_path, ov.object_path, ov.target_ring, *[loop for _, loop in ov.outlines]])
    lo, hi = pts.min(0) - margin_m, pts.max(0) + margin_m
    centre = (lo + hi) / 2
    top = mujoco.MjvCamera()
    top.type = mujoco.mjtCamera.mjCAMERA_FREE
    top.lookat[:] = centre
    top.distance, top.azimuth, top.elevation = 1.0, 0.0, -90.0  # image up: base +x (work +z)
    height = max(hi[0] - lo[0], (hi[1] - lo[1]) / aspect)
    oblique = mujoco.MjvCamera()
    oblique.type = mujoco.mjtCamera.mjCAMERA_FREE
    oblique.lookat[:] = centre
    push = ov.target_ring.mean(0) - ov.sensor_path[0]  # from the start towards the target
    oblique.azimuth = float(np.rad2deg(np.arctan2(push[1], push[0]))) + 35.0
    oblique.elevation = -35.0
    oblique.distance = 0.9 * np.hypot(*(hi[:2] - lo[:2])) / (2 * np.tan(np.deg2rad(OBLIQUE_FOVY_DEG) / 2))
    return View(oblique, False, OBLIQUE_FOVY_DEG), View(top, True, float(height))


def _lighting(model) -> None:
    """Soft, shadowless light (visual settings only): the default headlight and specular highlights wash the pale
    foam out from above, and the coarse heightfield's shadow map stripes it."""
    model.vis.headlight.ambient[:] = 0.2
    model.vis.headlight.diffuse[:] = 0.25
    model.light_diffuse[:] = 0.4
    model.vis.headlight.specular[:] = 0.0
    model.light_specular[:] = 0.0
    model.light_castshadow[:] = False
    model.mat_specular[:] = 0.1


class SceneViews:
    """Renders a :class:`RecordedTrial` from two fixed cameras; ``close()`` frees the GL context."""

    def __init__(self, rt: RecordedTrial, width: int, height: int, outline_every: int = 10):
        scene = engine.build_scene(rt.object, rt.physics)
        self.model = scene.mj_model
        hid = self.model.geom_dataid[mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, "surface")]
        adr, data = self.model.hfield_adr[hid], scene_surfaces.hfield_data(rt.surface)
        self.model.hfield_data[adr : adr + data.size] = data  # before the renderer uploads the heightfield
        _lighting(self.model)
        self.data = mujoco.MjData(self.model)
        self.qadr, self.mocap = scene.static.object_qpos_adr, scene.static.mocap_id
        self.rt, self.overlay = rt, overlay(rt, outline_every)
        self.renderer = gl.make_renderer(self.model, height, width)
        self.views = views(self.overlay, width / height)
        mv = rt.moves
        self.sensor = work_to_mujoco(mv["sensor_pos_w"], mv["sensor_quat_w"])
        self.object = work_to_mujoco(mv["object_pos_w"], mv["object_quat_w"])

    def _pose(self, poses, k: int, s: float):
        pos, quat = poses
        j = max(k - 1, 0)
        return (1 - s) * pos[j] + s * pos[k], slerp(quat[j], quat[k], s)

    def set_state(self, k: int, s: float = 1.0) -> None:
        """The scene a fraction ``s`` of the way from move ``k - 1``'s recorded poses to move ``k``'s."""
        p, q = self._pose(self.object, k, s)
        self.data.qpos[self.qadr : self.qadr + 3], self.data.qpos[self.qadr + 3 : self.qadr + 7] = p, q
        p, q = self._pose(self.sensor, k, s)
        self.data.mocap_pos[self.mocap], self.data.mocap_quat[self.mocap] = p, q
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_camlight(self.model, self.data)
        self._k, self._s = k, s

    def _draw_overlay(self, scn) -> None:
        ov, k = self.overlay, self._k
        _polyline(scn, ov.target_ring, 0.0025, TARGET_RGBA)
        for j, loop in ov.outlines:
            if j <= k:
                _polyline(scn, np.vstack([loop, loop[:1]]), 0.0012, OUTLINE_RGBA)
        j, s = max(k - 1, 0), self._s
        for path, radius, rgba in ((ov.object_path, 0.0012, OBJECT_RGBA), (ov.sensor_path, 0.002, SENSOR_RGBA)):
            _polyline(scn, np.vstack([path[:k], (1 - s) * path[j] + s * path[k]]), radius, rgba)

    def render(self) -> tuple[np.ndarray, np.ndarray]:
        """The oblique and the top view ``(height, width, 3)`` uint8 of the state :meth:`set_state` set."""
        out = []
        for v in self.views:
            self.model.vis.global_.orthographic, self.model.vis.global_.fovy = v.orthographic, v.fovy
            self.renderer.update_scene(self.data, camera=v.camera)
            self._draw_overlay(self.renderer.scene)
            out.append(self.renderer.render().copy())
        return out[0], out[1]

    def close(self) -> None:
        self.renderer.close()
