"""One closed-loop push trial in MJX: the paper's controller pushing an object to a target.

Written for a single trial and ``jax.vmap``-ed over trials at the edge
(:func:`run_batch`). A trial is a ``lax.scan`` of static length over push
moves; each move is the paper's robot abstraction, played on the mocap-driven
TacTip quasi-statically:

1. move from the robot's current pose to the commanded pose (smooth profile);
2. tap 10 mm forward along the sensor axis, pushing the object, and hold
   still for a few steps so the object comes to rest;
3. **observe**: the tactile image / contact pose is taken here, at the deepest
   point of the tap, the only point of the move where the tip is sure to be in
   contact with a pushed object;
4. back off 5 mm; the robot then reports its pose, which is the
   proprioceptive ^B P_S given to the controller together with the
   observation (the paper's robot abstraction hands control back when the tap
   has finished). Each move therefore advances the sensor ~5 mm, as the
   paper's 10 mm / 5 mm tap implies.

Every trial ends with a status (``STATUS_NAMES``); once ended, its state is
frozen, so a reached trial's ``y_targ`` is measured at its final pose. Nothing
here branches in Python on traced values, and ``jax.jvp`` w.r.t. the gains
runs through the whole trial (MJX's Newton solver is a ``while_loop``, which
forward mode supports).
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import jax
import jax.numpy as jnp
from flax import struct
from mujoco import mjx

from mjx_push import contact, control, frames, geometry, mjx_adapter, perception, schedule, surface_follow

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
    #: the height (the tip sank ~16 mm towards the convex foam over a push; results before 2026-12-15).
    follow_surface: bool = True


#: The timestep (s) :class:`TrialConfig`'s substep counts are written for.
BASE_TIMESTEP_S = 0.005


def for_timestep(cfg: TrialConfig, timestep_s: float) -> TrialConfig:
    """``cfg`` with each motion phase's substeps rescaled so that it lasts as long at ``timestep_s`` as at
    :data:`BASE_TIMESTEP_S` (a 10 ms step: half the physics steps a move, the same motion)."""
    f = lambda n: max(1, int(round(n * BASE_TIMESTEP_S / timestep_s)))  # noqa: E731
    return dataclasses.replace(cfg, move_substeps=f(cfg.move_substeps), tap_substeps=f(cfg.tap_substeps),
                               settle_substeps=f(cfg.settle_substeps), back_substeps=f(cfg.back_substeps),
                               initial_settle_substeps=f(cfg.initial_settle_substeps))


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
    def zeros(cls, lead: tuple[int, ...], dtype) -> "MoveRecord":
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
    def zeros(cls, lead: tuple[int, ...], dtype) -> "TrialResult":
        """Results of shape ``lead``, zero (status ``running``)."""
        i = jnp.zeros(lead, jnp.int32)
        return cls(i, i, jnp.zeros(lead, dtype), jnp.zeros(lead, dtype), jnp.zeros(lead + (4, 4), dtype),
                   jnp.zeros(lead + (4, 4), dtype))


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


def _translate_z(T, dz):
    """``T`` moved by ``dz`` mm along its own z axis (the sensor's central axis)."""
    return T.at[:3, 3].add(dz * T[:3, 2])


def _profile(n, dtype):
    """Cosine ease-in/out fractions of a phase of ``n`` substeps (last = 1)."""
    t = jnp.arange(1, n + 1, dtype=dtype) / n
    return 0.5 - 0.5 * jnp.cos(jnp.pi * t)


def _waypoints(T0, T1, n):
    """Mocap positions (m) and quaternions along a smooth straight move from T0 to T1 (mm)."""
    s = _profile(n, T0.dtype)[:, None]
    p0, q0 = geometry.matrix_mm_to_mujoco(T0)
    p1, q1 = geometry.matrix_mm_to_mujoco(T1)
    q1 = jnp.where(jnp.dot(q0, q1) < 0, -q1, q1)
    pos = (1 - s) * p0 + s * p1
    q = (1 - s) * q0 + s * q1
    return pos, q / jnp.linalg.norm(q, axis=-1, keepdims=True)


def _simulate(model, data, mocap_id, pos, quat):
    """Step physics once per waypoint, the TacTip's mocap body following the waypoints."""
    return _simulate_keeping(model, data, mocap_id, pos, quat, 0, 0, 0)[0]


def _simulate_keeping(model, data, mocap_id, pos, quat, keep_step, adr, size):
    """:func:`_simulate`, also returning ``qpos[adr:adr + size]`` after waypoint ``keep_step`` (static): one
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


def with_variant(model: mjx.Model, b: int, v: ObjectVariant | None) -> mjx.Model:
    """The union model holding object variant ``v`` on body ``b`` (unchanged when ``v`` is None)."""
    if v is None:
        return model
    dt = model.body_mass.dtype
    rows = {f: getattr(model, f).at[b].set(getattr(v, f).astype(dt)) for f in OBJECT_BODY_FIELDS}
    # mesh k of a union model is mesh slot k (mjx_push.scenes.union); MJX's sphere-mesh collider reads its hull
    n = v.mesh_face.shape[-4]
    model = mjx_adapter.with_mesh_hulls(model, [v.mesh_face[k].astype(dt) for k in range(n)],
                                        [v.mesh_face_normal[k].astype(dt) for k in range(n)])
    return model.replace(geom_pos=v.geom_pos.astype(dt), geom_quat=v.geom_quat.astype(dt),
                         geom_size=v.geom_size.astype(dt), **rows)


def trial_prisms(prisms: contact.PrismSet, p: TrialParams) -> contact.PrismSet:
    """The contact geometry of ``p``'s object: its variant's in a union scene, else the scene's ``prisms``."""
    return prisms if p.variant is None else p.variant.prisms


def trial_model(model: mjx.Model, scene: SceneStatic, p: TrialParams) -> mjx.Model:
    """The shared model with this trial's object (union scenes) and randomised physics (friction, mass, CoM,
    surface) applied."""
    b = scene.object_body_id
    model = with_variant(model, b, p.variant)
    tip = jnp.asarray(scene.tip_object_pair_ids, jnp.int32)
    surf = jnp.asarray(scene.object_surface_pair_ids, jnp.int32)
    friction = model.pair_friction
    friction = friction.at[tip, :2].set(p.tip_friction.astype(friction.dtype))
    friction = friction.at[surf, :2].set(p.surface_friction.astype(friction.dtype))
    return model.replace(
        body_mass=model.body_mass.at[b].multiply(p.mass_scale),
        body_inertia=model.body_inertia.at[b].multiply(p.mass_scale),
        body_ipos=model.body_ipos.at[b].add(p.com_offset_mm / geometry.MM_PER_M),
        pair_friction=friction,
        hfield_data=p.hfield_data.astype(model.hfield_data.dtype),
    )


def object_matrix(data: mjx.Data, scene: SceneStatic):
    """^B T_O (mm) of the object from the free joint's qpos."""
    a = scene.object_qpos_adr
    return geometry.mujoco_to_matrix_mm(data.qpos[a : a + 3], data.qpos[a + 3 : a + 7])


def oracle_perception(contact_true, T_BS, T_BO, key, noise):
    """The default perception: true contact pose plus the paper's CNN error."""
    del T_BS, T_BO
    return perception.oracle(contact_true, noise, key)


def initial_data(model: mjx.Model, scene: SceneStatic, p: TrialParams, cfg: TrialConfig) -> mjx.Data:
    """Object placed, tip at the start pose, physics settled."""
    data = mjx.make_data(model)
    a = scene.object_qpos_adr
    data = data.replace(qpos=data.qpos.at[a : a + 7].set(p.object_qpos.astype(data.qpos.dtype)))
    pos, quat = _waypoints(p.T_start, p.T_start, cfg.initial_settle_substeps)
    return _simulate(model, data, scene.mocap_id, pos, quat)


def default_perceive(p: TrialParams) -> PerceiveFn:
    """The oracle with this trial's noise: what a trial perceives unless told otherwise."""
    return lambda c, T_BS, T_BO, key: oracle_perception(c, T_BS, T_BO, key, p.noise)  # noqa: E731


def start_state(data: mjx.Data, p: TrialParams) -> TrialState:
    """A trial's state before its first move, around ``data`` (the pool fills in the settled physics later)."""
    dtype = p.T_start.dtype
    return TrialState(
        data=data,
        ctrl=control.init_state(dtype),
        T_robot=p.T_start,
        T_cmd=p.T_start,
        status=jnp.array(RUNNING, jnp.int32),
        moves=jnp.array(0, jnp.int32),
        lost=jnp.array(0, jnp.int32),
        y_targ=jnp.array(jnp.inf, dtype),
        distance=jnp.array(jnp.inf, dtype),
    )


def init_carry(model: mjx.Model, scene: SceneStatic, p: TrialParams, cfg: TrialConfig) -> TrialState:
    """The state before the first move, physics settled; ``model`` is the trial's (:func:`trial_model`)."""
    return start_state(initial_data(model, scene, p, cfg), p)


def move(
    model: mjx.Model,
    scene: SceneStatic,
    prisms: contact.PrismSet,
    p: TrialParams,
    cfg: TrialConfig,
    perceive: PerceiveFn,
    c: TrialState,
) -> tuple[TrialState, MoveRecord]:
    """One push move of a trial (``model`` is the trial's): tap, observe, back off, control, test for the end.

    A trial that has ended passes through frozen (its record marked inactive).
    The perception key of a move is ``fold_in(p.key, moves so far)``, so a trial
    sees the same noise however it is scheduled (:mod:`mjx_push.engine.pool`).
    """
    T_BW = frames.work_frame_matrix().astype(p.T_start.dtype)
    T_WB = geometry.inverse(T_BW)
    dtype = p.T_start.dtype
    n_in = cfg.move_substeps + cfg.tap_substeps + cfg.settle_substeps
    x_w = T_BW[:3, 0]  # work x (surface normal, up) in base coordinates
    bx0, bx1, by0, by1 = scene.surface_bounds_mm
    margin = cfg.left_surface_margin_mm
    cos_tilt = jnp.cos(jnp.deg2rad(cfg.max_tilt_deg))

    T_fwd = _translate_z(c.T_cmd, jnp.asarray(cfg.tap_forward_mm, dtype))
    T_back = _translate_z(T_fwd, jnp.asarray(-cfg.tap_back_mm, dtype))
    pa, qa = _waypoints(c.T_robot, c.T_cmd, cfg.move_substeps)
    pt, qt = _waypoints(c.T_cmd, T_fwd, cfg.tap_substeps)
    ps, qs = _waypoints(T_fwd, T_fwd, cfg.settle_substeps)
    pb, qb = _waypoints(T_fwd, T_back, cfg.back_substeps)
    pos = jnp.concatenate([pa, pt, ps, pb])
    quat = jnp.concatenate([qa, qt, qs, qb])
    data, q_obs = _simulate_keeping(model, c.data, scene.mocap_id, pos, quat, n_in - 1, scene.object_qpos_adr, 7)

    # Observation at the deepest point of the tap (the object's pose after the settle, before the back-off).
    T_BO_obs = geometry.mujoco_to_matrix_mm(q_obs[:3], q_obs[3:])
    c_true, _ = contact.contact_pose(T_fwd, T_BO_obs, prisms, scene.tip_radius_mm)
    c_seen = perceive(c_true, T_fwd, T_BO_obs, jax.random.fold_in(p.key, c.moves))
    T_BO = object_matrix(data, scene)

    distance, y_targ = control.target_offset(T_back, p.T_target)
    ctrl, out = schedule.step_fn_for(p.gains)(p.gains, c.ctrl, T_back, c_seen, p.T_target)
    if cfg.follow_surface:
        T_hold = surface_follow.holder(jnp, p.hfield_data, scene, p.T_start)(out.matrix)
        out = out.replace(matrix=T_hold, pose=geometry.matrix_to_pose(T_hold))

    # Termination tests, in order of precedence.
    a = scene.object_qvel_adr
    speed = jnp.linalg.norm(data.qvel[a : a + 3])
    finite = jnp.all(jnp.isfinite(data.qpos)) & jnp.all(jnp.isfinite(out.matrix)) & jnp.all(jnp.isfinite(c_seen))
    step_mm = jnp.linalg.norm(out.matrix[:3, 3] - T_back[:3, 3])
    diverged = (~finite) | (speed > cfg.diverged_speed_m_s) | (step_mm > cfg.diverged_step_mm)
    o = T_BO[:3, 3]
    outside = (o[0] < bx0 - margin) | (o[0] > bx1 + margin) | (o[1] < by0 - margin) | (o[1] > by1 + margin)
    too_high = o[2] > scene.surface_level_mm + scene.surface_relief_mm + margin
    fell = o[2] < scene.surface_level_mm - margin
    toppled = T_BO[:3, 2] @ x_w < cos_tilt
    left = outside | too_high | fell | toppled
    lost = jnp.where(c_true[2] < cfg.lost_contact_depth_mm, c.lost + 1, 0)
    reached = distance < p.gains.stop_radius
    moves = c.moves + 1
    status = jnp.select(
        [diverged, reached, left, lost >= cfg.lost_contact_moves, moves >= cfg.max_moves],
        [DIVERGED, REACHED, LEFT_SURFACE, LOST_CONTACT, MAX_MOVES],
        RUNNING,
    ).astype(jnp.int32)

    new = TrialState(data, ctrl, T_back, out.matrix, status, moves, lost, y_targ, distance)
    done = c.status != RUNNING
    new = jax.tree.map(lambda old, nw: jnp.where(done, old, nw), c, new)

    T_Ow = geometry.compose(T_WB, T_BO)
    heading = jnp.rad2deg(geometry.safe_atan2(T_Ow[2, 0], T_Ow[1, 0]))
    T_Sw = geometry.compose(T_WB, T_back)
    rec = MoveRecord(
        sensor_pos_w=T_Sw[:3, 3],
        sensor_axis_w=T_Sw[:3, 2],
        object_pos_w=T_Ow[:3, 3],
        object_heading_deg=heading,
        contact_true=c_true[2:5],
        contact_perceived=c_seen[2:5],
        distance_mm=distance,
        y_targ_mm=y_targ,
        active=~done,
        sensor_quat_w=geometry.matrix_to_quat(T_Sw[:3, :3]),
        object_quat_w=geometry.matrix_to_quat(T_Ow[:3, :3]),
    )
    return new, rec


def trial_result(c: TrialState, scene: SceneStatic) -> TrialResult:
    """What a trial reports from its state (final once ``c.status`` is not running)."""
    T_WB = geometry.inverse(frames.work_frame_matrix().astype(c.T_robot.dtype))
    return TrialResult(
        status=c.status,
        moves=c.moves,
        y_targ_mm=c.y_targ,
        distance_mm=c.distance,
        T_sensor_w=geometry.compose(T_WB, c.T_robot),
        T_object_w=geometry.compose(T_WB, object_matrix(c.data, scene)),
    )


def params_as(p: TrialParams, dtype) -> TrialParams:
    """``p`` with its floating leaves in ``dtype`` (the model's): a float64 model (``jax_enable_x64``) with
    params drawn in float32 then runs in float64 throughout, and the scan's carry keeps one dtype."""
    cast = lambda x: x.astype(dtype) if jnp.issubdtype(x.dtype, jnp.floating) else x  # noqa: E731
    return jax.tree.map(cast, p)


def run_trial(
    model: mjx.Model,
    scene: SceneStatic,
    prisms: contact.PrismSet,
    p: TrialParams,
    cfg: TrialConfig,
    perceive: PerceiveFn | None = None,
    remat: bool = False,
):
    """Run one push sequence; returns ``(TrialResult, MoveRecord)`` with records stacked over moves.

    The controller is ``p.gains``' (``control.step`` for a gain set, ``schedule.scheduled_step`` for a
    ``ScheduledGains``). ``remat``: recompute each move in reverse mode instead of storing its internals
    (``jax.checkpoint``), so a backward pass holds one move's intermediates at a time.
    """
    p = params_as(p, model.opt.timestep.dtype)
    perceive = default_perceive(p) if perceive is None else perceive
    model = trial_model(model, scene, p)
    prisms = trial_prisms(prisms, p)
    carry0 = init_carry(model, scene, p, cfg)

    def one_move(c: TrialState, _):
        return move(model, scene, prisms, p, cfg, perceive, c)

    final, records = jax.lax.scan(jax.checkpoint(one_move) if remat else one_move, carry0, None,
                                  length=cfg.max_moves)
    return trial_result(final, scene), records


def make_batch_fn(scene: SceneStatic, cfg: TrialConfig, perceive_factory=None):
    """A jitted ``(model, prisms, batched params, extra) -> (results, records)`` over a leading trial axis.

    ``perceive_factory(extra, params, prisms) -> PerceiveFn`` lets other
    perception (the CNN) take pytree inputs ``extra`` (its weights) that are
    passed, not baked in.
    """

    def one(model, prisms, p, extra):
        prisms = trial_prisms(prisms, p)
        perceive = None if perceive_factory is None else perceive_factory(extra, p, prisms)
        return run_trial(model, scene, prisms, p, cfg, perceive)

    batched = jax.vmap(one, in_axes=(None, None, 0, None))
    return jax.jit(batched)
