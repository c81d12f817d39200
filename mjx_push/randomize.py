"""Every trial's randomised inputs, drawn on the host from a seed (NumPy, set-up time).

A :class:`TrialSpec` says where a trial starts, where its target is and how the object faces the tip;
:func:`draw_params` turns a list of them into batched :class:`~mjx_push.trial.TrialParams`, drawing the
placement jitter, friction, mass, centre of mass and perception-noise keys from one seed. The surface is data
(the heightfield), so nothing here makes the engine recompile.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from mjx_push import frames, perception, trial
from mjx_push import placement as placement_mod
from mjx_push.scenes import surfaces as scene_surfaces

#: The placement jitter is clipped this many standard deviations either side (a scenario's validation tries each
#: cell's placement there, so a drawn placement always fits).
JITTER_SDS = 4.0


def jitter(rng: np.random.Generator, sd: float) -> float:
    """One placement jitter: ``N(0, sd)`` clipped to :data:`JITTER_SDS` sds (draws exactly one normal)."""
    return float(np.clip(rng.normal(0, sd), -JITTER_SDS * sd, JITTER_SDS * sd))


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
    """One gain set (or ``ScheduledGains``) repeated for ``n`` trials.

    The repeat is the leading batch axis of :class:`trial.TrialParams`."""
    return jax.tree.map(lambda x: jnp.broadcast_to(x, (n,) + jnp.shape(x)), gains)


def draw_params(
    scene,
    specs: Sequence[TrialSpec],
    gains,
    rand,
    seed: int,
    surfaces: dict | None = None,
) -> trial.TrialParams:
    """Batched :class:`trial.TrialParams` for ``specs``, every random draw from ``seed``.

    ``scene``: anything with the scene's ``object`` and ``prisms`` (an engine scene); ``rand``: a
    ``scenario.Randomization``; ``gains``: a
    ``control.Gains`` or a ``ScheduledGains``.
    ``surfaces``: ``{kind: SurfaceSpec}`` for the specs' kind names (``scenes.surfaces.bent_surfaces``: a sheet of
    another length); None: the built-in surfaces. The surface is data (the heightfield), so this never recompiles."""
    rng = np.random.default_rng(seed)
    obj = scene.object
    n = len(specs)
    T_start, T_target, hfield, resolved, placements = [], [], [], [], []
    # Trials share few starts, targets and surfaces: each distinct one is converted once (the same values).
    fields = {}
    for s in specs:
        placements.append(
            dataclasses.replace(
                s.placement,
                offset_mm=s.placement.offset_mm + jitter(rng, rand.offset_jitter_mm),
                angle_deg=s.placement.angle_deg + jitter(rng, rand.angle_jitter_deg),
            )
        )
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
