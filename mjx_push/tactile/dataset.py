"""Labelled tactile images of a flat surface, as the paper collected them (Section III.D).

Each set (train, validation, held-back test) holds ``n`` images of the tip
pressed into a flat surface at quasi-random labels ``(z, alpha, beta)``
(scrambled Sobol: z in [1, 5] mm, alpha and beta in [-20, 20] deg), each
"slid into place" from a random tangential offset: the offset becomes the
renderer's ``shear_mm`` (stick, then slip at the saturation). Images are
rendered with the nuisance (each its own PRNG key), preprocessed in JAX and
stored as uint8 (``round(255 * pixel)``: 1/510 at most from the float image).

The flat surface is a 400 x 400 x 50 mm box whose top face is z = 0 in its
own frame; the feature frame F sits 20 mm (one tip radius) above the touched
point with z pointing down, so ``T_OS = T_OF @ pose_to_matrix((0, 0, z,
alpha, beta, 0))`` and ``contact.contact_pose`` gives the label back.
"""

from __future__ import annotations

import functools
import json
import os
import time
import warnings
from types import SimpleNamespace

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct
from scipy.stats import qmc
from tqdm import tqdm

from mjx_push import contact, geometry
from mjx_push.tactile import preprocess as pre
from mjx_push.tactile import render as rnd

SPLITS = ("train", "val", "test")


@struct.dataclass
class DataConfig:
    """Label ranges and the slide-in offset (static).

    ``z_range_mm``, ``alpha_range_deg``, ``beta_range_deg``: Sobol box of the
    labels; ``max_offset_mm``: largest tangential slide-in offset (its
    magnitude is uniform in [0, max], its direction uniform); ``batch``:
    images per jitted render call.
    """

    z_range_mm: tuple[float, float] = struct.field(pytree_node=False, default=(1.0, 5.0))
    alpha_range_deg: tuple[float, float] = struct.field(pytree_node=False, default=(-20.0, 20.0))
    beta_range_deg: tuple[float, float] = struct.field(pytree_node=False, default=(-20.0, 20.0))
    max_offset_mm: float = struct.field(pytree_node=False, default=3.0)
    batch: int = struct.field(pytree_node=False, default=250)

    def __post_init__(self):
        for f in ("z_range_mm", "alpha_range_deg", "beta_range_deg"):
            lo, hi = getattr(self, f)
            if not lo < hi:
                raise ValueError(f"DataConfig.{f}={getattr(self, f)!r}: must be (lo, hi) with lo < hi")
        if self.max_offset_mm < 0:
            raise ValueError(f"DataConfig.max_offset_mm={self.max_offset_mm!r}: must be >= 0")
        if not (isinstance(self.batch, int) and self.batch >= 1):
            raise ValueError(f"DataConfig.batch={self.batch!r}: must be an int >= 1")

    def to_dict(self) -> dict:
        return {f: getattr(self, f) for f in self.__dataclass_fields__}


def flat_surface(half_size_mm: float = 200.0, depth_mm: float = 50.0) -> contact.PrismSet:
    """A large square box (the flat training surface): top face z = 0, normal +z, in its own frame."""
    h = half_size_mm
    part = SimpleNamespace(vertices_mm=[(-h, -h), (h, -h), (h, h), (-h, h)], z_min_mm=-depth_mm, z_max_mm=0.0)
    return contact.prism_set([part])


def flat_contact_transform(label, tip_radius_mm: float = 20.0, point_mm=(0.0, 0.0)):
    """``T_OS (..., 4, 4)`` of the tip on the flat surface's top face at labels ``(..., 3)`` = (z mm, alpha, beta deg).

    ``point_mm``: the touched point (x, y) on the face.
    """
    label = jnp.asarray(label, jnp.float32)
    zero = jnp.zeros_like(label[..., 0])
    pose_FS = jnp.stack([zero, zero, label[..., 0], label[..., 1], label[..., 2], zero], -1)
    T_OF = geometry.make_transform(
        geometry.rot_x(jnp.float32(jnp.pi)), jnp.array([point_mm[0], point_mm[1], tip_radius_mm], jnp.float32)
    )
    return geometry.compose(T_OF, geometry.pose_to_matrix(pose_FS))


