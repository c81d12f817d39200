"""Real TacTip data in the public shear data set's folder format, and a closed-loop replay of its images.

A split folder (``dexterousrobot/tactile_data_shear``'s ``data/<sensor>/surface_3d/<split>``) holds:

- ``targets.csv``: one row per image, ``sensor_image`` (file name) and the labels ``pose_z`` (mm),
  ``pose_Rx``, ``pose_Ry`` (deg) and, where present, ``shear_x``, ``shear_y`` (mm), ``shear_Rz`` (deg);
- ``processed_images/``: the binary images (uint8 0/255, all ``bbox``-sized);
- ``processed_image_params.json`` (``process_image_params.json`` in one of the data set's folders): the
  crop ``bbox``, the adaptive threshold ``thresh`` and ``circle_mask_radius`` (:mod:`.adaptive`).

:func:`read_split` reads one into a :class:`RealSplit` (images area-resized to the network's input,
stored as ``round(255 * x)`` uint8 as the rendered sets are), failing with the file and row at the
first bad entry; :func:`read_labels` reads the labels alone. :func:`in_range` counts labels outside a
network's training range.
:func:`replay_factory` is a perception factory for the push trial that feeds the real image whose
label is nearest the simulated contact's to a CNN, in place of a rendered frame.
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import json
import os

import cv2
import jax
import jax.numpy as jnp
import numpy as np

from mjx_push.tactile import adaptive
from mjx_push.tactile import cnn as cnn_mod

#: Network output -> targets.csv column (the data set's pose labels).
LABEL_COLUMNS = {"z_mm": "pose_z", "alpha_deg": "pose_Rx", "beta_deg": "pose_Ry"}
#: The shear labels, read where present (not predicted by the pose network).
SHEAR_COLUMNS = ("shear_x", "shear_y", "shear_Rz")
#: The params file's names in the data set (one folder has the second).
PARAMS_FILES = ("processed_image_params.json", "process_image_params.json")
#: Split name -> folder names tried under a sensor's folder.
SPLIT_DIRS = {"train": ("train", "train_data"), "val": ("val", "val_data"), "test": ("test", "test_data")}
IMAGES_DIR = "processed_images"


class RealDataError(ValueError):
    """A folder that does not match the data set's format; the message names the file (and row)."""


@dataclasses.dataclass(frozen=True)
class RealSplit:
    """One split: ``images`` uint8 ``(N, size, size)``, ``labels`` ``(N, 3)`` (z mm, Rx, Ry deg),
    ``shear`` ``(N, 3)`` (x, y mm, Rz deg; NaN where the folder has none), ``names`` (image files)."""

    folder: str
    names: tuple[str, ...]
    labels: np.ndarray
    shear: np.ndarray
    images: np.ndarray
    params: adaptive.AdaptiveParams

    def as_training_set(self) -> dict:
        """``{"images", "labels"}`` as ``train.fit`` and ``train.evaluate`` take them."""
        return {"images": self.images, "labels": self.labels.astype(np.float32)}


def split_folder(path: str, split: str | None = None) -> str:
    """The folder holding ``targets.csv``: ``path`` itself, or its ``split`` (``train``/``val``/``test``)."""
    path = os.path.abspath(path)
    if split is None:
        if not os.path.isdir(path):
            raise RealDataError(f"{path}: no such folder")
        return path
    if split not in SPLIT_DIRS:
        raise RealDataError(f"split {split!r}: must be one of {sorted(SPLIT_DIRS)}")
    if os.path.basename(path.rstrip(os.sep)) in SPLIT_DIRS[split] and os.path.isdir(path):
        return path
    for name in SPLIT_DIRS[split]:
        if os.path.isdir(os.path.join(path, name)):
            return os.path.join(path, name)
    raise RealDataError(f"{path}: no {' or '.join(SPLIT_DIRS[split])} folder for split {split!r}")


