"""Sensor profiles: a renderer configuration, the preprocessing that matches the sensor's images, and labels.

- ``tactip127`` (the default): the paper's 127-pin TacTip, its crop / global threshold / resize
  (``docs/tactile.md``), labels in this project's contact convention.
- ``franka_tactip``: the 331-pin TacTip of the public shear data set (``dexterousrobot/tactile_data_shear``,
  sensor ``franka_tactip_1``), fitted to its real images (``mjx_push.tactile.fit_profile``,
  ``docs/tactile.md``), its adaptive-threshold preprocessing (:mod:`.adaptive`) and its label convention.

The label convention maps a data set's pose label ``(z, Rx, Ry)`` to the contact this project simulates
(``dataset.flat_contact_transform``: depth ``z`` of the tip below the surface, tilts about the tip
centre). A data set that tilts about a point ``pivot_mm`` along the sensor axis from the tip centre,
with ``z`` measured from ``z_offset_mm`` above first touch, presses ``z + z_offset_mm + pivot_mm
(1 - cos Rx cos Ry)`` deep. Its shear labels ``(x, y)`` turn by ``shear_rotation_deg`` into the sensor's
``(x, y)``, its twist ``shear_Rz`` scales by ``twist_scale``.
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import numpy as np

from mjx_push.tactile import adaptive
from mjx_push.tactile import preprocess as pre
from mjx_push.tactile import render as rnd


def _cos_tilt(labels):
    """Cosine of the angle between the sensor axis and the surface normal for tilts ``(..., 1:3)`` (deg)."""
    return jnp.cos(jnp.radians(labels[..., 1])) * jnp.cos(jnp.radians(labels[..., 2]))


@dataclasses.dataclass(frozen=True)
class SensorProfile:
    """A simulated sensor: renderer, preprocessing, and the label convention of its data (see module doc)."""

    name: str
    description: str
    render: rnd.RenderConfig
    preprocess: pre.PreprocessParams | adaptive.AdaptiveParams
    pivot_mm: float = 0.0
    z_offset_mm: float = 0.0
    shear_rotation_deg: float = 0.0
    twist_scale: float = 1.0

    def depth(self, labels):
        """Contact depth (mm) of data set labels ``(..., 3)`` = (z mm, Rx, Ry deg)."""
        labels = jnp.asarray(labels)
        return labels[..., 0] + self.z_offset_mm + self.pivot_mm * (1.0 - _cos_tilt(labels))

    def to_contact(self, labels):
        """Data set labels ``(..., 3)`` -> the simulated contact ``(depth mm, alpha, beta deg)``."""
        labels = jnp.asarray(labels)
        return jnp.stack([self.depth(labels), labels[..., 1], labels[..., 2]], -1)

    def to_label(self, contact):
        """The simulated contact ``(..., 3)`` -> data set labels (the inverse of :meth:`to_contact`)."""
        contact = jnp.asarray(contact)
        z = contact[..., 0] - self.z_offset_mm - self.pivot_mm * (1.0 - _cos_tilt(contact))
        return jnp.stack([z, contact[..., 1], contact[..., 2]], -1)

    def sensor_shear(self, shear_xy, twist_deg):
        """Data set shear ``(..., 2)`` (mm) and twist (deg) -> the renderer's ``shear_mm`` and ``twist_deg``."""
        c, s = np.cos(np.radians(self.shear_rotation_deg)), np.sin(np.radians(self.shear_rotation_deg))
        rot = jnp.asarray([[c, s], [-s, c]], jnp.float32)
        return jnp.asarray(shear_xy, jnp.float32) @ rot, self.twist_scale * jnp.asarray(twist_deg, jnp.float32)

    def observe(self, T_OS_mm, prisms, shear_mm, key, twist_deg=0.0, offset=None, skin=None):
        """Rendered and preprocessed network input ``(size, size)`` float32 in [0, 1].

        ``offset``: the adaptive threshold's offset for this image (domain randomisation; adaptive
        profiles only); ``skin``: a traced skin response (:class:`~.render_config.Skin`).
        """
        frame = rnd.render(self.render, T_OS_mm, prisms, shear_mm, key, twist_deg, skin)
        if isinstance(self.preprocess, adaptive.AdaptiveParams):
            return adaptive.process_jax(frame, self.preprocess, offset)
        return pre.preprocess_jax(frame, self.preprocess)


