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

import jax
import jax.numpy as jnp
from mujoco import mjx

from mjx_push import contact, control, frames, geometry, mjx_adapter, perception, schedule, surface_follow, tap
from mjx_push.trial_types import (  # the trial's types, part of this module's API (__all__)
    BASE_TIMESTEP_S,
    DIVERGED,
    LEFT_SURFACE,
    LOST_CONTACT,
    MAX_MOVES,
    OBJECT_BODY_FIELDS,
    REACHED,
    RUNNING,
    STATUS_NAMES,
    MoveRecord,
    ObjectVariant,
    PerceiveFn,
    SceneStatic,
    TrialConfig,
    TrialParams,
    TrialResult,
    TrialState,
    for_timestep,
)


def with_variant(model: mjx.Model, b: int, v: ObjectVariant | None) -> mjx.Model:
    """The union model holding object variant ``v`` on body ``b`` (unchanged when ``v`` is None)."""
    if v is None:
        return model
    dt = model.body_mass.dtype
    rows = {f: getattr(model, f).at[b].set(getattr(v, f).astype(dt)) for f in OBJECT_BODY_FIELDS}
    # mesh k of a union model is mesh slot k (mjx_push.scenes.union); MJX's sphere-mesh collider reads its hull
    n = v.mesh_face.shape[-4]
    model = mjx_adapter.with_mesh_hulls(
        model, [v.mesh_face[k].astype(dt) for k in range(n)], [v.mesh_face_normal[k].astype(dt) for k in range(n)]
    )
    return model.replace(
        geom_pos=v.geom_pos.astype(dt), geom_quat=v.geom_quat.astype(dt), geom_size=v.geom_size.astype(dt), **rows
    )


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
    pos, quat = tap.waypoints(p.T_start, p.T_start, cfg.initial_settle_substeps)
    return tap.simulate(model, data, scene.mocap_id, pos, quat)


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


def _tap(model, scene: SceneStatic, cfg: TrialConfig, c: TrialState, dtype):
    """The move to the commanded pose, the tap, the settle and the back-off: ``(data, T_fwd, T_back, q_obs)``, the
    object's qpos ``q_obs`` taken at the deepest point of the tap (after the settle, before the back-off)."""
    n_in = cfg.move_substeps + cfg.tap_substeps + cfg.settle_substeps
    T_fwd = tap.translate_z(c.T_cmd, jnp.asarray(cfg.tap_forward_mm, dtype))
    T_back = tap.translate_z(T_fwd, jnp.asarray(-cfg.tap_back_mm, dtype))
    pa, qa = tap.waypoints(c.T_robot, c.T_cmd, cfg.move_substeps)
    pt, qt = tap.waypoints(c.T_cmd, T_fwd, cfg.tap_substeps)
    ps, qs = tap.waypoints(T_fwd, T_fwd, cfg.settle_substeps)
    pb, qb = tap.waypoints(T_fwd, T_back, cfg.back_substeps)
    pos = jnp.concatenate([pa, pt, ps, pb])
    quat = jnp.concatenate([qa, qt, qs, qb])
    data, q_obs = tap.simulate_keeping(model, c.data, scene.mocap_id, pos, quat, n_in - 1, scene.object_qpos_adr, 7)
    return data, T_fwd, T_back, q_obs


def _status(
    scene: SceneStatic,
    cfg: TrialConfig,
    p: TrialParams,
    c: TrialState,
    data,
    out,
    c_true,
    c_seen,
    T_BO,
    T_back,
    distance,
):
    """The termination tests, in order of precedence: ``(status, lost-contact count, moves)``."""
    T_BW = frames.work_frame_matrix().astype(p.T_start.dtype)
    x_w = T_BW[:3, 0]  # work x (surface normal, up) in base coordinates
    bx0, bx1, by0, by1 = scene.surface_bounds_mm
    margin = cfg.left_surface_margin_mm
    cos_tilt = jnp.cos(jnp.deg2rad(cfg.max_tilt_deg))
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
    return status, lost, moves


def _record(T_BO, T_back, c_true, c_seen, distance, y_targ, done) -> MoveRecord:
    """What the move leaves in the trajectory, in the work frame."""
    T_WB = geometry.inverse(frames.work_frame_matrix().astype(T_back.dtype))
    T_Ow = geometry.compose(T_WB, T_BO)
    heading = jnp.rad2deg(geometry.safe_atan2(T_Ow[2, 0], T_Ow[1, 0]))
    T_Sw = geometry.compose(T_WB, T_back)
    return MoveRecord(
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
    data, T_fwd, T_back, q_obs = _tap(model, scene, cfg, c, p.T_start.dtype)
    T_BO_obs = geometry.mujoco_to_matrix_mm(q_obs[:3], q_obs[3:])
    c_true, _ = contact.contact_pose(T_fwd, T_BO_obs, prisms, scene.tip_radius_mm)
    c_seen = perceive(c_true, T_fwd, T_BO_obs, jax.random.fold_in(p.key, c.moves))
    T_BO = object_matrix(data, scene)

    distance, y_targ = control.target_offset(T_back, p.T_target)
    ctrl, out = schedule.step_fn_for(p.gains)(p.gains, c.ctrl, T_back, c_seen, p.T_target)
    if cfg.follow_surface:
        T_hold = surface_follow.holder(jnp, p.hfield_data, scene, p.T_start)(out.matrix)
        out = out.replace(matrix=T_hold, pose=geometry.matrix_to_pose(T_hold))

    status, lost, moves = _status(scene, cfg, p, c, data, out, c_true, c_seen, T_BO, T_back, distance)
    new = TrialState(data, ctrl, T_back, out.matrix, status, moves, lost, y_targ, distance)
    done = c.status != RUNNING
    new = jax.tree.map(lambda old, nw: jnp.where(done, old, nw), c, new)
    return new, _record(T_BO, T_back, c_true, c_seen, distance, y_targ, done)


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

    final, records = jax.lax.scan(jax.checkpoint(one_move) if remat else one_move, carry0, None, length=cfg.max_moves)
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


__all__ = [
    "BASE_TIMESTEP_S",
    "DIVERGED",
    "LEFT_SURFACE",
    "LOST_CONTACT",
    "MAX_MOVES",
    "MoveRecord",
    "OBJECT_BODY_FIELDS",
    "ObjectVariant",
    "PerceiveFn",
    "REACHED",
    "RUNNING",
    "STATUS_NAMES",
    "SceneStatic",
    "TrialConfig",
    "TrialParams",
    "TrialResult",
    "TrialState",
    "default_perceive",
    "for_timestep",
    "init_carry",
    "initial_data",
    "make_batch_fn",
    "move",
    "object_matrix",
    "oracle_perception",
    "params_as",
    "run_trial",
    "start_state",
    "trial_model",
    "trial_prisms",
    "trial_result",
    "with_variant",
]
