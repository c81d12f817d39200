"""The simulated twin behind the hardware interface: a ``Robot`` and a TacTip camera backed by C MuJoCo.

``SimRobot`` plays the robot abstraction on :class:`mjx_push.twin.PushTwin`
(the push scene in C MuJoCo) with the MJX trial's motion profiles, so code
written against :class:`hardware.robot.Robot` (the safety layer, the deploy
loop) runs unchanged on it. ``SimTacTip`` renders the tactile frame the real
camera would deliver from the twin's actual contact geometry.
"""

from __future__ import annotations

import functools
import time

import jax
import jax.numpy as jnp
import numpy as np

from mjx_push import contact, engine, frames, geometry, trial, twin
from mjx_push import placement as placement_mod
from mjx_push.hardware.robot import Robot, RobotDisconnected
from mjx_push.scenes import object_files
from mjx_push.scenes import objects as scene_objects
from mjx_push.tactile import render


class SimRobot(Robot):
    """A :class:`Robot` whose arm and TacTip are the C MuJoCo push scene ``tw`` (already ``reset``)."""

    def __init__(self, tw: twin.PushTwin):
        self.tw = tw
        self.closed = False
        self.stops = 0

    def _check_open(self):
        if self.closed:
            raise RobotDisconnected("simulated robot: closed")

    def move_to(self, T_base_sensor_mm, *, speed_mm_s=None, accel_mm_s2=None) -> None:
        """Smooth straight move (the trial's ``move_substeps`` profile); speed/accel are the profile's."""
        self._check_open()
        self.tw.move_to(np.asarray(T_base_sensor_mm, np.float64))

    def tap(self, forward_mm: float = 10.0, back_mm: float = 5.0, on_contact=None) -> np.ndarray:
        """The trial's tap: forward with the tap profile, settle, ``on_contact``, back off."""
        self._check_open()
        T_fwd = self.tw.tap(forward_mm, back_mm)
        if on_contact is not None:
            on_contact(T_fwd)
        self.tw.finish_tap()
        return T_fwd

    def sensor_pose(self) -> np.ndarray:
        self._check_open()
        return self.tw.T.copy()

    def stop(self) -> None:
        """Moves are blocking and finished when they return, so there is nothing in flight to stop."""
        self.stops += 1

    def close(self) -> None:
        self.closed = True


@functools.lru_cache(maxsize=8)
def _render_fn(cfg):
    """Jitted ``render(cfg, T_OS, prisms, 0 shear, key)``, one per render config (prisms are an argument)."""
    return jax.jit(lambda T_OS, prisms, key: render.render(cfg, T_OS, prisms, jnp.zeros(2, jnp.float32), key))


@functools.lru_cache(maxsize=1)
def _contact_fn():
    return jax.jit(lambda T_BS, T_BO, prisms: contact.contact_pose(T_BS, T_BO, prisms)[0])


class TacTipRenderer:
    """Simulated TacTip frames and the true contact pose from a sensor and an object pose (base frame, mm).

    The frame (uint8, 480 x 640 gray) is what the camera inside the sensor
    would see; ``true_contact`` is the contact pose ^F p_S the CNN is trained
    to estimate (``(6,)``: x, y, z mm, alpha, beta, gamma deg; only z, alpha,
    beta mean anything). Used by :class:`SimTacTip` and by the ur-sim twin's
    frame server. The jitted functions are shared by every renderer of the
    same config, so a new renderer does not recompile.
    """

    def __init__(self, prisms, render_cfg=None, seed: int = 0):
        self.prisms = prisms
        self.cfg = render_cfg or render.RenderConfig()
        self._render = _render_fn(self.cfg)
        self._contact = _contact_fn()
        self._key = jax.random.PRNGKey(seed)

    def frame(self, T_base_sensor, T_base_object, index: int) -> np.ndarray:
        """The frame for sensor ``^B T_S`` and object ``^B T_O`` (4x4, mm); ``index`` picks the nuisance draw."""
        T_OS = geometry.compose(
            geometry.inverse(jnp.asarray(T_base_object, jnp.float32)), jnp.asarray(T_base_sensor, jnp.float32)
        )
        return np.asarray(self._render(T_OS, self.prisms, jax.random.fold_in(self._key, index)))

    def true_contact(self, T_base_sensor, T_base_object) -> np.ndarray:
        """The real contact pose ``(6,)`` (mm, deg) of the tip on the object."""
        return np.asarray(
            self._contact(
                jnp.asarray(T_base_sensor, jnp.float32), jnp.asarray(T_base_object, jnp.float32), self.prisms
            ),
            np.float64,
        )


