"""The simulated TacTip's parameters: the static :class:`RenderConfig` and the traced skin response :class:`Skin`.

:class:`RenderConfig` fixes the sensor's geometry, camera and look (pytree metadata: a change
recompiles). :class:`Skin` holds the skin's response as ``jax.Array`` leaves, so that it can differ per
image in one compiled batch (domain randomisation of the skin's stiffness) and be fitted by gradient
to real images; ``Skin.of(cfg)`` is the config's own response.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
from flax import struct

from mjx_push.tactile import layout


def _static(default):
    return struct.field(pytree_node=False, default=default)


@struct.dataclass
class RenderConfig:
    """Static parameters of the simulated TacTip (lengths in mm, image sizes in pixels).

    Geometry: ``tip_radius_mm`` (skin radius), ``marker_layout`` (``"hex"`` or
    ``"rings"``, :mod:`~mjx_push.tactile.layout`), ``n_rings`` (6 hexagonal rings
    give the paper's 127 markers), ``marker_max_polar_deg`` (polar angle of the
    outermost markers), ``ring_phase_deg`` (azimuth of the rings' spokes),
    ``pin_length_mm`` and ``pin_radius_mm`` (pin from skin to its white tip, and
    tip radius).

    Skin mechanics: ``skin_grid`` points per side of the ``(u, v)`` grid that
    spans ``+-skin_half_extent_mm`` of arc, ``trace_iters`` sphere-tracing
    steps, ``max_indent_mm`` (clip of the ray depth), ``conform_sigma_mm``
    (sag around the contact), ``bulge_sigma_mm`` / ``bulge_gain_mm``
    (sideways gel push), ``indent_axial`` (share of the indentation that moves
    the skin along the sensor axis rather than its normal), ``shear_limit_mm`` (stick-slip saturation of the
    tangential skin shear), ``twist_limit_deg`` (the same for a twist about the
    sensor axis), ``stick_sigma_mm`` and ``stick_gain`` (spread of the stuck
    region: the smoothed contact mask times the gain, clipped to 1).

    Camera: ``width_px`` x ``height_px`` frame, pinhole ``camera_offset_mm``
    behind the tip centre with focal length ``focal_px``, principal point
    ``principal_offset_px`` (col, row) from the frame centre, image rotated by
    ``camera_roll_deg`` (clockwise on screen) about it; ``window_px`` is the
    (odd) side of the splat window.

    Look and nuisance (grey levels 0..255): ``marker_level``,
    ``background_level``, ``background_radius_px`` and ``background_edge_px``
    (0: a uniform skin; else the skin darkens beyond this distance from the
    principal point over this width, as the lit dome ends), ``halo_level``
    (soft glow around each pin),
    ``edge_px`` (blur of the pin's rim), ``noise_std``, ``gradient_max``
    (largest relative lighting slope across the frame), ``vignetting``
    (relative darkening at the frame corners), ``gain_range`` (global
    brightness factor range), ``size_jitter`` and ``brightness_jitter``
    (relative per-marker spreads).
    """

    tip_radius_mm: float = _static(20.0)
    marker_layout: str = _static("hex")
    n_rings: int = _static(6)
    marker_max_polar_deg: float = _static(64.0)
    ring_phase_deg: float = _static(0.0)
    pin_length_mm: float = _static(2.5)
    pin_radius_mm: float = _static(0.75)
    skin_grid: int = _static(41)
    skin_half_extent_mm: float = _static(26.0)
    trace_iters: int = _static(6)
    max_indent_mm: float = _static(10.0)
    conform_sigma_mm: float = _static(1.5)
    bulge_sigma_mm: float = _static(3.0)
    bulge_gain_mm: float = _static(2.0)
    indent_axial: float = _static(0.0)
    shear_limit_mm: float = _static(1.0)
    twist_limit_deg: float = _static(3.0)
    stick_sigma_mm: float = _static(2.0)
    stick_gain: float = _static(2.0)
    width_px: int = _static(640)
    height_px: int = _static(480)
    camera_offset_mm: float = _static(15.0)
    focal_px: float = _static(235.0)
    principal_offset_px: tuple[float, float] = _static((0.0, 0.0))
    camera_roll_deg: float = _static(0.0)
    window_px: int = _static(25)
    marker_level: float = _static(235.0)
    background_level: float = _static(30.0)
    background_radius_px: float = _static(0.0)
    background_edge_px: float = _static(10.0)
    halo_level: float = _static(25.0)
    edge_px: float = _static(0.8)
    noise_std: float = _static(6.0)
    gradient_max: float = _static(0.25)
    vignetting: float = _static(0.35)
    gain_range: tuple[float, float] = _static((0.8, 1.05))
    size_jitter: float = _static(0.08)
    brightness_jitter: float = _static(0.08)

    def __post_init__(self):
        def need(ok, field, allowed):
            if not ok:
                raise ValueError(f"RenderConfig.{field}={getattr(self, field)!r}: must be {allowed}")

        need(self.tip_radius_mm > 0, "tip_radius_mm", "> 0")
        need(self.marker_layout in layout.LAYOUTS, "marker_layout", f"one of {layout.LAYOUTS}")
        need(len(self.principal_offset_px) == 2, "principal_offset_px", "(col, row) px")
        need(isinstance(self.n_rings, int) and self.n_rings >= 1, "n_rings", "an int >= 1")
        need(0 < self.marker_max_polar_deg < 90, "marker_max_polar_deg", "in (0, 90) deg")
        need(self.pin_length_mm >= 0, "pin_length_mm", ">= 0")
        need(self.pin_radius_mm > 0, "pin_radius_mm", "> 0")
        need(isinstance(self.skin_grid, int) and self.skin_grid >= 8, "skin_grid", "an int >= 8")
        need(self.skin_half_extent_mm > 0, "skin_half_extent_mm", "> 0")
        need(isinstance(self.trace_iters, int) and self.trace_iters >= 1, "trace_iters", "an int >= 1")
        for f in (
            "max_indent_mm",
            "conform_sigma_mm",
            "bulge_sigma_mm",
            "shear_limit_mm",
            "twist_limit_deg",
            "stick_sigma_mm",
            "stick_gain",
            "camera_offset_mm",
            "focal_px",
            "edge_px",
            "background_edge_px",
        ):
            need(getattr(self, f) > 0, f, "> 0")
        need(isinstance(self.width_px, int) and self.width_px > 0, "width_px", "an int > 0")
        need(isinstance(self.height_px, int) and self.height_px > 0, "height_px", "an int > 0")
        need(
            isinstance(self.window_px, int) and self.window_px >= 3 and self.window_px % 2 == 1,
            "window_px",
            "an odd int >= 3",
        )
        for f in (
            "noise_std",
            "gradient_max",
            "vignetting",
            "size_jitter",
            "brightness_jitter",
            "bulge_gain_mm",
            "halo_level",
            "background_radius_px",
        ):
            need(getattr(self, f) >= 0, f, ">= 0")
        need(self.vignetting < 1, "vignetting", "in [0, 1)")
        need(0 <= self.indent_axial <= 1, "indent_axial", "in [0, 1]")
        need(
            len(self.gain_range) == 2 and 0 < self.gain_range[0] <= self.gain_range[1],
            "gain_range",
            "(lo, hi) with 0 < lo <= hi",
        )

    @property
    def n_markers(self) -> int:
        """``1 + 3 n (n + 1)`` markers for ``n`` rings (127 for 6, 331 for 10)."""
        return layout.n_markers(self.n_rings)

    @property
    def marker_pitch_mm(self) -> float:
        """Arc distance between neighbouring markers (hex) or rings (rings) on the skin."""
        return self.tip_radius_mm * math.radians(self.marker_max_polar_deg) / self.n_rings


@struct.dataclass
class Skin:
    """The skin's response (mm, deg), traced: the fields of :class:`RenderConfig` of the same names.

    ``pin_length_mm`` here only tilts the pins with the skin (the rest layout and camera stay the
    config's); the others scale and spread the indentation, gel push, stick and slip.
    """

    conform_sigma_mm: jax.Array
    bulge_sigma_mm: jax.Array
    bulge_gain_mm: jax.Array
    indent_axial: jax.Array
    shear_limit_mm: jax.Array
    twist_limit_deg: jax.Array
    stick_sigma_mm: jax.Array
    stick_gain: jax.Array
    pin_length_mm: jax.Array

    @classmethod
    def of(cls, cfg: RenderConfig) -> Skin:
        """The config's own skin response as float32 arrays."""
        return cls(**{f: jnp.float32(getattr(cfg, f)) for f in cls.__dataclass_fields__})

    def scaled(self, stiffness) -> Skin:
        """A skin ``stiffness`` times as stiff: the gel push, the stick-slip limits and the stick share shrink."""
        k = jnp.asarray(stiffness, jnp.float32)
        return self.replace(
            bulge_gain_mm=self.bulge_gain_mm / k,
            shear_limit_mm=self.shear_limit_mm / k,
            twist_limit_deg=self.twist_limit_deg / k,
            stick_gain=self.stick_gain / k,
        )
