"""Marker layouts on the TacTip skin and the skin's embedding on the hemisphere (NumPy, trace-time constants).

Skin points are addressed by arc coordinates ``(u, v)`` (mm): the azimuthal-equidistant map from the
pole, i.e. the point at arc length ``rho = |(u, v)|`` from the pole along the azimuth ``atan2(v, u)``.
Two layouts, both ``1 + 3 n (n + 1)`` markers for ``n`` rings:

- ``"hex"``: a hexagonal lattice of ``n`` rings (the paper's 127-pin TacTip for ``n = 6``), one lattice
  direction along +x, its outer corners at the largest polar angle;
- ``"rings"``: concentric circles of equal polar spacing, ring ``k`` holding ``6 k`` markers equally
  spaced in azimuth from ``phase_deg`` (the 331-pin TacTip of the public shear data set for ``n = 10``).
"""

from __future__ import annotations

import math

import numpy as np

LAYOUTS = ("hex", "rings")


def n_markers(n_rings: int) -> int:
    """``1 + 3 n (n + 1)`` markers for ``n`` rings (127 for 6, 331 for 10), in either layout."""
    return 1 + 3 * n_rings * (n_rings + 1)


def hex_lattice(n_rings: int) -> np.ndarray:
    """Points of a unit-pitch hexagonal lattice within ``n_rings`` rings, ``(1 + 3n(n+1), 2)``.

    One lattice direction is along +x (sensor "up"), ring by ring from the centre.
    """
    pts = []
    for ring in range(n_rings + 1):
        for q in range(-n_rings, n_rings + 1):
            for r in range(-n_rings, n_rings + 1):
                if max(abs(q), abs(r), abs(q + r)) == ring:
                    pts.append((q + 0.5 * r, r * math.sqrt(3.0) / 2.0))
    return np.asarray(pts, np.float64)


def ring_lattice(n_rings: int, phase_deg: float = 0.0) -> np.ndarray:
    """Unit-spaced concentric rings ``(1 + 3n(n+1), 2)``: ring ``k`` at radius ``k`` with ``6 k`` points.

    Each ring's first point sits at the azimuth ``phase_deg`` (from +x towards +y), so the rings line up
    along six spokes.
    """
    pts = [(0.0, 0.0)]
    for k in range(1, n_rings + 1):
        ang = math.radians(phase_deg) + 2.0 * math.pi * np.arange(6 * k) / (6 * k)
        pts.extend(zip(k * np.cos(ang), k * np.sin(ang), strict=True))
    return np.asarray(pts, np.float64)


def rest_uv(
    layout: str, n_rings: int, max_polar_deg: float, tip_radius_mm: float, phase_deg: float = 0.0
) -> np.ndarray:
    """Marker rest positions in skin arc coordinates ``(n_markers, 2)`` (mm).

    ``max_polar_deg``: polar angle of the outermost markers (the hex layout's corners, the outer ring).
    """
    pitch = tip_radius_mm * math.radians(max_polar_deg) / n_rings
    if layout == "hex":
        return hex_lattice(n_rings) * pitch
    if layout == "rings":
        return ring_lattice(n_rings, phase_deg) * pitch
    raise ValueError(f"marker layout {layout!r}: must be one of {LAYOUTS}")


def embed(uv: np.ndarray, R: float):
    """Skin points ``X``, unit normals and tangents ``dX/du, dX/dv`` for arc coordinates ``uv (..., 2)``."""
    u, v = uv[..., 0], uv[..., 1]
    rho = np.hypot(u, v)
    th = rho / R
    phi = np.arctan2(v, u)
    s = np.sinc(th / np.pi)  # sin(th) / th, = R sin(th) / rho
    X = np.stack([u * s, v * s, R * np.cos(th)], -1)
    n = X / R
    e_th = np.stack([np.cos(th) * np.cos(phi), np.cos(th) * np.sin(phi), -np.sin(th)], -1)
    e_ph = np.stack([-np.sin(phi), np.cos(phi), np.zeros_like(phi)], -1)
    c, sn = np.cos(phi)[..., None], np.sin(phi)[..., None]
    Tu = c * e_th - sn * s[..., None] * e_ph
    Tv = sn * e_th + c * s[..., None] * e_ph
    return X, n, Tu, Tv
