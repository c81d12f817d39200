"""Pose and shear as one SE(3) transform: the boundary between the network's outputs and the filter.

A pose-and-shear vector is ``(z mm, alpha deg, beta deg, dx mm, dy mm, twist deg)`` (:data:`NAMES`): the
contact pose of the paper (depth and the two contact angles) and the post-contact shear (slide and twist).
It is the transform ``T_FS = pose_to_matrix((dx, dy, z, alpha, beta, twist))`` in the project's pose
convention (:mod:`mjx_push.geometry`: mm, extrinsic-xyz degrees): the shear data set's labels are a pose
``(0, 0, z, Rx, Ry, 0)`` plus a shear ``(dx, dy, 0, 0, 0, dRz)``, read here as one pose (an assumption:
the papers' own state definition was not retrieved). Covariances cross the boundary through the Jacobian
of this map, so a diagonal network sd in mm and deg becomes a full tangent covariance in mm and rad.

``F`` is fixed to the object where contact started, its z axis the contact normal into the object, so the
shear part is the tip centre's slide in the contact plane and its turn about the normal: what
:func:`.shear.shear_from_contact` measures, seen from the sensor. :func:`to_shear` gives the renderer that
view of a label.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from mjx_push import geometry
from mjx_push.continuous import se3
from mjx_push.continuous.filter import Belief
from mjx_push.continuous.shear import Shear

#: The components of a pose-and-shear vector, in order, with their units.
NAMES = ("z_mm", "alpha_deg", "beta_deg", "dx_mm", "dy_mm", "twist_deg")
#: Pose-and-shear index of each component of a project pose ``(x, y, z, alpha, beta, gamma)``.
_TO_POSE = (3, 4, 0, 1, 2, 5)
_FROM_POSE = (2, 3, 4, 0, 1, 5)


def to_matrix(ps):
    """Pose-and-shear ``(6,)`` (mm, deg) -> ``T_FS (4, 4)`` (mm)."""
    ps = jnp.asarray(ps, jnp.float32)
    return geometry.pose_to_matrix(ps[jnp.array(_TO_POSE)])


def from_matrix(T):
    """``T_FS (4, 4)`` -> pose-and-shear ``(6,)`` (mm, deg); the inverse of :func:`to_matrix`."""
    return geometry.matrix_to_pose(T)[jnp.array(_FROM_POSE)]


def to_measurement(mean, sd):
    """A network prediction (pose-and-shear ``mean (6,)`` and ``sd (6,)``, mm and deg) -> ``(Z, R)``.

    ``Z = to_matrix(mean)``; ``R = J diag(sd^2) J^T`` with ``J`` the Jacobian of ``Log(Z^-1
    to_matrix(mean + e))`` at ``e = 0``: the covariance in ``Z``'s tangent space (mm, rad).
    """
    mean = jnp.asarray(mean, jnp.float32)
    Z = to_matrix(mean)
    J = jax.jacfwd(lambda e: se3.between(Z, to_matrix(mean + e)))(jnp.zeros(6, jnp.float32))
    return Z, J @ jnp.diag(jnp.asarray(sd, jnp.float32) ** 2) @ J.T


def from_belief(belief: Belief):
    """A filter belief -> pose-and-shear ``mean (6,)`` and its covariance ``(6, 6)`` (mm, deg)."""
    J = jax.jacfwd(lambda xi: from_matrix(belief.mean @ se3.exp(xi)))(jnp.zeros(6, belief.mean.dtype))
    return from_matrix(belief.mean), J @ belief.cov @ J.T


def to_shear(ps) -> Shear:
    """The renderer's shear of a pose-and-shear label: the slide ``(dx, dy, 0)`` of ``F`` seen from the sensor
    (``R_FS^T``; its x and y), and the twist. Equals :func:`.shear.shear_from_contact` of the same motion when
    the tilt is held since first touch, as the shear data set slides and turns the sensor."""
    ps = jnp.asarray(ps, jnp.float32)
    R_FS = to_matrix(ps)[:3, :3]
    slide = R_FS.T @ jnp.stack([ps[3], ps[4], jnp.zeros((), ps.dtype)])
    return Shear(slide[:2], ps[5])
