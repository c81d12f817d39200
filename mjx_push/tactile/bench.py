"""Timing of the tactile pipeline pieces on the current JAX backend (for planning batched trials).

``python -m mjx_push.tactile.bench --batch 1024`` prints one JSON line with
seconds per batch and per frame for ``render``, ``render + preprocess_jax``
and ``render + preprocess + CNN predict`` (Table 2 network, random weights),
each the best of ``--reps`` timed calls after a compile call.
"""

from __future__ import annotations

import argparse
import json
import time

import jax
import jax.numpy as jnp
from flax import nnx

from mjx_push.tactile import cnn, pipeline
from mjx_push.tactile import dataset as ds
from mjx_push.tactile import preprocess as pre
from mjx_push.tactile import render as rnd


def _time(fn, *args, reps=3):
    jax.block_until_ready(fn(*args))
    best = float("inf")
    for _ in range(reps):
        t = time.perf_counter()
        jax.block_until_ready(fn(*args))
        best = min(best, time.perf_counter() - t)
    return best


def run(batch: int = 256, reps: int = 3, with_cnn: bool = True) -> dict:
    cfg, pp = rnd.RenderConfig(), pre.PreprocessParams()
    prisms = ds.flat_surface()
    labels = jnp.stack([jnp.linspace(1, 5, batch), jnp.linspace(-20, 20, batch), jnp.linspace(20, -20, batch)], -1)
    T = ds.flat_contact_transform(labels)
    shear = jnp.zeros((batch, 2))
    keys = jax.random.split(jax.random.key(0), batch)
    r = jax.jit(jax.vmap(lambda t, s, k: rnd.render(cfg, t, prisms, s, k)))
    rp = jax.jit(jax.vmap(lambda t, s, k: pipeline.observe(cfg, pp, t, prisms, s, k)))
    out = {"backend": jax.default_backend(), "device": str(jax.devices()[0].device_kind), "batch": batch}
    out["render_s"] = _time(r, T, shear, keys, reps=reps)
    out["render_preprocess_s"] = _time(rp, T, shear, keys, reps=reps)
    if with_cnn:
        graphdef, state = nnx.split(cnn.create(cnn.CNNConfig.default()))
        est = pipeline.make_estimator(graphdef, render_cfg=cfg, pre_params=pp)
        e = jax.jit(jax.vmap(lambda s, t, sh, k: est(s, t, prisms, sh, k), in_axes=(None, 0, 0, 0)))
        out["render_preprocess_cnn_s"] = _time(e, state, T, shear, keys, reps=reps)
    for k in [k for k in out if k.endswith("_s")]:
        out[k.replace("_s", "_ms_per_frame")] = 1e3 * out[k] / batch
    return out


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--batch", type=int, default=256)
    p.add_argument("--reps", type=int, default=3)
    p.add_argument("--no-cnn", action="store_true")
    a = p.parse_args(argv)
    print(json.dumps(run(a.batch, a.reps, not a.no_cnn)), flush=True)


if __name__ == "__main__":
    main()
