"""Marker centres in binary tactile images and their displacement from rest (NumPy + OpenCV).

Used to fit a sensor profile to real images and to compare rendered frames with real ones:

- :func:`detect`: centroids and areas of the marker blobs of a binary image (connected components,
  filtered by area, box size and fill, so edge clutter and 1-pixel speckle are dropped).
- :func:`register`: non-rigid coherent point drift (Myronenko and Song, 2010) of the rest layout onto
  the detected centres. Under a deep press markers move by more than half a pitch, where a plain
  nearest-neighbour match picks the neighbouring marker; the drift moves all markers together (a
  Gaussian-smooth field), so each rest marker finds its own blob.
- :func:`track`: rest layout -> per-marker position in the image (NaN where no blob is close).
"""

from __future__ import annotations

import cv2
import numpy as np
from scipy.spatial import cKDTree


def detect(binary: np.ndarray, min_area: float = 30.0, max_area: float = 600.0, min_fill: float = 0.45):
    """Marker centroids ``(N, 2)`` (x = column, y = row, px) and areas ``(N,)`` of a binary uint8 image.

    A blob is a marker if its area is in ``[min_area, max_area]`` px and it fills at least ``min_fill``
    of its bounding box (markers are round; edge clutter is long and thin).
    """
    img = np.asarray(binary)
    if img.ndim != 2:
        raise ValueError(f"markers.detect: image of shape {img.shape}: must be 2-D (a binary image)")
    img = (img > (127 if img.dtype == np.uint8 else 0.5)).astype(np.uint8)
    _, _, stats, cent = cv2.connectedComponentsWithStats(img, connectivity=8)
    stats, cent = stats[1:], cent[1:]
    area, w, h = stats[:, 4].astype(float), stats[:, 2], stats[:, 3]
    ok = (area >= min_area) & (area <= max_area) & (area >= min_fill * w * h)
    return cent[ok], area[ok]


def _gauss(a, b, beta):
    d2 = ((a[:, None, :] - b[None, :, :]) ** 2).sum(-1)
    return np.exp(-0.5 * d2 / beta**2)


def register(
    rest: np.ndarray,
    points: np.ndarray,
    beta: float,
    lam: float = 2.0,
    outlier: float = 0.1,
    iters: int = 100,
    tol: float = 1e-4,
    sigma0: float | None = None,
) -> np.ndarray:
    """Non-rigid coherent point drift: positions ``(M, 2)`` of the ``rest`` points moved onto ``points (N, 2)``.

    ``beta`` (px): width of the Gaussian that couples the motion of neighbouring markers; ``lam``:
    smoothness weight; ``outlier``: share of ``points`` that belong to no rest point; ``sigma0`` (px):
    starting spread of the match (None: from all pairs, CPD's default). EM iterations until the
    variance changes by less than ``tol`` relative.
    """
    # In units of the rest layout's spread (CPD's ``lam`` and variances are scale-free there).
    centre = np.asarray(rest, np.float64).mean(0)
    scale = np.asarray(rest, np.float64).std()
    Y = (np.asarray(rest, np.float64) - centre) / scale
    X = (np.asarray(points, np.float64) - centre) / scale
    M, N, D = len(Y), len(X), 2
    G = _gauss(Y, Y, beta / scale)
    W = np.zeros_like(Y)
    T = Y.copy()
    sigma2 = ((X[None] - Y[:, None]) ** 2).sum() / (D * M * N) if sigma0 is None else (sigma0 / scale) ** 2
    for _ in range(iters):
        d2 = ((X[None, :, :] - T[:, None, :]) ** 2).sum(-1)
        P = np.exp(-0.5 * d2 / sigma2)
        c = (2 * np.pi * sigma2) ** (D / 2) * outlier / (1 - outlier) * M / N
        P = P / (P.sum(0, keepdims=True) + c)
        P1, Np = P.sum(1), P.sum()
        PX = P @ X
        W = np.linalg.solve(P1[:, None] * G + lam * sigma2 * np.eye(M), PX - P1[:, None] * Y)
        T = Y + G @ W
        new = (np.sum(P.sum(0) * (X**2).sum(1)) - 2 * np.sum(PX * T) + np.sum(P1 * (T**2).sum(1))) / (Np * D)
        new = max(new, 1e-6)
        done = abs(sigma2 - new) < tol * sigma2
        sigma2 = new
        if done:
            break
    return T * scale + centre


def track(rest: np.ndarray, binary: np.ndarray, pitch_px: float, max_dist: float = 0.4, **detect_kw) -> np.ndarray:
    """Image position ``(M, 2)`` of each rest marker in ``binary`` (NaN where none is within ``max_dist`` pitches).

    The rest layout is registered onto the detected blobs (:func:`register`, coupling over two pitches),
    then each moved rest marker takes the nearest blob; a blob claimed by two markers goes to the nearer.
    """
    pts, _ = detect(binary, **detect_kw)
    out = np.full((len(rest), 2), np.nan)
    if len(pts) < 3:
        return out
    moved = register(rest, pts, beta=2.0 * pitch_px, sigma0=pitch_px)
    d, j = cKDTree(pts).query(moved)
    order = np.argsort(d)
    taken = set()
    for m in order:
        if d[m] > max_dist * pitch_px or j[m] in taken:
            continue
        taken.add(j[m])
        out[m] = pts[j[m]]
    return out