def sample_labels(n: int, seed: int, cfg: DataConfig = DataConfig()) -> np.ndarray:
    """``(n, 3)`` float32 labels (z mm, alpha deg, beta deg) from a scrambled Sobol sequence seeded by ``seed``."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # n need not be a power of two
        u = qmc.Sobol(d=3, scramble=True, seed=seed).random(n)
    lo = np.array([cfg.z_range_mm[0], cfg.alpha_range_deg[0], cfg.beta_range_deg[0]])
    hi = np.array([cfg.z_range_mm[1], cfg.alpha_range_deg[1], cfg.beta_range_deg[1]])
    return (lo + u * (hi - lo)).astype(np.float32)


def sample_offsets(n: int, seed: int, cfg: DataConfig = DataConfig()) -> np.ndarray:
    """``(n, 2)`` float32 slide-in offsets (mm, sensor x, y): magnitude uniform in [0, max], direction uniform."""
    rng = np.random.default_rng(seed)
    mag = cfg.max_offset_mm * rng.uniform(size=n)
    ang = rng.uniform(0, 2 * np.pi, size=n)
    return np.stack([mag * np.cos(ang), mag * np.sin(ang)], -1).astype(np.float32)


def split_seed(seed: int, split: str) -> int:
    """Independent seed of one split (train 0, val 1, test 2 offsets)."""
    return int(seed) * 3 + SPLITS.index(split)


def sample_split(n: int, seed: int, split: str, cfg: DataConfig = DataConfig()) -> dict:
    """Labels, slide-in shears and render seed of one split."""
    s = split_seed(seed, split)
    return {"labels": sample_labels(n, s, cfg), "shear_mm": sample_offsets(n, 10_000 + s, cfg), "render_seed": s}


@functools.lru_cache(maxsize=8)
def _render_batch_fn(render_cfg: rnd.RenderConfig, pre_params: pre.PreprocessParams):
    prisms = flat_surface()

    def one(label, shear, key):
        T = flat_contact_transform(label, render_cfg.tip_radius_mm)
        frame = rnd.render(render_cfg, T, prisms, shear, key)
        return jnp.round(pre.preprocess_jax(frame, pre_params) * 255.0).astype(jnp.uint8)

    return jax.jit(jax.vmap(one))


def render_images(
    labels,
    shear_mm,
    render_seed: int,
    render_cfg: rnd.RenderConfig = rnd.RenderConfig(),
    pre_params: pre.PreprocessParams = pre.PreprocessParams(),
    batch: int = 250,
    progress: bool = False,
) -> np.ndarray:
    """Render + preprocess labelled flat contacts in jitted batches: uint8 ``(N, size, size)``."""
    labels = np.asarray(labels, np.float32)
    shear_mm = np.asarray(shear_mm, np.float32)
    n = len(labels)
    keys = jax.random.split(jax.random.key(render_seed), n)
    fn = _render_batch_fn(render_cfg, pre_params)
    out = np.zeros((n, pre_params.size, pre_params.size), np.uint8)
    it = range(0, n, batch)
    if progress:
        it = tqdm(it, desc="render", unit="batch", leave=False)
    for i in it:
        j = min(i + batch, n)
        pad = batch - (j - i)  # keep one compiled shape
        lab = np.concatenate([labels[i:j], np.repeat(labels[j - 1 : j], pad, 0)])
        sh = np.concatenate([shear_mm[i:j], np.repeat(shear_mm[j - 1 : j], pad, 0)])
        k = jnp.concatenate([keys[i:j], jnp.repeat(keys[j - 1 : j], pad, 0)])
        out[i:j] = np.asarray(fn(jnp.asarray(lab), jnp.asarray(sh), k))[: j - i]
    return out


def make_split(
    n: int,
    seed: int,
    split: str,
    render_cfg: rnd.RenderConfig = rnd.RenderConfig(),
    pre_params: pre.PreprocessParams = pre.PreprocessParams(),
    cfg: DataConfig = DataConfig(),
    samples: dict | None = None,
    progress: bool = False,
) -> dict:
    """One labelled split: ``images`` uint8 (n, S, S), ``labels`` (n, 3), ``shear_mm`` (n, 2), ``render_seed``.

    ``samples``: precomputed ``labels`` / ``shear_mm`` / ``render_seed`` (e.g.
    from :func:`save_samples` on a machine without SciPy); else sampled here.
    """
    s = sample_split(n, seed, split, cfg) if samples is None else samples
    if len(s["labels"]) < n:
        raise ValueError(f"samples for split {split!r} hold {len(s['labels'])} labels, fewer than n={n}")
    labels, shear = np.asarray(s["labels"])[:n], np.asarray(s["shear_mm"])[:n]
    t0 = time.time()
    images = render_images(labels, shear, int(s["render_seed"]), render_cfg, pre_params, min(cfg.batch, n), progress)
    return {
        "images": images,
        "labels": labels,
        "shear_mm": shear,
        "render_seed": int(s["render_seed"]),
        "render_s": time.time() - t0,
    }


def save_samples(path: str, n: dict, seed: int, cfg: DataConfig = DataConfig()) -> None:
    """Write the labels and shears of all splits (``n = {split: count}``) to an .npz (for SciPy-less machines)."""
    arrays = {}
    for split in SPLITS:
        s = sample_split(n[split], seed, split, cfg)
        arrays[f"{split}_labels"] = s["labels"]
        arrays[f"{split}_shear_mm"] = s["shear_mm"]
        arrays[f"{split}_render_seed"] = np.int64(s["render_seed"])
    arrays["seed"] = np.int64(seed)
    np.savez(path, **arrays)


def load_samples(path: str, split: str) -> dict:
    """One split's precomputed samples from :func:`save_samples`."""
    z = np.load(path)
    return {
        "labels": z[f"{split}_labels"],
        "shear_mm": z[f"{split}_shear_mm"],
        "render_seed": int(z[f"{split}_render_seed"]),
    }


def save_split(path: str, data: dict, meta: dict | None = None) -> None:
    """Save a split as compressed .npz (images uint8) with a JSON metadata string."""
    np.savez_compressed(
        path,
        images=data["images"],
        labels=data["labels"],
        shear_mm=data["shear_mm"],
        render_seed=np.int64(data["render_seed"]),
        meta=json.dumps(meta or {}),
    )


def load_split(path: str) -> dict:
    """Load a split saved by :func:`save_split`."""
    if not os.path.exists(path):
        raise FileNotFoundError(f"no dataset split at {path}")
    z = np.load(path)
    return {
        "images": z["images"],
        "labels": z["labels"],
        "shear_mm": z["shear_mm"],
        "render_seed": int(z["render_seed"]),
        "meta": json.loads(str(z["meta"])),
    }
