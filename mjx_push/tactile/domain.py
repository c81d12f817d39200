"""Rendered training sets for a real sensor: its data set's label distribution, its profile, domain randomisation.

Labels are drawn as the shear data set draws them (``collect_params.json``: ``sample_disk``): depth
``z`` uniform, the tilt ``(Rx, Ry)`` uniform over a disc, the shear ``(x, y)`` uniform over a disc and
the twist ``Rz`` uniform; each image is the tip pressed into a flat surface at that label, slid and
turned by that shear (:meth:`profiles.SensorProfile.sensor_shear`), rendered and preprocessed as the
profile says.

Domain randomisation, so that a network trained on renders meets the real images inside what it saw:

- per group of images (static renderer fields, one compiled function each): the marker size
  (``pin_radius_mm`` scale), the blur of the marker rims (``edge_px``) and the camera noise;
- per image (traced): the skin's stiffness (:meth:`render_config.Skin.scaled`), the adaptive
  threshold's offset, and the renderer's own nuisance from the image's key (marker size and
  brightness jitter, lighting, noise).
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np
from tqdm.auto import tqdm

from mjx_push.tactile import dataset as ds
from mjx_push.tactile import profiles
from mjx_push.tactile import render as rnd


@dataclasses.dataclass(frozen=True)
class LabelSampler:
    """The label distribution (franka_tactip_1's ``collect_params.json``): z, tilt disc, shear disc, twist."""

    z_mm: tuple[float, float] = (0.5, 6.0)
    tilt_deg: float = 25.2
    shear_mm: float = 5.0
    twist_deg: float = 5.0

    def __post_init__(self):
        if not self.z_mm[0] < self.z_mm[1]:
            raise ValueError(f"LabelSampler.z_mm={self.z_mm!r}: must be (lo, hi) with lo < hi")
        for f in ("tilt_deg", "shear_mm", "twist_deg"):
            if getattr(self, f) < 0:
                raise ValueError(f"LabelSampler.{f}={getattr(self, f)!r}: must be >= 0")

    def sample(self, n: int, seed: int) -> np.ndarray:
        """``(n, 6)`` float32: z mm, Rx, Ry deg, shear x, y mm, twist deg."""
        rng = np.random.default_rng(seed)

        def disc(radius):
            r = radius * np.sqrt(rng.uniform(size=n))
            a = rng.uniform(0, 2 * np.pi, n)
            return np.stack([r * np.cos(a), r * np.sin(a)], -1)

        z = rng.uniform(*self.z_mm, n)
        tilt, shear = disc(self.tilt_deg), disc(self.shear_mm)
        twist = rng.uniform(-self.twist_deg, self.twist_deg, n)
        return np.c_[z, tilt, shear, twist].astype(np.float32)

    def label_range(self) -> dict:
        """The pose range a network trained on these labels covers (``evaluate.label_range``'s form)."""
        t = float(self.tilt_deg)
        return {
            "z_mm": [float(self.z_mm[0]), float(self.z_mm[1])],
            "alpha_deg": [-t, t],
            "beta_deg": [-t, t],
            "tilt_deg": t,
        }


@dataclasses.dataclass(frozen=True)
class Randomisation:
    """Ranges of the domain randomisation (module doc): ``(lo, hi)`` each; ``groups`` static draws."""

    pin_radius_scale: tuple[float, float] = (0.85, 1.15)
    edge_px: tuple[float, float] = (0.5, 1.5)
    noise_std: tuple[float, float] = (3.0, 9.0)
    offset: tuple[float, float] = (3.0, 7.0)
    stiffness: tuple[float, float] = (0.75, 1.33)
    groups: int = 8

    def __post_init__(self):
        for f in ("pin_radius_scale", "edge_px", "noise_std", "offset", "stiffness"):
            lo, hi = getattr(self, f)
            if not (0 <= lo <= hi):
                raise ValueError(f"Randomisation.{f}={getattr(self, f)!r}: must be (lo, hi) with 0 <= lo <= hi")
        if self.stiffness[0] <= 0:
            raise ValueError(f"Randomisation.stiffness={self.stiffness!r}: must be > 0")
        if not (isinstance(self.groups, int) and self.groups >= 1):
            raise ValueError(f"Randomisation.groups={self.groups!r}: must be an int >= 1")

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


NO_RANDOMISATION = Randomisation((1.0, 1.0), (0.8, 0.8), (6.0, 6.0), (5.0, 5.0), (1.0, 1.0), 1)


def group_configs(cfg: rnd.RenderConfig, rand: Randomisation, seed: int) -> list[rnd.RenderConfig]:
    """``rand.groups`` renderer configs with the static look drawn from ``rand`` (marker size, blur, noise)."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(rand.groups):
        out.append(
            cfg.replace(
                pin_radius_mm=float(cfg.pin_radius_mm * rng.uniform(*rand.pin_radius_scale)),
                edge_px=float(rng.uniform(*rand.edge_px)),
                noise_std=float(rng.uniform(*rand.noise_std)),
            )
        )
    return out


@functools.lru_cache(maxsize=16)
def _batch_fn(profile: profiles.SensorProfile, cfg: rnd.RenderConfig):
    prof = dataclasses.replace(profile, render=cfg)
    flat = ds.flat_surface()
    base = rnd.Skin.of(cfg)

    def one(label6, stiffness, offset, key):
        contact = prof.to_contact(label6[:3])
        shear, twist = prof.sensor_shear(label6[3:5], label6[5])
        T = ds.flat_contact_transform(contact, cfg.tip_radius_mm)
        img = prof.observe(T, flat, shear, key, twist, offset, base.scaled(stiffness))
        return jnp.round(img * 255.0).astype(jnp.uint8)

    return jax.jit(jax.vmap(one))


def render_set(
    profile: profiles.SensorProfile,
    labels6: np.ndarray,
    seed: int,
    rand: Randomisation = Randomisation(),
    batch: int = 100,
    progress: bool = False,
) -> np.ndarray:
    """Rendered, preprocessed images uint8 ``(N, size, size)`` of labels ``(N, 6)`` (:meth:`LabelSampler.sample`).

    Image ``i`` belongs to group ``i % rand.groups``; its stiffness, offset and key come from ``seed``.
    """
    labels6 = np.asarray(labels6, np.float32)
    n = len(labels6)
    rng = np.random.default_rng(seed + 1)
    lo, hi = np.log(rand.stiffness)
    stiff = np.exp(rng.uniform(lo, hi, n)).astype(np.float32)
    offset = rng.uniform(*rand.offset, n).astype(np.float32)
    keys = np.asarray(jax.random.split(jax.random.PRNGKey(seed), n))
    size = profile.preprocess.size
    out = np.zeros((n, size, size), np.uint8)
    configs = group_configs(profile.render, rand, seed)
    steps = [(g, i) for g in range(len(configs)) for i in range(0, len(range(g, n, len(configs))), batch)]
    if progress:
        steps = tqdm(steps, desc="render", unit="batch", leave=False)
    for g, start in steps:
        idx = np.arange(g, n, len(configs))[start : start + batch]
        pad = np.concatenate([idx, np.repeat(idx[-1:], batch - len(idx))])  # one compiled shape
        fn = _batch_fn(profile, configs[g])
        imgs = fn(jnp.asarray(labels6[pad]), jnp.asarray(stiff[pad]), jnp.asarray(offset[pad]), jnp.asarray(keys[pad]))
        out[idx] = np.asarray(imgs)[: len(idx)]
    return out
