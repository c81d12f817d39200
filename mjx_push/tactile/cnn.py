"""The paper's pose CNN (Section III.D, Table 2) in Flax NNX.

A LeNet-style stack of ``conv_layers`` pairs of [3x3 conv (stride 1, 'same') +
ELU, 2x2 max-pool (stride 2)], then ``dense_layers`` dense hidden layers
(ELU, dropout) and a linear head with three outputs ``(z, alpha, beta)``.

The network predicts *standardised* targets ``(y - mean) / std``; the label
mean and standard deviation (from the training set) live in the model as
non-trainable :class:`LabelStats` variables, so :func:`predict` returns the
pose in physical units: ``z`` in mm, ``alpha`` and ``beta`` in degrees.

Inference inside a jitted simulation::

    graphdef, state = nnx.split(model)          # state: a pytree of arrays
    y = predict(graphdef, state, images)        # (B, 3): z mm, alpha deg, beta deg

``state`` is an ordinary argument (not a baked-in constant), so the same
compiled function serves any checkpoint, and it can be vmapped or
differentiated through. Dropout is off in :func:`predict`.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import nnx, struct

OUTPUT_NAMES = ("z_mm", "alpha_deg", "beta_deg")
LOSS_UNITS = ("standardized", "physical")


def _static(default):
    return struct.field(pytree_node=False, default=default)


@struct.dataclass
class CNNConfig:
    """Architecture and training hyperparameters (default: the paper's Table 2).

    ``input_size``: side of the square input image (pixels, must equal
    ``PreprocessParams.size``); ``conv_layers`` conv/max-pool pairs of
    ``filters`` filters; ``dense_layers`` hidden dense layers of
    ``dense_units``; ``dropout`` rate after each hidden dense layer;
    ``l1`` / ``l2`` penalties on the dense kernels (hidden and head);
    ``batch_size``; Adam ``learning_rate`` with Keras-style inverse-time
    ``lr_decay`` per iteration; ``adam_eps`` (Keras' default 1e-7).
    ``loss_units``: ``"standardized"`` = MSE of the standardised outputs
    (each output weighted equally; the shipped checkpoint) or ``"physical"`` =
    MSE of the pose in mm and deg, as a Keras model fitted to the raw labels
    would see it (angles dominate, and the L1/L2 penalty keeps the small
    relative weight it had in the paper's tuning).
    """

    input_size: int = _static(128)
    conv_layers: int = _static(7)
    filters: int = _static(248)
    dense_layers: int = _static(3)
    dense_units: int = _static(244)
    dropout: float = _static(0.046)
    l1: float = _static(1.6e-6)
    l2: float = _static(2.2e-6)
    batch_size: int = _static(16)
    learning_rate: float = _static(1e-4)
    lr_decay: float = _static(1e-6)
    adam_eps: float = _static(1e-7)
    loss_units: str = _static("standardized")

    def __post_init__(self):
        def need(ok, field, allowed):
            if not ok:
                raise ValueError(f"CNNConfig.{field}={getattr(self, field)!r}: must be {allowed}")

        for f in ("input_size", "conv_layers", "filters", "dense_layers", "dense_units", "batch_size"):
            need(
                isinstance(getattr(self, f), int) and getattr(self, f) >= (0 if f == "dense_layers" else 1),
                f,
                "an int >= 1" if f != "dense_layers" else "an int >= 0",
            )
        need(
            self.input_size >= 2**self.conv_layers,
            "input_size",
            f">= 2**conv_layers = {2**self.conv_layers} (each max-pool halves it)",
        )
        need(0.0 <= self.dropout < 1.0, "dropout", "in [0, 1)")
        for f in ("l1", "l2", "lr_decay"):
            need(getattr(self, f) >= 0, f, ">= 0")
        need(self.learning_rate > 0, "learning_rate", "> 0")
        need(self.adam_eps > 0, "adam_eps", "> 0")
        need(self.loss_units in LOSS_UNITS, "loss_units", f"one of {LOSS_UNITS}")

    @classmethod
    def default(cls) -> CNNConfig:
        """The paper's Table 2 network on 128 x 128 inputs."""
        return cls()

    @classmethod
    def small(cls) -> CNNConfig:
        """A tiny network for CPU tests: 64 x 64 input, 3 pairs of 8 filters, 2 x 32 dense."""
        return cls(input_size=64, conv_layers=3, filters=8, dense_layers=2, dense_units=32)

    @property
    def feature_size(self) -> int:
        """Side of the last feature map (floor-halved once per pool)."""
        s = self.input_size
        for _ in range(self.conv_layers):
            s //= 2
        return s

    def to_dict(self) -> dict:
        return {f: getattr(self, f) for f in self.__dataclass_fields__}

    @classmethod
    def from_dict(cls, d: dict) -> CNNConfig:
        return cls(**{k: d[k] for k in cls.__dataclass_fields__ if k in d})


class LabelStats(nnx.Variable):
    """Non-trainable label mean / std used to (un)standardise the outputs."""


class PoseCNN(nnx.Module):
    """Image ``(B, H, W)`` in [0, 1] -> pose ``(B, 3)`` (z mm, alpha deg, beta deg)."""

    def __init__(self, cfg: CNNConfig, *, rngs: nnx.Rngs, label_mean=(3.0, 0.0, 0.0), label_std=(1.0, 1.0, 1.0)):
        self.cfg = cfg
        init = nnx.initializers.glorot_uniform()  # Keras' default, as in the paper's training code
        c_in = 1
        for i in range(cfg.conv_layers):
            setattr(
                self,
                f"conv{i}",
                nnx.Conv(c_in, cfg.filters, (3, 3), strides=1, padding="SAME", kernel_init=init, rngs=rngs),
            )
            c_in = cfg.filters
        n_in = cfg.filters * cfg.feature_size**2
        for j in range(cfg.dense_layers):
            setattr(self, f"dense{j}", nnx.Linear(n_in, cfg.dense_units, kernel_init=init, rngs=rngs))
            n_in = cfg.dense_units
        self.head = nnx.Linear(n_in, len(OUTPUT_NAMES), kernel_init=init, rngs=rngs)
        self.dropout = nnx.Dropout(cfg.dropout)
        self.label_mean = LabelStats(jnp.asarray(label_mean, jnp.float32))
        self.label_std = LabelStats(jnp.asarray(label_std, jnp.float32))

    def dense_kernels(self) -> list:
        """Kernels that carry the L1/L2 penalty (hidden dense layers and the head)."""
        return [getattr(self, f"dense{j}").kernel[...] for j in range(self.cfg.dense_layers)] + [self.head.kernel[...]]

    def standardized(self, images, *, deterministic: bool = True, rngs=None):
        """Standardised outputs ``(B, 3)``; dropout active only with ``deterministic=False`` and ``rngs``."""
        x = jnp.asarray(images, jnp.float32)[..., None]
        for i in range(self.cfg.conv_layers):
            x = jax.nn.elu(getattr(self, f"conv{i}")(x))
            x = nnx.max_pool(x, (2, 2), strides=(2, 2), padding="VALID")
        x = x.reshape(x.shape[0], -1)
        for j in range(self.cfg.dense_layers):
            x = jax.nn.elu(getattr(self, f"dense{j}")(x))
            x = self.dropout(x, deterministic=deterministic, rngs=rngs)
        return self.head(x)

    def __call__(self, images):
        """Pose in physical units ``(B, 3)``, dropout off."""
        return self.standardized(images) * self.label_std[...] + self.label_mean[...]


def create(cfg: CNNConfig, seed: int = 0, label_mean=(3.0, 0.0, 0.0), label_std=(1.0, 1.0, 1.0)) -> PoseCNN:
    """A freshly initialised :class:`PoseCNN` (weights from ``seed``)."""
    return PoseCNN(cfg, rngs=nnx.Rngs(params=seed), label_mean=label_mean, label_std=label_std)


def predict(graphdef, state, images):
    """Pure inference: ``images (B, H, W)`` in [0, 1] -> ``(B, 3)`` = (z mm, alpha deg, beta deg).

    ``graphdef, state = nnx.split(model)``; ``state`` may be traced (jit
    argument, vmapped, differentiated). A single image ``(H, W)`` gives ``(3,)``.
    """
    images = jnp.asarray(images)
    single = images.ndim == 2
    model = nnx.merge(graphdef, state)
    out = model(images[None] if single else images)
    return out[0] if single else out


def n_params(state) -> int:
    """Number of scalars in a state pytree."""
    return int(sum(x.size for x in jax.tree_util.tree_leaves(state)))