def read_params(folder: str, size: int = 128) -> adaptive.AdaptiveParams:
    """The folder's preprocessing (``processed_image_params.json``) as :class:`~.adaptive.AdaptiveParams`."""
    for name in PARAMS_FILES:
        path = os.path.join(folder, name)
        if os.path.exists(path):
            try:
                with open(path) as f:
                    d = json.load(f)
                x0, y0, x1, y1 = (int(v) for v in d["bbox"])
                return adaptive.AdaptiveParams.from_dataset_json(d, size, frame_size=(max(x1, size), max(y1, size)))
            except (ValueError, KeyError, TypeError) as e:
                raise RealDataError(f"{path}: {e}") from e
    raise RealDataError(f"{folder}: no {' or '.join(PARAMS_FILES)}")


def read_targets(folder: str):
    """``(names, labels (N, 3), shear (N, 3))`` from ``targets.csv``; the error names the row (1 = first data row)."""
    path = os.path.join(folder, "targets.csv")
    if not os.path.exists(path):
        raise RealDataError(f"{path}: missing (every split folder holds a targets.csv)")
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        cols = reader.fieldnames or []
        need = ["sensor_image", *LABEL_COLUMNS.values()]
        missing = [c for c in need if c not in cols]
        if missing:
            raise RealDataError(f"{path}: no column {', '.join(missing)} (columns: {', '.join(cols)})")
        names, labels, shear = [], [], []
        for i, row in enumerate(reader, start=1):
            names.append(row["sensor_image"])
            labels.append([_number(row, c, path, i) for c in LABEL_COLUMNS.values()])
            shear.append([_number(row, c, path, i) if c in cols else np.nan for c in SHEAR_COLUMNS])
    if not names:
        raise RealDataError(f"{path}: no rows")
    return tuple(names), np.asarray(labels, np.float64), np.asarray(shear, np.float64)


def _number(row: dict, col: str, path: str, i: int) -> float:
    try:
        v = float(row[col])
    except (TypeError, ValueError):
        raise RealDataError(f"{path} row {i}: {col}={row[col]!r} is not a number") from None
    if not np.isfinite(v):
        raise RealDataError(f"{path} row {i}: {col}={row[col]!r} is not finite")
    return v


def load_image(folder: str, name: str, row: int, shape: tuple[int, int]) -> np.ndarray:
    """One binary image of the split, checked: present, ``shape`` ``(h, w)`` (from the bbox), only 0 and 255."""
    path = os.path.join(folder, IMAGES_DIR, name)
    img = cv2.imread(path, cv2.IMREAD_UNCHANGED) if os.path.exists(path) else None
    where = f"{path} (targets.csv row {row})"
    if img is None:
        raise RealDataError(f"{where}: missing or not an image")
    if img.ndim != 2 or img.shape != tuple(shape):
        raise RealDataError(
            f"{where}: {'x'.join(map(str, img.shape))}, expected {shape[0]}x{shape[1]} (the bbox of the params JSON)"
        )
    if img.dtype != np.uint8 or not np.isin(img, (0, 255)).all():
        raise RealDataError(f"{where}: not a binary image (uint8 0/255), as processed_images holds")
    return img


def read_split(path: str, split: str | None = None, size: int = 128, cache_dir: str | None = None) -> RealSplit:
    """Read a split folder (``path`` itself, or ``path/<split>``); images resized to ``size x size``.

    ``cache_dir``: keep the resized images there as ``.npz`` (keyed by folder, size and the
    targets.csv's mtime) and read them back on the next call.
    """
    folder = split_folder(path, split)
    params = read_params(folder, size)
    names, labels, shear = read_targets(folder)
    cache = _cache_path(cache_dir, folder, size) if cache_dir else None
    if cache and os.path.exists(cache):
        with np.load(cache) as z:
            images = z["images"]
    else:
        images = np.empty((len(names), size, size), np.uint8)
        for i, name in enumerate(names):
            img = load_image(folder, name, i + 1, params.crop_shape)
            images[i] = np.round(255.0 * adaptive.to_network_cv(img, size)).astype(np.uint8)
        if cache:
            os.makedirs(cache_dir, exist_ok=True)
            np.savez(cache + ".tmp.npz", images=images)
            os.replace(cache + ".tmp.npz", cache)
    return RealSplit(folder, names, labels, shear, images, params)


