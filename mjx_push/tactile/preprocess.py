"""The paper's TacTip preprocessing (Section III.D), in OpenCV and in JAX with the same result.

``frame (H, W, 3) BGR or (H, W) gray, uint8`` -> grayscale -> crop
``[y0:y1, x0:x1]`` -> binary threshold (``pixel > floor(threshold)`` -> 1,
else 0, as ``cv2.threshold(..., THRESH_BINARY)`` does on uint8) -> area
resize to ``size x size`` -> float32 in ``[0, 1]``.

Why the two agree: the grayscale conversion is the ITU-R 601 weighting in
15-bit fixed point, ``(9798 R + 19235 G + 3735 B + 16384) >> 15``, done in
integers on both sides (it is bit-exact with ``cv2.cvtColor(BGR2GRAY)`` of
OpenCV 5; OpenCV 4 uses 14 bits and differs by at most one grey level, so
:func:`preprocess_cv` does not call ``cvtColor``, to be the same on every
OpenCV version); the threshold is an integer comparison; and the resize is OpenCV's
``INTER_AREA`` applied to the float32 0/1 image, i.e. a separable matrix of
pixel-overlap weights (a plain block mean when the crop is an integer
multiple of ``size``, as with the defaults). The only differences left are
float32 summation order, bounded by :data:`CV_JAX_ATOL`.

:func:`preprocess_cv` runs on real camera frames (hardware); :func:`preprocess_jax`
is jit/vmap-able for simulated frames.
"""

from __future__ import annotations

import math

import cv2
import jax.numpy as jnp
import numpy as np
from flax import struct

#: Largest |preprocess_cv - preprocess_jax| per pixel expected on any uint8 input
#: (float32 summation order of an area mean over up to ~100 pixels of 0/1 values).
CV_JAX_ATOL = 1e-5


@struct.dataclass
class PreprocessParams:
    """Preprocessing parameters (static pytree metadata).

    ``crop``: ``(x0, y0, x1, y1)`` pixels in the camera frame, half-open; the
    default is the central 384 x 384 square of a 640 x 480 frame, which holds
    all 127 simulated markers with a margin and is 3 x 128. ``threshold``:
    binary threshold on 0..255 gray (pixels strictly above ``floor(threshold)``
    become 1). ``size``: output side in pixels (the CNN input). ``frame_size``:
    expected ``(width, height)`` of the camera frame, checked at call time.
    """

    crop: tuple[int, int, int, int] = struct.field(pytree_node=False, default=(128, 48, 512, 432))
    threshold: float = struct.field(pytree_node=False, default=90.0)
    size: int = struct.field(pytree_node=False, default=128)
    frame_size: tuple[int, int] = struct.field(pytree_node=False, default=(640, 480))

    def __post_init__(self):
        if len(self.frame_size) != 2 or not all(isinstance(v, int) and v > 0 for v in self.frame_size):
            raise ValueError(f"PreprocessParams.frame_size={self.frame_size!r}: must be (width, height), positive ints")
        W, H = self.frame_size
        if len(self.crop) != 4 or not all(isinstance(v, int) for v in self.crop):
            raise ValueError(f"PreprocessParams.crop={self.crop!r}: must be 4 ints (x0, y0, x1, y1)")
        x0, y0, x1, y1 = self.crop
        if not (0 <= x0 < x1 <= W and 0 <= y0 < y1 <= H):
            raise ValueError(
                f"PreprocessParams.crop={self.crop!r}: must satisfy 0 <= x0 < x1 <= {W} and 0 <= y0 < y1 <= {H} "
                f"(inside the frame_size={self.frame_size!r} frame)"
            )
        if not (isinstance(self.size, int) and self.size >= 1):
            raise ValueError(f"PreprocessParams.size={self.size!r}: must be an int >= 1")
        if self.size > min(x1 - x0, y1 - y0):
            raise ValueError(
                f"PreprocessParams.size={self.size}: must not exceed the crop's smaller side "
                f"{min(x1 - x0, y1 - y0)} (area resize only shrinks)"
            )
        if not (0.0 <= float(self.threshold) <= 255.0):
            raise ValueError(f"PreprocessParams.threshold={self.threshold!r}: must be in [0, 255]")

    def to_dict(self) -> dict:
        return {
            "crop": list(self.crop),
            "threshold": float(self.threshold),
            "size": self.size,
            "frame_size": list(self.frame_size),
        }

    @classmethod
    def from_dict(cls, d: dict) -> PreprocessParams:
        return cls(
            crop=tuple(int(v) for v in d["crop"]),
            threshold=float(d["threshold"]),
            size=int(d["size"]),
            frame_size=tuple(int(v) for v in d["frame_size"]),
        )


