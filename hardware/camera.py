"""TacTip camera: a capture thread that always hands out the newest frame.

The TacTip's internal camera gives 640x480 colour frames at 30 fps (paper,
Section III.A). Frames queue up in the driver if nobody reads them, so a
reader that grabs "the next" frame after a robot move may get one taken
before the move ended. :class:`TacTipCamera` reads continuously in a thread
and keeps only the newest frame with its ``time.monotonic()`` timestamp;
:meth:`TacTipCamera.latest` waits for a frame not handed out before (and, if
asked, stamped after a given time) and raises :class:`FrameTimeout` otherwise.

:class:`CameraCalibration` is the YAML calibration file: device settings and
the preprocessing parameters (crop, threshold, size) that
``mjx_push.tactile.preprocess.PreprocessParams`` takes by keyword.
"""

from __future__ import annotations

import dataclasses
import math
import os
import threading
import time
import types
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from mjx_push.hardware.config import ConfigError, checked_number, load_yaml_config, save_yaml_config
from mjx_push.hardware.safety import FrameTimeout
from mjx_push.tactile.preprocess import PreprocessParams, preprocess_cv


class CameraError(RuntimeError):
    """The camera or video could not be opened or failed while reading."""


def _int(where: str, value: Any, lo: int, hi: int | None = None) -> int:
    ok = isinstance(value, (int, np.integer)) and not isinstance(value, bool)
    if not ok or value < lo or (hi is not None and value > hi):
        rng = f">= {lo}" + (f" and <= {hi}" if hi is not None else "")
        raise ConfigError(f"{where}: expected an integer {rng}, got {value!r}")
    return int(value)


@dataclass(frozen=True)
class CameraCalibration:
    """TacTip camera settings and tactile-image preprocessing parameters.

    ``device``: capture index (int) or video path (str). ``width``/``height``
    (px) and ``fps`` are requested from the driver (``fps`` ``None`` = driver
    default). ``exposure``: manual exposure in driver units (V4L2: 100 us
    steps), ``None`` = auto. ``crop``: ``(x0, y0, x1, y1)`` px in the full
    frame, ``0 <= x0 < x1 <= width``, ``0 <= y0 < y1 <= height``.
    ``threshold``: binarisation level in [0, 255]. ``size``: side of the
    square network input (px), at most the crop's smaller side.
    ``preprocess_extra``: further keyword arguments of ``PreprocessParams``.
    Crop and threshold default to ``PreprocessParams``'s (simulated-sensor)
    values; calibrate them on the real sensor.
    """

    device: int | str = 0
    width: int = 640
    height: int = 480
    fps: float | None = None
    exposure: float | None = None
    crop: tuple[int, int, int, int] = (128, 48, 512, 432)
    threshold: float = 90.0
    size: int = 128
    preprocess_extra: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self):
        dev = self.device
        if isinstance(dev, bool) or not (
            isinstance(dev, (int, np.integer)) and dev >= 0 or isinstance(dev, str) and dev.strip()
        ):
            raise ConfigError(f"camera.device: expected a capture index >= 0 or a video path, got {dev!r}")
        w = _int("camera.width", self.width, 1)
        h = _int("camera.height", self.height, 1)
        object.__setattr__(self, "width", w)
        object.__setattr__(self, "height", h)
        if self.fps is not None:
            object.__setattr__(self, "fps", checked_number("camera.fps", self.fps, lo=0.0, lo_open=True))
        if self.exposure is not None:
            object.__setattr__(self, "exposure", checked_number("camera.exposure", self.exposure))
        crop = self.crop
        if isinstance(crop, (str, Mapping)) or not hasattr(crop, "__len__") or len(crop) != 4:
            raise ConfigError(f"camera.crop: expected [x0, y0, x1, y1] (px), got {crop!r}")
        x0, y0, x1, y1 = (_int(f"camera.crop[{i}]", v, 0) for i, v in enumerate(crop))
        if not (x0 < x1 <= w and y0 < y1 <= h):
            raise ConfigError(
                f"camera.crop: expected 0 <= x0 < x1 <= width ({w}) and 0 <= y0 < y1 <= height ({h}), got {list(crop)}"
            )
        object.__setattr__(self, "crop", (x0, y0, x1, y1))
        object.__setattr__(self, "threshold", checked_number("camera.threshold", self.threshold, lo=0.0, hi=255.0))
        object.__setattr__(self, "size", _int("camera.size", self.size, 1, min(x1 - x0, y1 - y0)))
        if not isinstance(self.preprocess_extra, Mapping) or not all(isinstance(k, str) for k in self.preprocess_extra):
            raise ConfigError(
                f"camera.preprocess_extra: expected a mapping of keyword arguments, got {self.preprocess_extra!r}"
            )
        clash = sorted({"crop", "threshold", "size", "frame_size"} & set(self.preprocess_extra))
        if clash:
            raise ConfigError(f"camera.preprocess_extra: {clash} come from the calibration's own fields, not extras")
        object.__setattr__(self, "preprocess_extra", types.MappingProxyType(dict(self.preprocess_extra)))

    def preprocess_kwargs(self) -> dict:
        """Keyword arguments for ``PreprocessParams`` (``frame_size`` is ``(width, height)``)."""
        return {
            "crop": self.crop,
            "threshold": self.threshold,
            "size": self.size,
            "frame_size": (self.width, self.height),
            **self.preprocess_extra,
        }

    def to_preprocess_params(self):
        """``mjx_push.tactile.preprocess.PreprocessParams`` built from this calibration."""
        return PreprocessParams(**self.preprocess_kwargs())

    def to_dict(self) -> dict:
        """Plain-Python mapping, YAML-ready."""
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        out["crop"] = list(self.crop)
        out["preprocess_extra"] = dict(self.preprocess_extra)
        return out


