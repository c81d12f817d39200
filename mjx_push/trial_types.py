"""The push trial's types: its static settings, the scene's static indices, and the per-trial inputs, records,
results and state that batch over trials (``jax.Array`` leaves). :mod:`mjx_push.trial` plays them."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import jax
import jax.numpy as jnp
from flax import struct
from mujoco import mjx

from mjx_push import contact, control, perception

STATUS_NAMES = ("running", "reached", "max_moves", "lost_contact", "left_surface", "diverged")
RUNNING, REACHED, MAX_MOVES, LOST_CONTACT, LEFT_SURFACE, DIVERGED = range(6)


@dataclasses.dataclass(frozen=True)
class TrialConfig:
    """Static settings of a trial (changing them recompiles).

    Motion: each phase is a number of physics substeps of the model's timestep
    (5 ms by default), so the defaults tap at ~10 mm / 0.15 s with a cosine
    speed profile, slow enough that the pushed object stops with the tip
    (quasi-static pushing on friction-dominated foam).
    """

    max_moves: int = 250
    tap_forward_mm: float = 10.0
    tap_back_mm: float = 5.0
    move_substeps: int = 8
    tap_substeps: int = 30
    settle_substeps: int = 6
    back_substeps: int = 8
    initial_settle_substeps: int = 40
    #: A move whose true contact depth is below this counts towards "lost contact".
    lost_contact_depth_mm: float = 0.0
    #: Consecutive out-of-contact moves that end the trial as lost contact.
    lost_contact_moves: int = 5
    #: Object speeds above this (m/s) mean the simulation blew up.
    diverged_speed_m_s: float = 3.0
    #: A commanded move longer than this (mm) means the controller blew up (moves are ~5-10 mm).
    diverged_step_mm: float = 100.0
    #: Tilt of the object's up axis (deg) beyond which it has toppled off its base.
    max_tilt_deg: float = 60.0
    #: The object counts as having left the surface this far (mm) above it or past its edge.
    left_surface_margin_mm: float = 30.0
    #: The paper's assumption that the tip moves parallel to the surface (:mod:`mjx_push.surface_follow`):
    #: every commanded pose keeps the start's height above the surface. False: tactile servoing alone sets
    #: the height (the tip then sinks towards the convex foam over a push).
    follow_surface: bool = True


#: The timestep (s) :class:`TrialConfig`'s substep counts are written for.
BASE_TIMESTEP_S = 0.005


def for_timestep(cfg: TrialConfig, timestep_s: float) -> TrialConfig:
    """``cfg`` with each motion phase's substeps rescaled so that it lasts as long at ``timestep_s`` as at
    :data:`BASE_TIMESTEP_S` (a 10 ms step: half the physics steps a move, the same motion)."""
    f = lambda n: max(1, int(round(n * BASE_TIMESTEP_S / timestep_s)))  # noqa: E731
    return dataclasses.replace(
        cfg,
        move_substeps=f(cfg.move_substeps),
        tap_substeps=f(cfg.tap_substeps),
        settle_substeps=f(cfg.settle_substeps),
        back_substeps=f(cfg.back_substeps),
        initial_settle_substeps=f(cfg.initial_settle_substeps),
    )


@dataclasses.dataclass(frozen=True)
class SceneStatic:
    """Indices and bounds of a built scene that the trial needs (static, hashable)."""

    mocap_id: int
    object_body_id: int
    object_qpos_adr: int
    object_qvel_adr: int
    tip_object_pair_ids: tuple[int, ...]
    object_surface_pair_ids: tuple[int, ...]
    tip_radius_mm: float
    #: Base-frame xy bounds of the surface (mm): (x_min, x_max, y_min, y_max).
    surface_bounds_mm: tuple[float, float, float, float]
    #: Base-frame height of the planar level of the surface (mm).
    surface_level_mm: float
    #: Height range (mm) the surface spans above its planar level.
    surface_relief_mm: float
    #: The heightfield's ``(nrow, ncol)``: rows along base y, columns along base x over ``surface_bounds_mm``.
    hfield_shape: tuple[int, int]


#: The object body's rows an :class:`ObjectVariant` sets (one value each, from the object's own scene).
OBJECT_BODY_FIELDS = ("body_mass", "body_inertia", "body_ipos", "body_iquat", "body_invweight0")


@struct.dataclass
class ObjectVariant:
    """Which object of a union scene (``mjx_push.scenes.union``) a trial pushes, as model rows.

    A union scene's free body carries part slots; a variant puts this trial's
    parts and support feet where its own scene has them (its prisms' hulls in
    the mesh slots, its cylinders' sizes in the cylinder slots), parks the
    slots it leaves empty far away, and gives the body this object's mass
    properties. Being arrays, variants batch: trials of different objects share
    one compiled program.
    """

    geom_pos: jax.Array  # (ngeom, 3) m, body frame
    geom_quat: jax.Array  # (ngeom, 4)
    geom_size: jax.Array  # (ngeom, 3) m: the cylinder slots' radius and half-height
    mesh_face: jax.Array  # (mesh slots, faces, points, 3) m: each mesh slot's convex hull, padded (mesh frame)
    mesh_face_normal: jax.Array  # (mesh slots, faces, 3)
    body_mass: jax.Array  # () kg
    body_inertia: jax.Array  # (3,) kg m^2, principal
    body_ipos: jax.Array  # (3,) m
    body_iquat: jax.Array  # (4,)
    body_invweight0: jax.Array  # (2,) MuJoCo's constraint-regulariser weights of the body
    prisms: contact.PrismSet  # the object's contact geometry, padded to the union's shape


@struct.dataclass
class TrialParams:
    """Per-trial inputs; every leaf is a ``jax.Array`` (batched by vmap, differentiable).

    ``variant`` is None for a one-object scene and the trial's :class:`ObjectVariant` in a union scene.
    """

    gains: control.Gains
    T_start: jax.Array  # (4, 4) ^B T_S at the start (mm)
    T_target: jax.Array  # (4, 4) ^B T_T (mm)
    object_qpos: jax.Array  # (7,) object free-joint pose: position (m) and quaternion (w, x, y, z)
    tip_friction: jax.Array  # () TacTip skin-object sliding friction
    surface_friction: jax.Array  # () object-surface sliding friction
    mass_scale: jax.Array  # () multiplies the object's mass and inertia
    com_offset_mm: jax.Array  # (3,) shift of the object's centre of mass (object frame)
    noise: perception.OracleNoise
    key: jax.Array  # PRNG key for perception noise
    hfield_data: jax.Array  # (nrow * ncol,) surface elevation, as mjx.Model.hfield_data
    variant: ObjectVariant | None = None


@struct.dataclass
class MoveRecord:
    """What one move leaves in the trajectory (work frame, mm / deg)."""

    sensor_pos_w: jax.Array  # (3,) robot-reported sensor pose after the move
    sensor_axis_w: jax.Array  # (3,) sensor central axis
    object_pos_w: jax.Array  # (3,)
    object_heading_deg: jax.Array  # () angle of the object's x axis in the work (y, z) plane, from y towards z
    contact_true: jax.Array  # (3,) depth [mm], alpha, beta [deg]
    contact_perceived: jax.Array  # (3,)
    distance_mm: jax.Array
    y_targ_mm: jax.Array
    active: jax.Array  # bool: the trial was still running during this move
    sensor_quat_w: jax.Array  # (4,) sensor orientation (w, x, y, z), work frame: with sensor_pos_w, its full pose
    object_quat_w: jax.Array  # (4,) object orientation (w, x, y, z), work frame: with object_pos_w, its full pose

    @classmethod
    def zeros(cls, lead: tuple[int, ...], dtype) -> MoveRecord:
        """Records of shape ``lead`` (e.g. trials x moves), zero and inactive."""
        z = lambda *s: jnp.zeros(lead + s, dtype)  # noqa: E731
        return cls(z(3), z(3), z(3), z(), z(3), z(3), z(), z(), jnp.zeros(lead, bool), z(4), z(4))


@struct.dataclass
class TrialResult:
    status: jax.Array  # int32, index into STATUS_NAMES
    moves: jax.Array  # int32, moves executed
    y_targ_mm: jax.Array
    distance_mm: jax.Array
    T_sensor_w: jax.Array  # (4, 4) final sensor pose, work frame (mm)
    T_object_w: jax.Array  # (4, 4) final object pose, work frame (mm)

    @classmethod
    def zeros(cls, lead: tuple[int, ...], dtype) -> TrialResult:
        """Results of shape ``lead``, zero (status ``running``)."""
        i = jnp.zeros(lead, jnp.int32)
        return cls(
            i,
            i,
            jnp.zeros(lead, dtype),
            jnp.zeros(lead, dtype),
            jnp.zeros(lead + (4, 4), dtype),
            jnp.zeros(lead + (4, 4), dtype),
        )


@struct.dataclass
class TrialState:
    """A running trial between moves: physics, controller memories, robot pose and status."""

    data: mjx.Data
    ctrl: control.ControllerState
    T_robot: jax.Array
    T_cmd: jax.Array
    status: jax.Array
    moves: jax.Array
    lost: jax.Array
    y_targ: jax.Array
    distance: jax.Array


#: A perception function: (true contact (6,), T_BS_fwd, T_BO, key) -> perceived (6,).
PerceiveFn = Callable[..., jax.Array]
