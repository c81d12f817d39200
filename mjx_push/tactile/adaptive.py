"""The public shear data set's preprocessing: crop, adaptive mean threshold, circular mask, area resize.

The data set (``dexterousrobot/tactile_data_shear``) stores each camera frame as a binary image made by
``processed_image_params.json``: grayscale, crop to ``bbox``, ``cv2.adaptiveThreshold`` (mean of a
``block`` x ``block`` window, offset ``C``), then everything outside a circle of ``circle_mask_radius``
px about the crop's centre set to 0. The network input is that binary image area-resized to
``size x size`` and scaled to [0, 1].

:func:`binary_cv` / :func:`process_cv` do it with OpenCV (real frames), :func:`binary_jax` /
:func:`process_jax` in JAX (rendered frames, jit/vmap; the threshold offset may be traced, for
domain randomisation). The binary images agree pixel for pixel with OpenCV's: the window sums are
integers, the rounded mean is exact in float32 (a tie ``k + 1/2`` needs ``block**2`` even), and the
test is OpenCV's own, ``pixel - round(mean) > -ceil(C)``, with edges replicated inside the crop.
"""

from __future__ import annotations

import cv2
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_push.tactile import preprocess as pre


def _static(default):
    return struct.field(pytree_node=False, default=default)


@struct.dataclass
class AdaptiveParams:
    """The data set's preprocessing (static pytree metadata).

    ``bbox`` ``(x0, y0, x1, y1)``: crop of the camera frame (half-open); ``block`` (odd) and ``offset``:
    the adaptive threshold's window and offset (a pixel is 1 if it exceeds the window mean by more than
    ``-offset``); ``mask_radius`` (px, 0: none): circle kept about the crop's centre
    ``(w // 2, h // 2)``; ``size``: network input side; ``frame_size`` ``(width, height)``.
    """

    bbox: tuple[int, int, int, int] = _static((105, 20, 550, 460))
    block: int = _static(61)
    offset: float = _static(5.0)
    mask_radius: int = _static(230)
    size: int = _static(128)
    frame_size: tuple[int, int] = _static((640, 480))

    def __post_init__(self):
        W, H = self.frame_size
        if len(self.bbox) != 4 or not all(isinstance(v, int) for v in self.bbox):
            raise ValueError(f"AdaptiveParams.bbox={self.bbox!r}: must be 4 ints (x0, y0, x1, y1)")
        x0, y0, x1, y1 = self.bbox
        if not (0 <= x0 < x1 <= W and 0 <= y0 < y1 <= H):
            raise ValueError(
                f"AdaptiveParams.bbox={self.bbox!r}: must satisfy 0 <= x0 < x1 <= {W} and "
                f"0 <= y0 < y1 <= {H} (inside the frame_size={self.frame_size!r} frame)"
            )
        if not (isinstance(self.block, int) and self.block >= 3 and self.block % 2 == 1):
            raise ValueError(f"AdaptiveParams.block={self.block!r}: must be an odd int >= 3")
        if not (isinstance(self.mask_radius, int) and self.mask_radius >= 0):
            raise ValueError(f"AdaptiveParams.mask_radius={self.mask_radius!r}: must be an int >= 0 (0: no mask)")
        if not (isinstance(self.size, int) and 1 <= self.size <= min(x1 - x0, y1 - y0)):
            raise ValueError(
                f"AdaptiveParams.size={self.size!r}: must be an int in [1, {min(x1 - x0, y1 - y0)}] "
                "(area resize only shrinks)"
            )

    @property
    def crop_shape(self) -> tuple[int, int]:
        """``(height, width)`` of the binary image."""
        x0, y0, x1, y1 = self.bbox
        return y1 - y0, x1 - x0

    def to_dict(self) -> dict:
        return {
            "bbox": list(self.bbox),
            "block": self.block,
            "offset": float(self.offset),
            "mask_radius": self.mask_radius,
            "size": self.size,
            "frame_size": list(self.frame_size),
        }

    @classmethod
    def from_dict(cls, d: dict) -> AdaptiveParams:
        return cls(
            bbox=tuple(int(v) for v in d["bbox"]),
            block=int(d["block"]),
            offset=float(d["offset"]),
            mask_radius=int(d["mask_radius"]),
            size=int(d["size"]),
            frame_size=tuple(int(v) for v in d["frame_size"]),
        )

    @classmethod
    def from_dataset_json(cls, d: dict, size: int = 128, frame_size=(640, 480)) -> AdaptiveParams:
        """From a data set's ``processed_image_params.json`` (``bbox``, ``thresh`` = [block, C], mask radius)."""
        for key in ("bbox", "thresh"):
            if key not in d:
                raise ValueError(f"processed image params: no {key!r} (keys: {sorted(d)})")
        block, offset = d["thresh"]
        return cls(
            bbox=tuple(int(v) for v in d["bbox"]),
            block=int(block),
            offset=float(offset),
            mask_radius=int(d.get("circle_mask_radius") or 0),
            size=size,
            frame_size=tuple(frame_size),
        )


