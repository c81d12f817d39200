"""Deploy run logs: one directory per run, written as the run goes, read back by ``mjx-push replay``.

Layout::

    RUN/
      meta.json          set-up: command, robot, camera, gains, start/target, limits, perception
      moves.jsonl        one JSON object per move, appended and fsync-ed as each move ends
      frames/move_0000.png     the raw camera frame of each move (lossless PNG)
      processed/move_0000.npy  the preprocessed CNN input (float32, size x size)
      summary.json       how the run ended (status, exit code, message, moves, distance)

``meta.json`` and ``summary.json`` are written atomically (temp file, then
rename); a run that was killed has its moves up to the last one completed and
no summary. Numbers are JSON floats (Python's float repr round-trips float64
exactly), so a replay sees exactly what the loop saw.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

FORMAT = "mjx_push.deploy_run/1"
FRAME_MODES = ("raw", "processed")


def plain(x: Any) -> Any:
    """NumPy / JAX values to plain JSON-able Python (lists, floats, ints, bools, None)."""
    if isinstance(x, dict):
        return {str(k): plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [plain(v) for v in x]
    if isinstance(x, (str, bool, int, float)) or x is None:
        return x
    if isinstance(x, (np.bool_,)):
        return bool(x)
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.floating):
        return float(x)
    if hasattr(x, "__array__"):
        a = np.asarray(x)
        if a.dtype == bool:
            return a.tolist()
        return a.astype(np.float64).tolist() if a.dtype.kind == "f" else a.tolist()
    return str(x)


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    tmp.replace(path)


class RunLog:
    """Writes one run directory. ``frames``: ``"raw"`` (PNG of each camera frame + the CNN input) or
    ``"processed"`` (the CNN input only; smaller, and replay then starts at the CNN).

    Refuses an existing non-empty directory unless ``overwrite``.
    """

    def __init__(self, path, frames: str = "raw", overwrite: bool = False):
        if frames not in FRAME_MODES:
            raise ValueError(f"run log frames: {frames!r} is not one of {list(FRAME_MODES)}")
        self.path = Path(path)
        if self.path.exists() and not self.path.is_dir():
            raise FileExistsError(f"run log {self.path} exists and is not a directory")
        if self.path.is_dir() and any(self.path.iterdir()):
            if not overwrite:
                raise FileExistsError(
                    f"run log directory {self.path} is not empty: choose a new one or pass --overwrite"
                )
            for name in ("meta.json", "moves.jsonl", "summary.json"):
                (self.path / name).unlink(missing_ok=True)
            for sub in ("frames", "processed"):
                if (self.path / sub).is_dir():
                    for f in (self.path / sub).iterdir():
                        f.unlink()
        self.frames = frames
        self.moves = 0
        self._fh = None

    def start(self, meta: dict) -> None:
        """Create the directory and write ``meta.json`` (the run's set-up)."""
        self.path.mkdir(parents=True, exist_ok=True)
        (self.path / "processed").mkdir(exist_ok=True)
        if self.frames == "raw":
            (self.path / "frames").mkdir(exist_ok=True)
        _write_atomic(
            self.path / "meta.json", json.dumps(plain(dict(meta, format=FORMAT, frames=self.frames)), indent=1) + "\n"
        )
        self._fh = open(self.path / "moves.jsonl", "a")

    def move(self, record: dict, frame: np.ndarray | None, processed: np.ndarray) -> None:
        """Append one move: its record (JSON) and its images; durable when this returns."""
        k = int(record["move"])
        rec = dict(record)
        rec["processed"] = f"processed/move_{k:04d}.npy"
        np.save(self.path / rec["processed"], np.asarray(processed, np.float32))
        rec["frame"] = None
        if self.frames == "raw" and frame is not None:
            rec["frame"] = f"frames/move_{k:04d}.png"
            ok, buf = cv2.imencode(".png", np.asarray(frame))
            if not ok:
                raise RuntimeError(f"run log: could not encode the frame of move {k} as PNG")
            tmp = self.path / (rec["frame"] + ".tmp")
            tmp.write_bytes(buf.tobytes())
            tmp.replace(self.path / rec["frame"])
            rec["frame_shape"] = list(np.asarray(frame).shape)
        self._fh.write(json.dumps(plain(rec)) + "\n")
        self._fh.flush()
        os.fsync(self._fh.fileno())
        self.moves += 1

    def finish(self, summary: dict) -> None:
        """Write ``summary.json`` and close."""
        if self._fh is not None:
            self._fh.close()
            self._fh = None
        if self.path.is_dir():
            _write_atomic(self.path / "summary.json", json.dumps(plain(summary), indent=1) + "\n")


@dataclass
class Run:
    """A run directory read back: ``meta``, ``moves`` (list of dicts) and ``summary`` (None if it was killed)."""

    path: Path
    meta: dict
    moves: list[dict]
    summary: dict | None

    def frame(self, k: int) -> np.ndarray | None:
        """The raw camera frame of move ``k`` as written (uint8), or None when only processed images were kept."""
        name = self.moves[k].get("frame")
        if not name:
            return None
        img = cv2.imread(str(self.path / name), cv2.IMREAD_UNCHANGED)
        if img is None:
            raise FileNotFoundError(f"run log {self.path}: cannot read frame {name} of move {k}")
        return img

    def processed(self, k: int) -> np.ndarray:
        """The preprocessed CNN input of move ``k`` (float32)."""
        return np.load(self.path / self.moves[k]["processed"])


def read_run(path) -> Run:
    """Read a run directory written by :class:`RunLog`; errors name the file and what is wrong."""
    path = Path(path)
    if not (path / "meta.json").is_file():
        raise FileNotFoundError(f"{path}: not a deploy run log (no meta.json)")
    meta = json.loads((path / "meta.json").read_text())
    if meta.get("format") != FORMAT:
        raise ValueError(f"{path}/meta.json: format {meta.get('format')!r}, expected {FORMAT!r}")
    moves = []
    moves_path = path / "moves.jsonl"
    if moves_path.is_file():
        for i, line in enumerate(moves_path.read_text().splitlines()):
            if not line.strip():
                continue
            try:
                moves.append(json.loads(line))
            except json.JSONDecodeError as e:
                raise ValueError(f"{moves_path}:{i + 1}: not valid JSON ({e})") from None
    summary = None
    if (path / "summary.json").is_file():
        summary = json.loads((path / "summary.json").read_text())
    return Run(path, meta, moves, summary)