def read_labels(path: str, split: str | None = None) -> RealSplit:
    """A split's labels and params without its images (``images`` empty; load them with :func:`load_image`)."""
    folder = split_folder(path, split)
    names, labels, shear = read_targets(folder)
    return RealSplit(folder, names, labels, shear, np.zeros((0,), np.uint8), read_params(folder))


def _cache_path(cache_dir: str, folder: str, size: int) -> str:
    mtime = os.path.getmtime(os.path.join(folder, "targets.csv"))
    key = hashlib.sha1(f"{folder}|{size}|{mtime}".encode()).hexdigest()[:12]
    tail = "_".join(folder.rstrip(os.sep).split(os.sep)[-3:])
    return os.path.join(cache_dir, f"{tail}_{size}_{key}.npz")


def in_range(labels: np.ndarray, label_range: dict) -> tuple[np.ndarray, dict]:
    """Which rows lie inside a network's training range, and how many fall outside per output.

    ``label_range``: ``{output: [lo, hi]}`` for ``cnn.OUTPUT_NAMES`` and optionally ``tilt_deg`` (largest
    ``hypot(alpha, beta)``). Returns ``(inside (N,) bool, {output: count outside})``.
    """
    labels = np.asarray(labels, np.float64)
    inside = np.ones(len(labels), bool)
    outside = {}
    for j, name in enumerate(cnn_mod.OUTPUT_NAMES):
        lo, hi = label_range[name]
        bad = (labels[:, j] < lo) | (labels[:, j] > hi)
        outside[name] = int(bad.sum())
        inside &= ~bad
    if "tilt_deg" in label_range:
        bad = np.hypot(labels[:, 1], labels[:, 2]) > label_range["tilt_deg"]
        outside["tilt_deg"] = int(bad.sum())
        inside &= ~bad
    return inside, outside


#: Nearest-label distance units for the replay: 1 mm of depth weighs as much as this many degrees of tilt.
REPLAY_DEG_PER_MM = 5.0


def nearest_rows(labels, query, k: int = 1):
    """Indices ``(k,)`` of the ``k`` rows of ``labels (N, 3)`` nearest ``query (3,)`` (z mm, Rx, Ry deg).

    Depth and tilt are compared in the same units: ``REPLAY_DEG_PER_MM`` degrees per mm.
    """
    w = jnp.asarray([REPLAY_DEG_PER_MM, 1.0, 1.0], jnp.float32)
    d2 = jnp.sum(((jnp.asarray(labels, jnp.float32) - query) * w) ** 2, -1)
    return jax.lax.top_k(-d2, k)[1]


def replay_factory(graphdef, profile, k: int = 1):
    """A perception factory (``trial.make_batch_fn``'s ``perceive_factory``) that shows the CNN real images.

    ``extra = (state, images uint8 (N, S, S), labels (N, 3))``: the CNN's weights and a real split
    (:meth:`RealSplit` ``.images`` / ``.labels``). Each move turns the true contact into the data set's
    label (``profile.to_label``), takes one of the ``k`` real images whose labels are nearest
    (:func:`nearest_rows`; which one, from the move's key), runs the CNN on it and turns its output
    back into a contact (``profile.to_contact``). No rendered frame is made.
    """
    if not (isinstance(k, int) and k >= 1):
        raise ValueError(f"replay k={k!r}: must be an int >= 1 (nearest images to choose from)")

    def factory(extra, params, prisms):
        del params, prisms
        state, images, labels = extra

        def perceive(contact_true, T_BS, T_BO, key):
            del T_BS, T_BO
            query = profile.to_label(contact_true[2:5].astype(jnp.float32))
            rows = nearest_rows(labels, query, k)
            row = rows[jax.random.randint(key, (), 0, k)]
            zab = profile.to_contact(cnn_mod.predict(graphdef, state, images[row].astype(jnp.float32) / 255.0))
            zero = jnp.zeros((), contact_true.dtype)
            return jnp.stack([zero, zero, zab[0], zab[1], zab[2], zero]).astype(contact_true.dtype)

        return perceive

    return factory
