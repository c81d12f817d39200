"""The engine's programs: one jitted batch function or trial pool per (scene, trial config, perception), built
and cached here and nowhere else, with the controller chosen by the gains' type inside the trial.

With ``perception="cnn"`` the shipped tactile CNN runs in the loop: its estimator (renderer, preprocessing,
network) is static, its weights are passed to every call as ``extra``, so a new checkpoint does not recompile.
"""

from __future__ import annotations

import functools

from mjx_push import perception as perception_mod
from mjx_push import trial
from mjx_push.engine import pool as pool_mod


@functools.lru_cache(maxsize=1)
def cnn():
    """``(estimator, weights, meta)`` of the shipped tactile CNN, loaded once."""
    from mjx_push.tactile import pipeline  # noqa: PLC0415 - Flax and Orbax load only for the CNN

    graphdef, state, meta = pipeline.load_default()
    return pipeline.make_estimator(graphdef, meta), state, meta


@functools.lru_cache(maxsize=2)
def perceive_factory(perception: str):
    """The trial's perception factory for ``perception`` (None: the oracle), one object per kind so that
    programs built from it share jit's cache."""
    if perception == "cnn":
        return perception_mod.cnn_factory(cnn()[0])
    if perception == "oracle":
        return None
    raise ValueError(f"perception: {perception!r} is not one of ['oracle', 'cnn']")


def extra_for(perception: str):
    """What every call of a ``perception`` program takes besides the trials: the CNN's weights, or None."""
    return cnn()[1] if perception == "cnn" else None


def cnn_config() -> dict | None:
    """The shipped CNN's architecture (what its memory per trial follows from)."""
    return cnn()[2]["cnn_config"]


@functools.lru_cache(maxsize=64)
def batch_fn(static: trial.SceneStatic, cfg: trial.TrialConfig, perception: str):
    """The jitted, vmapped ``(model, prisms, params, extra) -> (results, records)`` of a scene and config."""
    return trial.make_batch_fn(static, cfg, perceive_factory(perception))


@functools.lru_cache(maxsize=64)
def trial_pool(
    static: trial.SceneStatic,
    cfg: trial.TrialConfig,
    perception: str,
    slots: int,
    chunk_moves: int,
    keep_records: bool = True,
) -> pool_mod.Pool:
    """The refilling pool of ``slots`` slots of a scene and config (its jitted programs are cached per pool)."""
    return pool_mod.Pool(
        static,
        cfg,
        slots=slots,
        chunk_moves=chunk_moves,
        keep_records=keep_records,
        perceive_factory=perceive_factory(perception),
    )