def circle_mask(shape: tuple[int, int], radius: int) -> np.ndarray:
    """``(h, w)`` bool: inside the filled circle of ``radius`` about ``(w // 2, h // 2)`` as ``cv2.circle`` draws it."""
    h, w = shape
    if radius <= 0:
        return np.ones((h, w), bool)
    img = np.zeros((h, w), np.uint8)
    cv2.circle(img, (w // 2, h // 2), int(radius), 1, -1)
    return img.astype(bool)


def _gray_np(frame: np.ndarray) -> np.ndarray:
    frame = np.asarray(frame)
    if frame.dtype != np.uint8:
        raise ValueError(f"frame dtype {frame.dtype}: must be uint8 (a camera frame)")
    return pre.bgr_to_gray_np(frame) if frame.ndim == 3 else frame


def _check_frame(shape, p: AdaptiveParams):
    W, H = p.frame_size
    if len(shape) not in (2, 3) or tuple(shape[:2]) != (H, W) or (len(shape) == 3 and shape[2] != 3):
        raise ValueError(
            f"frame shape {tuple(shape)}: must be ({H}, {W}) gray or ({H}, {W}, 3) BGR "
            f"(AdaptiveParams.frame_size={p.frame_size!r})"
        )


def binary_cv(frame: np.ndarray, p: AdaptiveParams = AdaptiveParams()) -> np.ndarray:
    """OpenCV: camera frame (uint8 gray or BGR) -> the data set's binary image, uint8 0/255 ``crop_shape``."""
    _check_frame(np.shape(frame), p)
    gray = _gray_np(frame)
    x0, y0, x1, y1 = p.bbox
    crop = np.ascontiguousarray(gray[y0:y1, x0:x1])
    out = cv2.adaptiveThreshold(crop, 255, cv2.ADAPTIVE_THRESH_MEAN_C, cv2.THRESH_BINARY, p.block, float(p.offset))
    out[~circle_mask(out.shape, p.mask_radius)] = 0
    return out


def to_network_cv(binary: np.ndarray, size: int) -> np.ndarray:
    """A binary image (uint8 0/255 or bool) -> the network input ``(size, size)`` float32 in [0, 1] (INTER_AREA)."""
    unit = (np.asarray(binary) > 0).astype(np.float32)
    return cv2.resize(unit, (size, size), interpolation=cv2.INTER_AREA)


def process_cv(frame: np.ndarray, p: AdaptiveParams = AdaptiveParams()) -> np.ndarray:
    """OpenCV: camera frame -> network input ``(size, size)`` float32 in [0, 1]."""
    return to_network_cv(binary_cv(frame, p), p.size)


def binary_jax(frame, p: AdaptiveParams = AdaptiveParams(), offset=None):
    """JAX: uint8 gray frame(s) ``(..., H, W)`` -> binary image(s) ``(..., h, w)`` float32 0/1.

    ``offset``: the threshold offset (may be traced, e.g. randomised per image); default ``p.offset``.
    """
    frame = jnp.asarray(frame)
    _check_frame(frame.shape[-2:], p)
    x0, y0, x1, y1 = p.bbox
    crop = frame[..., y0:y1, x0:x1].astype(jnp.int32)
    r = p.block // 2
    lead = crop.ndim - 2
    padded = jnp.pad(crop, [(0, 0)] * lead + [(r, r), (r, r)], mode="edge")
    S = jnp.cumsum(jnp.cumsum(padded, -1), -2)
    S = jnp.pad(S, [(0, 0)] * lead + [(1, 0), (1, 0)])
    h, w = p.crop_shape
    b = p.block
    box = S[..., b : b + h, b : b + w] - S[..., :h, b : b + w] - S[..., b : b + h, :w] + S[..., :h, :w]
    mean = jnp.round(box.astype(jnp.float32) / float(b * b)).astype(jnp.int32)
    off = p.offset if offset is None else offset
    keep = (crop - mean) > -jnp.ceil(jnp.asarray(off, jnp.float32)).astype(jnp.int32)
    keep = keep & jnp.asarray(circle_mask((h, w), p.mask_radius))
    return keep.astype(jnp.float32)


def resize_jax(binary, size: int):
    """JAX area resize of ``(..., h, w)`` to ``(..., size, size)`` (OpenCV ``INTER_AREA``'s weights)."""
    h, w = binary.shape[-2:]
    Wy = jnp.asarray(pre.area_weights(h, size))
    Wx = jnp.asarray(pre.area_weights(w, size))
    return jnp.einsum("yi,...ij,xj->...yx", Wy, binary, Wx)


def process_jax(frame, p: AdaptiveParams = AdaptiveParams(), offset=None):
    """JAX: uint8 gray frame(s) -> network input(s) ``(..., size, size)`` float32 in [0, 1]."""
    return resize_jax(binary_jax(frame, p, offset), p.size)
