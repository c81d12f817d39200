"""Tactile perception slot of the push trial: what the controller is told ^F p_S is.

The *oracle* perceives the true contact pose (``contact.contact_pose``: depth
and the two contact angles from the real geometry) plus Gaussian noise at the
paper's CNN test errors (MAE 0.1 mm, 0.39 deg, 0.34 deg; for a zero-mean
Gaussian, sd = MAE * sqrt(pi / 2)). The CNN perception (renderer ->
preprocessing -> pose CNN) plugs into the same slot.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
from flax import struct

from mjx_push import geometry
from mjx_push.paper import CNN_MAE

#: A zero-mean Gaussian's sd from its mean absolute error.
MAE_TO_SD = math.sqrt(math.pi / 2)


@struct.dataclass
class OracleNoise:
    """Per-trial perception noise sd for (z [mm], alpha [deg], beta [deg]); a ``jax.Array`` leaf."""

    sd: jax.Array

    @classmethod
    def paper(cls, scale=1.0) -> OracleNoise:
        return cls(jnp.asarray(CNN_MAE, jnp.float32) * MAE_TO_SD * scale)


def cnn_factory(estimate):
    """A ``trial.make_batch_fn`` perception factory running ``estimate(state, T_OS, prisms, shear, key)``.

    ``estimate`` is ``mjx_push.tactile.pipeline.make_estimator(...)``: render the
    tactile image from the real geometry, preprocess it, run the CNN. The CNN
    weights arrive as the batch function's ``extra`` argument. The tap is a
    straight push along the sensor axis, so no tangential shear is fed in.
    """

    def factory(state, params, prisms):
        del params

        def perceive(contact_true, T_BS, T_BO, key):
            T_OS = geometry.compose(geometry.inverse(T_BO), T_BS)
            zab = estimate(state, T_OS, prisms, jnp.zeros(2, T_BS.dtype), key)
            zero = jnp.zeros((), contact_true.dtype)
            return jnp.stack([zero, zero, zab[0], zab[1], zab[2], zero]).astype(contact_true.dtype)

        return perceive

    return factory


def oracle(contact_true, noise: OracleNoise, key):
    """Noisy perceived ``(0, 0, z, alpha, beta, 0)`` from the true contact pose ``(6,)``."""
    eps = jax.random.normal(key, (3,), contact_true.dtype) * noise.sd.astype(contact_true.dtype)
    zero = jnp.zeros((), contact_true.dtype)
    return jnp.stack([zero, zero, contact_true[2] + eps[0], contact_true[3] + eps[1], contact_true[4] + eps[2], zero])
