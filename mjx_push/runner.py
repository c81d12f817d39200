"""Running scenarios as jitted, vmapped MJX batches, and turning the results into NumPy.

The layers: :func:`build_scene` makes the MJCF model once per (object,
physics); :func:`scenario_params` draws every trial's randomised inputs from
the scenario seed (NumPy, set-up time); :func:`run_params` feeds them through
one compiled batch function in fixed-size chunks (the last chunk padded, so
nothing recompiles) with a progress bar.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
from typing import Any, Sequence

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx
from tqdm.auto import tqdm

from mjx_push import contact, control, frames, geometry, perception, schedule, trial
from mjx_push import placement as placement_mod
from mjx_push.scenario import Physics, Randomization, Scenario
from mjx_push.scenes import builder as scene_builder
from mjx_push.scenes import objects as scene_objects
from mjx_push.scenes import surfaces as scene_surfaces
from mjx_push.scenes import union as scene_union


@dataclasses.dataclass(frozen=True)
class Scene:
    """A compiled scene: the C model (for viewing/export), its MJX twin, static indices and prisms."""

    mj_model: mujoco.MjModel
    mjx_model: mjx.Model
    static: trial.SceneStatic
    prisms: contact.PrismSet
    object: scene_objects.ObjectSpec


def _static(index, options: scene_builder.SceneOptions) -> trial.SceneStatic:
    ext = scene_surfaces.surface_extent()
    corners_w = np.array(
        [[ext.level_w_mm, y, z] for y in ext.y_range_w_mm for z in ext.z_range_w_mm], np.float64
    )
    corners_b = frames.work_point_to_base_np(corners_w)
    return trial.SceneStatic(
        mocap_id=index.mocap_id,
        object_body_id=index.object_body_id,
        object_qpos_adr=index.object_qpos_adr,
        object_qvel_adr=index.object_qvel_adr,
        tip_object_pair_ids=tuple(index.tip_object_pair_ids),
        object_surface_pair_ids=tuple(index.object_surface_pair_ids),
        tip_radius_mm=float(options.tip_radius_mm),
        surface_bounds_mm=(
            float(corners_b[:, 0].min()), float(corners_b[:, 0].max()),
            float(corners_b[:, 1].min()), float(corners_b[:, 1].max()),
        ),
        surface_level_mm=float(corners_b[0, 2]),
        surface_relief_mm=float(ext.elevation_range_mm),
        hfield_shape=(int(ext.nrow), int(ext.ncol)),
    )


def scene_options(physics: Physics) -> scene_builder.SceneOptions:
    return scene_builder.SceneOptions(
        timestep_s=physics.timestep_s,
        iterations=physics.iterations,
        ls_iterations=physics.ls_iterations,
        tip_solref=(physics.tip_timeconst_s, 1.0),
        cone=physics.cone,
        tip_condim=physics.tip_condim,
        tip_rolling_mm=physics.tip_rolling_mm,
        support=physics.support,
        support_points=physics.support_points,
    )


def build_scene(obj: scene_objects.ObjectSpec, physics: Physics = Physics()) -> Scene:
    """Build (planar; surfaces are swapped per trial through ``hfield_data``) and put on the device."""
    options = scene_options(physics)
    mj_model, index = scene_builder.build_model(obj, "planar", options)
    return Scene(mj_model, mjx.put_model(mj_model), _static(index, options), contact.prism_set(obj.parts), obj)


@dataclasses.dataclass(frozen=True)
class UnionScene(Scene):
    """A union scene (:mod:`mjx_push.scenes.union`): one compiled program for the trials of every object in
    ``variants`` (``object`` is the first; ``prisms`` its contact geometry, padded to the union's shape)."""

    variants: dict = dataclasses.field(default_factory=dict)  # object name -> trial.ObjectVariant


def build_union_scene(objs: Sequence, physics: Physics = Physics()) -> UnionScene:
    """The union scene of ``objs`` (``ObjectSpec``s or built-in names), put on the device."""
    options = scene_options(physics)
    u = scene_union.build_union(objs, options)
    # Every object's contact geometry padded to the largest polygon (as prism_set counts it) and part count.
    max_verts = max(int(contact.prism_set(spec.parts).verts_mm.shape[1]) for spec in u.objects)
    variants = {}
    for spec in u.objects:
        rows = {k: jnp.asarray(v, jnp.float32) for k, v in u.rows[spec.name].items()}
        variants[spec.name] = trial.ObjectVariant(
            **rows, prisms=contact.prism_set(spec.parts, max_verts=max_verts, max_parts=u.max_parts))
    first = u.objects[0]
    # the model's own mesh slots hold the first object's hulls (each trial's variant sets its own)
    mjx_model = trial._with_variant(mjx.put_model(u.mj_model), u.index.object_body_id, variants[first.name])
    return UnionScene(u.mj_model, mjx_model, _static(u.index, options), variants[first.name].prisms, first, variants)


def with_variant(params: trial.TrialParams, scene: UnionScene, name: str) -> trial.TrialParams:
    """``params`` (a batch of one object's trials, NumPy or JAX leaves) set to push ``name`` in the union ``scene``."""
    if name not in scene.variants:
        raise ValueError(f"object: {name!r} is not in this union scene; its objects: {list(scene.variants)}")
    n = int(np.shape(params.T_start)[0])
    v = jax.tree.map(lambda x: np.repeat(np.asarray(x)[None], n, axis=0), scene.variants[name])
    return params.replace(variant=v)


def start_matrix(start_w, surface) -> np.ndarray:
    """^B T_S of a work-frame start pose, its height raised by the surface under it (curved surfaces)."""
    p = np.asarray(start_w, np.float64).copy()
    p[0] += float(scene_surfaces.height_mm(surface, p[1], p[2]))
    return np.asarray(frames.work_pose_to_base_matrix(jnp.asarray(p, jnp.float32)), np.float64)


@dataclasses.dataclass(frozen=True)
class TrialSpec:
    """One trial before randomisation: where things start and how the object faces the tip; ``surface``: a kind
    name or a ``scenes.surfaces.SurfaceSpec``."""

    surface: Any
    start_w: tuple[float, ...]
    target_w: tuple[float, ...]
    placement: placement_mod.Placement


def batch_gains(gains, n: int):
    """One gain set (or ``ScheduledGains``) repeated for ``n`` trials (the leading batch axis of :class:`trial.TrialParams`)."""
    return jax.tree.map(lambda x: jnp.broadcast_to(x, (n,) + jnp.shape(x)), gains)


def draw_params(
    scene: Scene,
    specs: Sequence[TrialSpec],
    gains,
    rand: Randomization,
    seed: int,
    surfaces: dict | None = None,
) -> trial.TrialParams:
    """Batched :class:`trial.TrialParams` for ``specs``, every random draw from ``seed``; ``gains``: a
    ``control.Gains`` or a ``ScheduledGains`` (then run it with ``schedule.step_fn_for(gains)``).
    ``surfaces``: ``{kind: SurfaceSpec}`` for the specs' kind names (``scenes.surfaces.bent_surfaces``: a sheet of
    another length); None: the built-in surfaces. The surface is data (the heightfield), so this never recompiles."""
    rng = np.random.default_rng(seed)
    obj = scene.object
    n = len(specs)
    T_start, T_target, hfield, resolved, placements = [], [], [], [], []
    # Trials share few starts, targets and surfaces: each distinct one is converted once (the same values).
    fields = {}
    for s in specs:
        placements.append(dataclasses.replace(
            s.placement,
            offset_mm=s.placement.offset_mm + rng.normal(0, rand.offset_jitter_mm),
            angle_deg=s.placement.angle_deg + rng.normal(0, rand.angle_jitter_deg),
        ))
        surface = scene_surfaces.resolve(s.surface, surfaces)
        resolved.append(surface)
        T_start.append(_start_matrix_cached(tuple(s.start_w), surface))
        T_target.append(_target_matrix_cached(tuple(s.target_w)))
        if surface not in fields:
            fields[surface] = scene_surfaces.hfield_data(surface)
        hfield.append(fields[surface])
    qpos, _ = placement_mod.place_objects(np.stack(T_start), obj, resolved, placements, scene.prisms)

    def scale(sd):
        return np.clip(1 + rng.normal(0, sd, n), 0.5, 1.5)

    com = np.zeros((n, 3))
    com[:, :2] = rng.normal(0, rand.com_offset_sd_mm, (n, 2))
    f32 = lambda x: jnp.asarray(np.asarray(x, np.float32))  # noqa: E731  (cast here: no XLA convert to compile)
    noise_sd = np.asarray(perception.OracleNoise.paper(rand.perception_noise_scale).sd)
    return trial.TrialParams(
        gains=jax.tree.map(lambda x: jnp.asarray(np.broadcast_to(np.asarray(x), (n,) + np.shape(x))), gains),
        T_start=f32(T_start),
        T_target=f32(T_target),
        object_qpos=f32(qpos),
        tip_friction=f32(obj.tip_friction * rand.tip_friction_scale * scale(rand.friction_rel_sd)),
        surface_friction=f32(obj.friction * scale(rand.friction_rel_sd)),
        mass_scale=f32(scale(rand.mass_rel_sd)),
        com_offset_mm=f32(com),
        noise=perception.OracleNoise(jnp.asarray(np.broadcast_to(noise_sd, (n, 3)))),
        key=trial_keys(seed, n),
        hfield_data=f32(hfield),
    )


def trial_keys(seed: int, n: int):
    """``jax.random.split(jax.random.PRNGKey(seed), n)``; with partitionable threefry (JAX's default) the first ``n``
    of a split into a multiple of 64, so that shards of different sizes share one compiled split."""
    key = jax.random.PRNGKey(seed)
    if not jax.config.jax_threefry_partitionable:
        return jax.random.split(key, n)
    return jnp.asarray(np.asarray(jax.random.split(key, max(64, -(-n // 64) * 64)))[:n])


@functools.lru_cache(maxsize=4096)
def _start_matrix_cached(start_w: tuple, surface) -> np.ndarray:
    T = start_matrix(start_w, surface)
    T.flags.writeable = False
    return T


@functools.lru_cache(maxsize=4096)
def _target_matrix_cached(target_w: tuple) -> np.ndarray:
    T = np.asarray(frames.work_pose_to_base_matrix(jnp.asarray(target_w, jnp.float32)))
    T.flags.writeable = False
    return T


def _batch_fn(static: trial.SceneStatic, cfg: trial.TrialConfig, step_fn=None):
    """The oracle batch function for the controller step ``step_fn`` (None: ``control.step``), compiled once per
    (scene, config, step)."""
    return _cached_batch_fn(static, cfg, control.step if step_fn is None else step_fn)


@functools.lru_cache(maxsize=32)
def _cached_batch_fn(static: trial.SceneStatic, cfg: trial.TrialConfig, step_fn):
    return trial.make_batch_fn(static, cfg, step_fn=step_fn)


def run_params(scene: Scene, params: trial.TrialParams, cfg: trial.TrialConfig, chunk: int | None = None,
               progress: bool = True, desc: str = "trials", batch_fn=None, extra=None, shard: bool | None = None):
    """Run a batch of trials in chunks of ``chunk``; returns NumPy ``(results, records)`` dicts.

    ``batch_fn`` None: the oracle batch function for ``params.gains`` (a plain gain set or a schedule).

    ``shard``: split each chunk over every local device (:mod:`mjx_push.sharding`);
    default: when more than one device is visible and ``batch_fn`` is not an
    already compiled executable.
    """
    n = int(params.T_start.shape[0])
    chunk = n if chunk is None else max(1, min(chunk, n))
    fn = batch_fn if batch_fn is not None else _batch_fn(scene.static, cfg, schedule.step_fn_for(params.gains))
    # --- begin: sharding over local devices (mjx_push.sharding, issues #6 / #10) ---
    if shard is None:
        shard = jax.local_device_count() > 1 and not isinstance(fn, jax.stages.Compiled)
    if shard:
        from mjx_push import sharding

        fn = sharding.cached_sharded_batch_fn(fn)
    # --- end: sharding ---
    results, records = [], []
    n_chunks = math.ceil(n / chunk)
    bar = tqdm(total=n, desc=desc, unit="trial", disable=not progress, leave=False)
    for i in range(n_chunks):
        idx = np.arange(i * chunk, (i + 1) * chunk)
        idx = np.minimum(idx, n - 1)  # pad the last chunk with repeats so the shape never changes
        sub = jax.tree.map(lambda x: x[idx], params)
        r, rec = fn(scene.mjx_model, scene.prisms, sub, extra)
        keep = min(chunk, n - i * chunk)
        results.append(jax.tree.map(lambda x: np.asarray(x)[:keep], r))
        records.append(jax.tree.map(lambda x: np.asarray(x)[:keep], rec))
        bar.update(keep)
    bar.close()
    return dataclasses.asdict(concat_trees(results)), dataclasses.asdict(concat_trees(records))


def concat_trees(trees):
    """Pytrees of batched arrays joined along the batch axis, as NumPy arrays."""
    return jax.tree.map(lambda *xs: np.concatenate(xs, 0), *trees)


def scenario_specs(sc: Scenario) -> list[TrialSpec]:
    surface = sc.surface_spec
    return [TrialSpec(surface, sc.start, sc.target, sc.placement_for(o, a)) for o, a in sc.cells()]


def load_scenario_gains(sc: Scenario):
    """The scenario's controller: ``Gains.paper()``, its gains file, or its schedule file (``ScheduledGains``)."""
    if sc.gains == "paper":
        return control.Gains.paper()
    return schedule.load_controller(sc.gains)



def summarize(results: dict) -> dict:
    """Mean and sd of y_targ over reached trials, success rate and counts by status."""
    status = np.asarray(results["status"])
    y = np.asarray(results["y_targ_mm"])
    reached = status == trial.REACHED
    counts = {name: int(np.sum(status == i)) for i, name in enumerate(trial.STATUS_NAMES)}
    yr = y[reached]
    return {
        "trials": int(len(status)),
        "reached": int(reached.sum()),
        "success_rate": float(reached.mean()) if len(status) else float("nan"),
        "y_targ_mean_mm": float(yr.mean()) if len(yr) else None,
        "y_targ_sd_mm": float(yr.std(ddof=1)) if len(yr) > 1 else (0.0 if len(yr) == 1 else None),
        "moves_mean": float(np.asarray(results["moves"])[reached].mean()) if len(yr) else None,
        "status_counts": counts,
    }


def trial_config(sc: Scenario, **overrides) -> trial.TrialConfig:
    return dataclasses.replace(trial.TrialConfig(max_moves=sc.max_moves), **overrides)


def to_work_pose(T_w) -> np.ndarray:
    """Work-frame transforms (..., 4, 4) to poses (mm, deg), for reports."""
    return np.asarray(geometry.matrix_to_pose(jnp.asarray(T_w, jnp.float32)), np.float64)


def run_timed(obj: scene_objects.ObjectSpec, specs, gains: control.Gains, cfg: trial.TrialConfig,
              physics: Physics = Physics(), randomization: Randomization = Randomization(), seed: int = 0):
    """Build, compile and run one batch, timing each phase: ``(results, records, {setup_s, compile_s, run_s})``.

    For benchmarks and experiment scripts, which report compile and run time apart.
    """
    t0 = time.perf_counter()
    scene = build_scene(obj, physics)
    params = draw_params(scene, specs, gains, randomization, seed)
    t1 = time.perf_counter()
    fn = _batch_fn(scene.static, cfg, schedule.step_fn_for(gains))
    fn = fn.lower(scene.mjx_model, scene.prisms, params, None).compile()
    t2 = time.perf_counter()
    res, rec = run_params(scene, params, cfg, progress=False, batch_fn=fn)
    t3 = time.perf_counter()
    return res, rec, {"setup_s": round(t1 - t0, 1), "compile_s": round(t2 - t1, 1), "run_s": round(t3 - t2, 1)}
