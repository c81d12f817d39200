"""What the deploy loop perceives from a tactile frame: the contact pose ``(z mm, alpha deg, beta deg)``.

:class:`CNNPerception` runs a checkpoint's pose CNN on the preprocessed frame
(the robot's perception); :class:`OraclePerception` reads the simulation's true
contact plus the paper's CNN error (simulated cameras only: fast tests, and the
reference the CNN is judged against).
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from mjx_push import paper, perception
from mjx_push.tactile import cnn, pipeline
from mjx_push.tactile import preprocess as pre
from mjx_push.tactile.train import load_checkpoint


def checkpoint_digest(directory) -> str:
    """SHA-256 over a checkpoint directory's weights and config (file names and bytes, sorted)."""
    h = hashlib.sha256()
    root = Path(directory)
    for f in sorted(p for p in root.rglob("*") if p.is_file()):
        rel = f.relative_to(root).as_posix()
        if rel in ("report.md", "curves.png") or rel.endswith(".png"):
            continue
        h.update(rel.encode() + b"\0")
        h.update(f.read_bytes())
    return h.hexdigest()


_CNN_CACHE: dict = {}


class CNNPerception:
    """The pose CNN of a checkpoint (default: the shipped one) on preprocessed frames.

    ``params`` is the checkpoint's :class:`~mjx_push.tactile.preprocess.PreprocessParams`
    (the preprocessing its training images had); ``__call__(image)`` runs the
    jitted ``cnn.predict`` and returns ``(z mm, alpha deg, beta deg)``.
    """

    kind = "cnn"

    def __init__(self, checkpoint=None):
        self.checkpoint = os.path.abspath(checkpoint or pipeline.DEFAULT_CHECKPOINT)
        if not os.path.isfile(os.path.join(self.checkpoint, "config.json")):
            raise FileNotFoundError(
                f"--checkpoint: no config.json in {self.checkpoint} (expected a train-tactile output directory)"
            )
        self.digest = checkpoint_digest(self.checkpoint)
        key = (self.checkpoint, self.digest)
        if key not in _CNN_CACHE:  # one load and one compile per checkpoint and process
            graphdef, state, meta = load_checkpoint(self.checkpoint)
            _CNN_CACHE[key] = (state, meta, jax.jit(lambda st, x: cnn.predict(graphdef, st, x)))
        self._state, self.meta, self._fn = _CNN_CACHE[key]
        self.params = pre.PreprocessParams.from_dict(self.meta["preprocess"])
        self.render_cfg = pipeline.configs_from_meta(self.meta)[0] if "render" in self.meta else None

    def __call__(self, image) -> np.ndarray:
        return np.asarray(self._fn(self._state, jnp.asarray(image, jnp.float32)), np.float64)

    def warm_up(self) -> None:
        """Compile the CNN (the first call is slow) before the robot moves."""
        self(np.zeros((self.params.size, self.params.size), np.float32))

    def describe(self) -> dict:
        return {
            "kind": self.kind,
            "checkpoint": self.checkpoint,
            "sha256": self.digest,
            "preprocess": self.params.to_dict(),
        }


class OraclePerception:
    """Simulation only: the true contact pose of the frame (``camera.last_info['contact']``) plus the paper's CNN error.

    For fast tests and as the reference the CNN is judged against; the frame is
    still read, preprocessed and logged, but not looked at. Gaussian noise with
    sd = the paper's test MAE x sqrt(pi/2) x ``noise_scale``.
    """

    kind = "oracle"

    def __init__(self, camera, params=None, noise_scale: float = 1.0, seed: int = 0):
        self.camera = camera
        self.params = params or pre.PreprocessParams()
        self.sd = np.asarray(paper.CNN_MAE, np.float64) * perception.MAE_TO_SD * float(noise_scale)
        self.seed = int(seed)
        self._rng = np.random.default_rng(seed)

    def __call__(self, image) -> np.ndarray:
        info = getattr(self.camera, "last_info", None)
        if not info or "contact" not in info:
            raise RuntimeError("oracle perception needs a simulated camera (its last_info['contact'])")
        c = np.asarray(info["contact"], np.float64)
        return c[2:5] + self._rng.normal(size=3) * self.sd

    def warm_up(self) -> None:
        pass

    def describe(self) -> dict:
        return {"kind": self.kind, "noise_sd": self.sd.tolist(), "seed": self.seed, "preprocess": self.params.to_dict()}