class SimTacTip:
    """Tactile frames (uint8, 480 x 640) rendered from the twin's sensor and object poses.

    :meth:`latest` gives it the frame-source interface of
    :class:`hardware.camera.TacTipCamera` (``latest(timeout_s, newer_than) ->
    (frame, t)``), so the deploy loop reads it like the real camera; after
    each frame, ``last_info`` holds the simulation's ground truth (object
    pose, true contact pose) for logs and the oracle perception.
    """

    def __init__(self, tw: twin.PushTwin, prisms, render_cfg=None, seed: int = 0):
        self.tw = tw
        self.prisms = prisms
        self.renderer = TacTipRenderer(prisms, render_cfg, seed)
        self.cfg = self.renderer.cfg
        self.frames = 0
        self.last_info: dict | None = None

    def frame(self) -> np.ndarray:
        """The frame the TacTip's camera sees now."""
        self.frames += 1
        return self.renderer.frame(self.tw.T, self.tw.object_matrix(), self.frames)

    def latest(self, timeout_s: float = 1.0, newer_than: float | None = None) -> tuple[np.ndarray, float]:
        """A frame rendered now and its ``time.monotonic()`` stamp, taken when the render ends.

        The simulated rig stands still while it renders, so the frame shows the world as it is at the stamp;
        the render's own time (over 0.5 s on a loaded 2-core CPU) is simulation overhead, not frame age.
        """
        T_BS, T_BO = self.tw.T.copy(), self.tw.object_matrix()
        img = self.frame()
        self.last_info = {
            "T_base_sensor": T_BS.tolist(),
            "T_base_object": T_BO.tolist(),
            "contact": self.renderer.true_contact(T_BS, T_BO).tolist(),
        }
        return img, time.monotonic()

    def warm_up(self) -> None:
        """Compile the renderer and the contact pose (seconds) so the first frame comes in time."""
        T_BS, T_BO = self.tw.T, self.tw.object_matrix()
        self.renderer.frame(T_BS, T_BO, 0)
        self.renderer.true_contact(T_BS, T_BO)

    def close(self) -> None:
        """Nothing to release (the frame-source interface)."""


def lifted(T_base_sensor, lift_mm: float, work_frame=None) -> np.ndarray:
    """``T_base_sensor`` moved ``lift_mm`` up the work frame's x axis (the surface normal), orientation kept."""
    W = np.asarray(frames.work_frame_matrix() if work_frame is None else work_frame, np.float64)
    T = np.asarray(T_base_sensor, np.float64).copy()
    T[:3, 3] += float(lift_mm) * W[:3, 0]
    return T


def push_object(obj) -> scene_objects.ObjectSpec:
    """The object a sim robot pushes: an ``ObjectSpec``, a built-in name or an object file (``.yaml``, relative
    to the working folder; ``scenes/examples/objects/t_block.yaml``), as a scenario's ``object:`` names it."""
    if isinstance(obj, scene_objects.ObjectSpec):
        return obj
    return object_files.object_from_mapping(obj)


def build_push_twin(
    object_name="blue_square",
    start_w=(0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    placement=None,
    home_lift_mm: float = 40.0,
    trial_cfg=None,
    scene=None,
):
    """The planar push scene in C MuJoCo with ``object_name`` (:func:`push_object`: a built-in name, an object
    file or an ``ObjectSpec``) placed in front of the tip at ``start_w``.

    ``start_w``: the sensor's start pose in the paper's work frame (mm, deg);
    ``placement``: a :class:`mjx_push.placement.Placement` (default: a face
    centred on the tip). The tip itself is left ``home_lift_mm`` above the
    start pose (a "home" from which the deploy loop approaches, as on the
    robot). ``scene``: a ``engine.build_scene`` result of that object to reuse
    (default: built here). Returns ``(tw, scene, T_start, T_home)`` (4x4, mm,
    base frame).
    """
    spec = push_object(object_name)
    if scene is None:
        scene = engine.build_scene(spec)
    elif scene.object.name != spec.name:
        raise ValueError(f"build_push_twin: scene is for {scene.object.name!r}, not {spec.name!r}")
    T_start = np.asarray(frames.work_pose_to_base_matrix(jnp.asarray(start_w, jnp.float32)), np.float64)
    qpos, _ = placement_mod.place_object(
        T_start, spec, "planar", placement or placement_mod.Placement("face"), scene.prisms
    )
    tw = twin.PushTwin(scene.mj_model, scene.static, trial_cfg or trial.TrialConfig())
    T_home = lifted(T_start, home_lift_mm)
    tw.reset(qpos, T_home)
    return tw, scene, T_start, T_home
