"""Pose CNN checkpoints: the weights as an Orbax ``state/`` and/or ``weights.npz``, the metadata as ``config.json``."""

from __future__ import annotations

import json
import os

import jax
import jax.numpy as jnp
import numpy as np
from flax import nnx

from mjx_push.tactile import cnn as cnn_mod


def _flatten(d, prefix=""):
    out = {}
    for k, v in d.items():
        name = f"{prefix}/{k}" if prefix else str(k)
        if isinstance(v, dict):
            out.update(_flatten(v, name))
        else:
            out[name] = np.asarray(v)
    return out


def _unflatten(flat):
    out = {}
    for name, v in flat.items():
        node = out
        parts = name.split("/")
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        node[parts[-1]] = v
    return out


def _abstract_state(cfg: cnn_mod.CNNConfig):
    model = nnx.eval_shape(lambda: cnn_mod.create(cfg, 0))
    return nnx.split(model)


def _orbax():
    try:
        import orbax.checkpoint as ocp  # noqa: PLC0415 - Orbax is optional: weights.npz without it
    except ImportError:
        return None
    return ocp


def save_checkpoint(directory: str, state, meta: dict, orbax: bool = True, npz: bool = False) -> list[str]:
    """Write ``state`` (Orbax ``DIR/state/`` and/or ``DIR/weights.npz``) and ``DIR/config.json`` (= ``meta``).

    ``meta`` must hold ``cnn_config`` (a :meth:`CNNConfig.to_dict`). Falls back
    to ``weights.npz`` when Orbax is not installed. Returns the written paths.
    """
    if "cnn_config" not in meta:
        raise ValueError("meta: must hold 'cnn_config' (CNNConfig.to_dict())")
    directory = os.path.abspath(directory)
    os.makedirs(directory, exist_ok=True)
    pure = nnx.to_pure_dict(state)
    written = []
    ocp = _orbax() if orbax else None
    if ocp is not None:
        path = os.path.join(directory, "state")
        ckptr = ocp.StandardCheckpointer()
        ckptr.save(path, jax.tree_util.tree_map(np.asarray, pure), force=True)
        ckptr.wait_until_finished()
        written.append(path)
    if npz or ocp is None:
        path = os.path.join(directory, "weights.npz")
        np.savez(path, **_flatten(pure))
        written.append(path)
    with open(os.path.join(directory, "config.json"), "w") as f:
        json.dump(meta, f, indent=2)
    written.append(os.path.join(directory, "config.json"))
    return written


def load_checkpoint(directory: str):
    """``(graphdef, state, meta)`` from a directory written by :func:`save_checkpoint`.

    Reads the Orbax checkpoint ``state/`` when present, else ``weights.npz``;
    ``meta`` is ``config.json``. Ready for ``cnn.predict(graphdef, state, images)``.
    """
    directory = os.path.abspath(directory)
    cfg_path = os.path.join(directory, "config.json")
    if not os.path.exists(cfg_path):
        raise FileNotFoundError(f"no config.json in checkpoint directory {directory}")
    with open(cfg_path) as f:
        meta = json.load(f)
    cfg = cnn_mod.CNNConfig.from_dict(meta["cnn_config"])
    graphdef, abstract = _abstract_state(cfg)
    target = nnx.to_pure_dict(abstract)
    orbax_path = os.path.join(directory, "state")
    npz_path = os.path.join(directory, "weights.npz")
    if os.path.isdir(orbax_path):
        ocp = _orbax()
        if ocp is None:
            raise ImportError(f"{orbax_path} is an Orbax checkpoint but orbax.checkpoint is not installed")
        abstract_target = jax.tree_util.tree_map(lambda a: jax.ShapeDtypeStruct(a.shape, a.dtype), target)
        restored = ocp.StandardCheckpointer().restore(orbax_path, abstract_target)
    elif os.path.exists(npz_path):
        with np.load(npz_path) as z:
            restored = _unflatten({k: z[k] for k in z.files})
    else:
        raise FileNotFoundError(f"no Orbax state/ or weights.npz in checkpoint directory {directory}")
    restored = jax.tree_util.tree_map(lambda a: jnp.asarray(a, jnp.float32), restored)
    nnx.replace_by_pure_dict(abstract, restored)
    return graphdef, abstract, meta


def npz_to_orbax(directory: str) -> str:
    """Rewrite ``DIR/weights.npz`` as an Orbax ``DIR/state/`` (e.g. weights trained where Orbax was missing)."""
    graphdef, state, meta = load_checkpoint(directory)
    save_checkpoint(directory, state, meta, orbax=True, npz=False)
    return os.path.join(os.path.abspath(directory), "state")