def _check_frame(shape, params: PreprocessParams):
    W, H = params.frame_size
    if len(shape) not in (2, 3) or tuple(shape[:2]) != (H, W) or (len(shape) == 3 and shape[2] != 3):
        raise ValueError(
            f"frame shape {tuple(shape)}: must be ({H}, {W}) gray or ({H}, {W}, 3) BGR "
            f"(PreprocessParams.frame_size={params.frame_size!r})"
        )


def area_weights(n_in: int, n_out: int) -> np.ndarray:
    """OpenCV ``INTER_AREA`` downscaling weights ``(n_out, n_in)``: overlap of each input pixel with each output cell.

    Slivers under 1e-3 of a pixel are dropped, as OpenCV does.
    """
    scale = n_in / n_out
    Wm = np.zeros((n_out, n_in), np.float64)
    for d in range(n_out):
        f1 = d * scale
        f2 = min(f1 + scale, float(n_in))
        cell = f2 - f1
        for s in range(int(math.floor(f1)), min(int(math.ceil(f2)), n_in)):
            overlap = min(s + 1.0, f2) - max(float(s), f1)
            if overlap > 1e-3:
                Wm[d, s] = overlap / cell
    return Wm.astype(np.float32)


GRAY_WEIGHTS_BGR = (3735, 19235, 9798)  #: B, G, R weights, sum 2**15
GRAY_SHIFT = 15


def bgr_to_gray_np(frame: np.ndarray) -> np.ndarray:
    """uint8 BGR ``(H, W, 3)`` to gray ``(H, W)`` uint8 with :data:`GRAY_WEIGHTS_BGR` (as OpenCV 5's cvtColor)."""
    f = frame.astype(np.int32)
    b, g, r = GRAY_WEIGHTS_BGR
    return ((f[..., 0] * b + f[..., 1] * g + f[..., 2] * r + (1 << (GRAY_SHIFT - 1))) >> GRAY_SHIFT).astype(np.uint8)


def preprocess_cv(frame: np.ndarray, params: PreprocessParams = PreprocessParams()) -> np.ndarray:
    """OpenCV preprocessing of a camera frame (uint8 BGR or gray) to a ``(size, size)`` float32 image in [0, 1]."""
    frame = np.asarray(frame)
    _check_frame(frame.shape, params)
    if frame.dtype != np.uint8:
        raise ValueError(f"frame dtype {frame.dtype}: must be uint8 (a camera frame)")
    gray = bgr_to_gray_np(frame) if frame.ndim == 3 else frame
    x0, y0, x1, y1 = params.crop
    crop = np.ascontiguousarray(gray[y0:y1, x0:x1])
    _, binary = cv2.threshold(crop, float(params.threshold), 255, cv2.THRESH_BINARY)
    unit = binary.astype(np.float32) / np.float32(255.0)
    return cv2.resize(unit, (params.size, params.size), interpolation=cv2.INTER_AREA)


def preprocess_jax(frame, params: PreprocessParams = PreprocessParams()):
    """JAX preprocessing (jit/vmap-able) of a uint8 frame ``(..., H, W)`` gray or ``(..., H, W, 3)`` BGR.

    Returns ``(..., size, size)`` float32 in [0, 1], equal to :func:`preprocess_cv`
    within :data:`CV_JAX_ATOL`. Leading batch axes are allowed for gray frames
    ``(B, H, W)``; a trailing 3 is read as BGR.
    """
    frame = jnp.asarray(frame)
    W, H = params.frame_size
    bgr = frame.ndim >= 3 and frame.shape[-1] == 3 and frame.shape[-3:-1] == (H, W)
    _check_frame(frame.shape[-3:] if bgr else frame.shape[-2:], params)
    if bgr:
        f = frame.astype(jnp.int32)
        b, g, r = GRAY_WEIGHTS_BGR
        gray = (f[..., 0] * b + f[..., 1] * g + f[..., 2] * r + (1 << (GRAY_SHIFT - 1))) >> GRAY_SHIFT
    else:
        gray = frame.astype(jnp.int32)
    x0, y0, x1, y1 = params.crop
    crop = gray[..., y0:y1, x0:x1]
    binary = (crop > math.floor(float(params.threshold))).astype(jnp.float32)
    ny, nx = y1 - y0, x1 - x0
    s = params.size
    if ny % s == 0 and nx % s == 0:
        fy, fx = ny // s, nx // s
        blocks = binary.reshape(binary.shape[:-2] + (s, fy, s, fx))
        return blocks.mean(axis=(-3, -1))
    Wy = jnp.asarray(area_weights(ny, s))
    Wx = jnp.asarray(area_weights(nx, s))
    return jnp.einsum("yi,...ij,xj->...yx", Wy, binary, Wx)