# The ring model fitted to the rest layout of franka_tactip_1's images (fit_profile.fit_rest), in crop pixels:
# centre (col, row), focal length, camera distance over pin-tip radius, polar pitch of the rings, spoke azimuth.
FRANKA_REST = {
    "centre_px": (225.708, 222.025),
    "focal_px": 828.345,
    "distance_ratio": 3.154,
    "ring_pitch_deg": 5.922,
    "spoke_deg": 178.999,
}
#: The skin and label mapping fitted to franka_tactip_1's tracked training images (fit_profile.fit_skin).
FRANKA_SKIN = {
    "conform_sigma_mm": 2.577,
    "bulge_sigma_mm": 11.378,
    "bulge_gain_mm": 21.051,
    "indent_axial": 0.672,
    "shear_limit_mm": 0.972,
    "twist_limit_deg": 0.563,
    "stick_sigma_mm": 23.854,
    "stick_gain": 5.473,
}
FRANKA_PIN_LENGTH_MM = 0.564
FRANKA_MAPPING = {"pivot_mm": -3.621, "z_offset_mm": 0.041, "shear_rotation_deg": 8.56, "twist_scale": 0.036}
FRANKA_ROLL_DEG = 30.0
#: The look: marker size and rim blur matched to the real blobs' areas, the dark skin beyond the markers.
FRANKA_LOOK = {
    "pin_radius_mm": 0.5,
    "edge_px": 0.8,
    "window_px": 31,
    "background_radius_px": 195.0,
    "background_edge_px": 6.0,
}
FRANKA_BBOX = (105, 20, 550, 460)


def franka_render(
    rest: dict, roll_deg: float, tip_radius_mm: float, pin_length_mm: float, **fields
) -> rnd.RenderConfig:
    """A rings renderer for a fitted rest layout (``FRANKA_REST``'s keys), camera roll, tip and pin.

    The rest layout fixes the focal length, principal point, ring pitch and the camera's distance
    (``distance_ratio`` pin-tip radii); the roll turns the spokes' azimuth with it.
    """
    r = rest
    x0, y0 = FRANKA_BBOX[:2]
    return rnd.RenderConfig(
        marker_layout="rings",
        n_rings=10,
        marker_max_polar_deg=10 * r["ring_pitch_deg"],
        ring_phase_deg=(r["spoke_deg"] + 90.0 - roll_deg) % 360.0,
        tip_radius_mm=tip_radius_mm,
        pin_length_mm=pin_length_mm,
        camera_offset_mm=r["distance_ratio"] * (tip_radius_mm - pin_length_mm),
        focal_px=r["focal_px"],
        principal_offset_px=(x0 + r["centre_px"][0] - 320.0, y0 + r["centre_px"][1] - 240.0),
        camera_roll_deg=roll_deg,
        skin_half_extent_mm=1.3 * tip_radius_mm,
        **fields,
    )


PROFILES = {
    "tactip127": SensorProfile(
        "tactip127",
        "the paper's 127-pin TacTip (default renderer and preprocessing)",
        rnd.RenderConfig(),
        pre.PreprocessParams(),
    ),
    "franka_tactip": SensorProfile(
        "franka_tactip",
        "the 331-pin TacTip of the shear data set's franka_tactip_1, fitted to its training images",
        franka_render(FRANKA_REST, FRANKA_ROLL_DEG, 20.0, FRANKA_PIN_LENGTH_MM, **FRANKA_SKIN, **FRANKA_LOOK),
        adaptive.AdaptiveParams(),
        **FRANKA_MAPPING,
    ),
}


def get(name: str) -> SensorProfile:
    """The profile called ``name``; the error lists the known ones."""
    if name not in PROFILES:
        raise ValueError(f"sensor profile {name!r}: must be one of {sorted(PROFILES)}")
    return PROFILES[name]