def camera_calibration_from_dict(data: Mapping | None) -> CameraCalibration:
    """:class:`CameraCalibration` from a mapping; unknown keys are refused, missing ones take defaults."""
    data = {} if data is None else data
    if not isinstance(data, Mapping):
        raise ConfigError(f"camera: expected a mapping of fields, got {data!r}")
    names = [f.name for f in dataclasses.fields(CameraCalibration)]
    unknown = sorted(set(data) - set(names), key=str)
    if unknown:
        raise ConfigError(f"camera: unknown field(s) {unknown}; allowed: {names}")
    kwargs = dict(data)
    if kwargs.get("preprocess_extra") is None:
        kwargs.pop("preprocess_extra", None)
    return CameraCalibration(**kwargs)


def load_camera_calibration(path) -> CameraCalibration:
    """Read a camera calibration YAML (layout of ``hardware/configs/tactip_camera.yaml``)."""
    return load_yaml_config(path, camera_calibration_from_dict, "camera calibration")


def save_camera_calibration(cal: CameraCalibration, path) -> None:
    """Write ``cal`` as YAML (atomically)."""
    save_yaml_config(cal.to_dict(), path)


class TacTipCamera:
    """Newest-frame capture from a camera index or a video file.

    ``source``: capture index, device node (``/dev/videoN``) or video path. ``calibration``: device
    settings applied to a capture device, and the parameters of
    :meth:`processed`. Video files are played back in real time at
    ``playback_fps`` (default: the file's own rate, else 30) and, with
    ``loop``, restart at the end; without it, :meth:`latest` raises
    :class:`FrameTimeout` once the last frame has been handed out.
    """

    def __init__(
        self,
        source: int | str | os.PathLike,
        *,
        calibration: CameraCalibration | None = None,
        loop: bool = False,
        playback_fps: float | None = None,
    ):
        self.calibration = calibration
        if isinstance(source, (int, np.integer)):
            self._is_file = False
            self._cap = cv2.VideoCapture(int(source))
        else:
            path = Path(source)
            self._is_file = not path.is_char_device()  # /dev/videoN opens as a device
            if self._is_file and not path.is_file():
                raise CameraError(f"video file not found: {path}")
            self._cap = cv2.VideoCapture(str(path))
        if not self._cap.isOpened():
            raise CameraError(f"cannot open camera source {source!r}")
        self.source = source
        if not self._is_file and calibration is not None:
            self._configure(calibration)
        self._loop = bool(loop)
        file_fps = self._cap.get(cv2.CAP_PROP_FPS) if self._is_file else 0.0
        rate = playback_fps or (file_fps if file_fps and math.isfinite(file_fps) and file_fps > 0 else 30.0)
        self._period = 1.0 / rate if self._is_file else 0.0
        self._cond = threading.Condition()
        self._frame: np.ndarray | None = None
        self._t = -math.inf
        self._seq = 0
        self._handed = 0
        self._ended = False
        self._error: Exception | None = None
        self._read_failures = 0
        self._params = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="TacTipCamera", daemon=True)
        self._thread.start()

    def _configure(self, cal: CameraCalibration) -> None:
        self._cap.set(cv2.CAP_PROP_FRAME_WIDTH, cal.width)
        self._cap.set(cv2.CAP_PROP_FRAME_HEIGHT, cal.height)
        if cal.fps is not None:
            self._cap.set(cv2.CAP_PROP_FPS, cal.fps)
        if cal.exposure is not None:
            self._cap.set(cv2.CAP_PROP_AUTO_EXPOSURE, 1)  # V4L2: 1 = manual, 3 = aperture priority (auto)
            self._cap.set(cv2.CAP_PROP_EXPOSURE, cal.exposure)

    def _run(self) -> None:
        try:
            self._capture_loop()
        except Exception as e:  # surfaced to readers by latest()
            self._error = e
        finally:
            with self._cond:
                self._ended = True
                self._cond.notify_all()

    def _capture_loop(self) -> None:
        next_t = time.monotonic()
        while not self._stop.is_set():
            ok, frame = self._cap.read()
            if not ok and self._is_file and self._loop:
                self._cap.set(cv2.CAP_PROP_POS_FRAMES, 0)
                ok, frame = self._cap.read()
            if not ok:
                if self._is_file:
                    return
                self._read_failures += 1
                self._stop.wait(0.005)
                continue
            if self._is_file:
                next_t += self._period
                delay = next_t - time.monotonic()
                if delay > 0 and self._stop.wait(delay):
                    return
            with self._cond:
                self._frame, self._t = frame, time.monotonic()
                self._seq += 1
                self._cond.notify_all()

    @property
    def frames_captured(self) -> int:
        """Frames read so far (handed out or not)."""
        return self._seq

    @property
    def read_failures(self) -> int:
        """Failed reads of a capture device so far."""
        return self._read_failures

    def latest(self, timeout_s: float = 1.0, newer_than: float | None = None) -> tuple[np.ndarray, float]:
        """The newest frame (BGR, HxWx3 uint8) and its ``time.monotonic()`` stamp (s).

        Returns only a frame not handed out before and, with ``newer_than``,
        stamped after it (e.g. the time a robot move ended); waits up to
        ``timeout_s`` for one and raises :class:`FrameTimeout` otherwise.
        """
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while not (self._seq > self._handed and (newer_than is None or self._t > newer_than)):
                if self._error is not None:
                    raise CameraError(f"capture thread failed: {self._error!r}") from self._error
                if self._ended:
                    raise FrameTimeout(f"camera source {self.source!r} has ended (no new frame will come)")
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise FrameTimeout(f"no new frame from {self.source!r} within {timeout_s:.3f} s")
                self._cond.wait(remaining)
            self._handed = self._seq
            return self._frame, self._t

    def processed(self, timeout_s: float = 1.0, newer_than: float | None = None) -> tuple[np.ndarray, float]:
        """:meth:`latest` preprocessed for the CNN: ``(size, size)`` float32 in [0, 1], and its stamp."""
        if self.calibration is None:
            raise CameraError("processed() needs a CameraCalibration (pass calibration=...)")
        if self._params is None:
            self._params = self.calibration.to_preprocess_params()
        frame, t = self.latest(timeout_s, newer_than)
        return preprocess_cv(frame, self._params), t

    def close(self) -> None:
        """Stop the capture thread and release the device (idempotent)."""
        self._stop.set()
        if self._thread.is_alive() and self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)
        self._cap.release()

    @classmethod
    def from_calibration(cls, calibration: CameraCalibration, **kwargs) -> TacTipCamera:
        """Open ``calibration.device`` with ``calibration`` applied."""
        return cls(calibration.device, calibration=calibration, **kwargs)

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        self.close()
        return False
