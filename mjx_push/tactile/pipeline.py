"""Renderer -> preprocessing -> CNN in one pure function, for the tactile loop inside batched trials.

Typical use in a jitted, vmapped simulation::

    graphdef, state, meta = load_default()
    estimate = make_estimator(graphdef, meta)          # graphdef and configs are static
    pose = estimate(state, T_OS_mm, prisms, shear_mm, key)   # (3,): z mm, alpha deg, beta deg
    poses = jax.vmap(estimate, in_axes=(None, 0, None, 0, 0))(state, T_OS_b, prisms, shear_b, keys)

``state`` (the CNN weights) is an argument, not a constant, so changing the
checkpoint does not recompile.
"""

from __future__ import annotations

import os

import jax
import jax.numpy as jnp

from mjx_push import contact
from mjx_push.tactile import cnn as cnn_mod
from mjx_push.tactile import preprocess as pre
from mjx_push.tactile import render as rnd
from mjx_push.tactile.checkpoint import load_checkpoint

#: The shipped checkpoint (package data), trained with ``mjx-push train-tactile --config default``.
DEFAULT_CHECKPOINT = os.path.join(os.path.dirname(__file__), "checkpoints", "default")


def observe(
    render_cfg: rnd.RenderConfig, pre_params: pre.PreprocessParams, T_OS_mm, prisms: contact.PrismSet, shear_mm, key
):
    """Simulated, preprocessed tactile image ``(size, size)`` float32 in [0, 1] (what the CNN sees)."""
    return pre.preprocess_jax(rnd.render(render_cfg, T_OS_mm, prisms, shear_mm, key), pre_params)


def configs_from_meta(meta: dict) -> tuple[rnd.RenderConfig, pre.PreprocessParams]:
    """The render config and preprocessing a checkpoint was trained with (from its ``config.json``)."""
    if meta["preprocess"].get("kind") == "adaptive":
        raise ValueError(
            f"checkpoint of sensor profile {meta.get('profile')!r}: its images are adaptive-thresholded "
            "and its labels the data set's; render with mjx_push.tactile.profiles, or replay real "
            "images (mjx_push.tactile.real.replay_factory)"
        )
    r = {k: (tuple(v) if isinstance(v, list) else v) for k, v in meta["render"].items()}
    return rnd.RenderConfig(**r), pre.PreprocessParams.from_dict(meta["preprocess"])


def chunked_predict(graphdef, cnn_chunk: int):
    """``predict(state, image (H, W)) -> (3,)`` whose ``vmap`` runs the CNN ``cnn_chunk`` images at a time.

    Under ``jax.vmap`` over images (the trial batch), the network runs as a
    ``lax.map`` over chunks of ``cnn_chunk`` images, so its activations (16 MB an
    image for the Table 2 network) need the memory of one chunk while the rest
    of the step (physics, renderer) stays batched over all trials. The result
    equals the plain vmapped CNN up to float summation order. Forward mode
    (``jax.jvp``) works; reverse mode does not (``custom_vmap``).
    """
    if not isinstance(cnn_chunk, int) or isinstance(cnn_chunk, bool) or cnn_chunk < 1:
        raise ValueError(f"cnn_chunk={cnn_chunk!r}: must be an int >= 1 (images per CNN call) or None")

    def one(state, image):
        return cnn_mod.predict(graphdef, state, image)

    @jax.custom_batching.custom_vmap
    def predict(state, image):
        return one(state, image)

    @predict.def_vmap
    def _rule(axis_size, in_batched, state, images):
        state_batched, _ = in_batched
        if not _all_false(state_batched):  # per-trial weights: no shared network to chunk
            return jax.vmap(one)(*_broadcast(axis_size, tuple(in_batched), (state, images))), True
        if axis_size <= cnn_chunk:
            return jax.vmap(one, in_axes=(None, 0))(state, images), True
        return jax.lax.map(lambda im: one(state, im), images, batch_size=cnn_chunk), True

    return predict


def _all_false(tree) -> bool:
    return not any(jax.tree_util.tree_leaves(tree))


def _broadcast(axis_size, in_batched, args):
    """Give every unbatched leaf of ``args`` a leading axis of ``axis_size``."""
    return jax.tree_util.tree_map(
        lambda b, x: x if b else jnp.broadcast_to(x, (axis_size,) + jnp.shape(x)), in_batched, args
    )


def make_estimator(
    graphdef,
    meta: dict | None = None,
    render_cfg: rnd.RenderConfig | None = None,
    pre_params: pre.PreprocessParams | None = None,
    cnn_chunk: int | None = None,
):
    """``estimate(state, T_OS_mm, prisms, shear_mm, key) -> (3,)`` (z mm, alpha deg, beta deg): render, preprocess, CNN.

    Configs come from ``meta`` (a checkpoint's config.json) unless given.
    Pure and jit/vmap-able; ``state`` is the CNN state pytree. ``cnn_chunk``:
    when vmapped, run the CNN this many images at a time (:func:`chunked_predict`;
    ``None``: all at once).
    """
    predict = (
        (lambda state, img: cnn_mod.predict(graphdef, state, img))
        if cnn_chunk is None
        else chunked_predict(graphdef, cnn_chunk)
    )
    if meta is not None:
        r, p = configs_from_meta(meta)
        render_cfg = render_cfg or r
        pre_params = pre_params or p
    render_cfg = render_cfg or rnd.RenderConfig()
    pre_params = pre_params or pre.PreprocessParams()

    def estimate(state, T_OS_mm, prisms, shear_mm, key):
        img = observe(render_cfg, pre_params, T_OS_mm, prisms, shear_mm, key)
        return predict(state, img)

    return estimate


def load_default():
    """``(graphdef, state, meta)`` of the shipped checkpoint."""
    if not os.path.exists(os.path.join(DEFAULT_CHECKPOINT, "config.json")):
        raise FileNotFoundError(
            f"no shipped checkpoint at {DEFAULT_CHECKPOINT}: train one with "
            "`mjx-push train-tactile --config default --out DIR` and copy DIR there"
        )
    return load_checkpoint(DEFAULT_CHECKPOINT)
