"""A discriminative Bayesian filter on SE(3) for the contact pose and shear, in pure JAX.

The belief is a concentrated Gaussian ``X = mean Exp(xi)``, ``xi ~ N(0, cov)``, ``xi`` in the body tangent
space of the mean (:mod:`.se3`: ``(rho mm, phi rad)``). ``X = T_FS`` is the sensor's pose in a contact frame
fixed to the object (:mod:`.pose_shear` builds it from ``(z, alpha, beta, dx, dy, twist)``).

- :func:`predict`: the robot's own sensor twist ``V`` (body frame, mm/s and rad/s) moves the sensor over a
  still object, ``mean <- mean Exp(V dt)``, ``cov <- Ad(Exp(-V dt)) cov Ad^T + dt J_r Gamma J_r^T``
  (``Gamma``: ``process_cov``, how fast the object's own motion spreads the belief).
- :func:`update`: the discriminative Kalman filter's fusion (Burkhart et al. 2020) in the tangent space of
  the predicted mean: a network prediction ``Z`` with covariance ``R`` (tangent space of ``Z``) gives the
  residual ``r = Log(mean^-1 Z)`` and precision ``L = J_r(r)^T R^-1 J_r(r)``; the prior ``N(prior_mean,
  S)`` that the network's training labels were drawn from (``r_p = Log(mean^-1 prior_mean)``, precision
  ``S'^-1 = J_r(r_p)^T S^-1 J_r(r_p)``) is divided out: ``P = (cov^-1 + L - S'^-1)^-1``,
  ``d = P (L r - S'^-1 r_p)``, ``mean <- mean Exp(d)``, ``cov <- J_r(d) P J_r(d)^T``. Where ``L - S'^-1``
  is not positive definite, ``L`` becomes ``L + S'^-1`` (the reference code's fallback). ``S^-1 = 0``
  (the default) is plain precision-weighted fusion.
- :func:`step` is predict then update; :func:`run` scans it over a sequence.

All functions take one filter; ``jax.vmap`` runs a batch. Differentiable in every array argument.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_push.continuous import se3

#: Relative eigenvalue floor for "``L - S'^-1`` is positive definite" (the reference code's 1e-6).
PD_TOL = 1e-6


@struct.dataclass
class FilterParams:
    """The filter's tunable values (``jax.Array`` leaves; :meth:`make` builds them from standard deviations).

    ``process_cov (6, 6)``: growth of the belief's covariance per second in the tangent space (mm^2/s,
    rad^2/s): the object's motion that the sensor's twist does not explain. ``prior_mean (4, 4)`` and
    ``prior_prec (6, 6)``: the network's training prior ``N(prior_mean, S)`` as a mean and a precision
    ``S^-1`` in the prior mean's tangent space (zeros: no prior to divide out).
    """

    process_cov: jax.Array
    prior_mean: jax.Array
    prior_prec: jax.Array

    @classmethod
    def make(cls, process_sd_mm=0.5, process_sd_deg=0.5, prior_mean=None, prior_sd_mm=None, prior_sd_deg=None):
        """Diagonal parameters from per-axis standard deviations (mm/sqrt(s), deg/sqrt(s); prior: mm, deg).

        Each sd is a scalar or three values (x, y, z); the prior is used only when both its sds are given.
        """
        proc = _diag_var("process_sd_mm", process_sd_mm, "process_sd_deg", process_sd_deg)
        if (prior_sd_mm is None) != (prior_sd_deg is None):
            raise ValueError("FilterParams.make: give both prior_sd_mm and prior_sd_deg, or neither")
        prec = (
            np.zeros((6, 6))
            if prior_sd_mm is None
            else np.linalg.inv(_diag_var("prior_sd_mm", prior_sd_mm, "prior_sd_deg", prior_sd_deg))
        )
        mean = np.eye(4) if prior_mean is None else _check_transform("prior_mean", prior_mean)
        return cls(*(jnp.asarray(a, jnp.float32) for a in (proc, mean, prec)))


def _diag_var(name_mm, sd_mm, name_deg, sd_deg) -> np.ndarray:
    """``diag(sd_mm^2, radians(sd_deg)^2)`` (6, 6), each sd a positive scalar or 3-vector."""
    parts = []
    for name, sd, scale in ((name_mm, sd_mm, 1.0), (name_deg, sd_deg, np.pi / 180.0)):
        try:
            a = np.asarray(sd, np.float64).ravel()
        except (TypeError, ValueError):
            a = np.array([np.nan])
        a = np.repeat(a, 3) if a.size == 1 else a
        if a.shape != (3,) or not np.all(np.isfinite(a)) or not np.all(a > 0):
            raise ValueError(f"FilterParams.make: {name}={sd!r}: must be a positive number or three (x, y, z)")
        parts.append((a * scale) ** 2)
    return np.diag(np.concatenate(parts))


def _check_transform(name, T) -> np.ndarray:
    T = np.asarray(T, np.float64)
    rigid = T.shape == (4, 4) and np.allclose(T[:3, :3].T @ T[:3, :3], np.eye(3), atol=1e-5)
    if not rigid or not np.allclose(T[3], [0.0, 0.0, 0.0, 1.0]):
        raise ValueError(f"FilterParams.make: {name} of shape {T.shape}: must be a 4x4 rigid transform (mm)")
    return T


@struct.dataclass
class Belief:
    """The filter state: ``mean (4, 4)`` (mm) and ``cov (6, 6)`` in the mean's body tangent space."""

    mean: jax.Array
    cov: jax.Array


def init(mean, cov) -> Belief:
    """A belief from a mean transform and a tangent covariance (e.g. the first network prediction)."""
    return Belief(jnp.asarray(mean, jnp.float32), jnp.asarray(cov, jnp.float32))


def _sym(A):
    return 0.5 * (A + A.T)


def predict(params: FilterParams, state: Belief, twist, dt) -> Belief:
    """Move the belief by the sensor's body twist ``(v mm/s, omega rad/s)`` over ``dt`` seconds."""
    step = jnp.asarray(twist, state.mean.dtype) * dt
    dT = se3.exp(step)
    A = se3.adjoint(se3.inverse(dT))
    J = se3.right_jacobian(step)
    cov = A @ state.cov @ A.T + dt * (J @ params.process_cov @ J.T)
    return Belief(state.mean @ dT, _sym(cov))


def _is_pd(A):
    ev = jnp.linalg.eigvalsh(_sym(jax.lax.stop_gradient(A)))  # a branch test: no derivative through eigh
    return ev[0] > PD_TOL * jnp.max(jnp.abs(ev))


def update(params: FilterParams, state: Belief, measurement, cov) -> Belief:
    """Fuse a prediction ``measurement (4, 4)`` with covariance ``cov (6, 6)`` (tangent space at it)."""
    r = se3.between(state.mean, measurement)
    Jr = se3.right_jacobian(r)
    L = Jr.T @ jnp.linalg.solve(jnp.asarray(cov, r.dtype), Jr)
    r_p = se3.between(state.mean, params.prior_mean)
    Jp = se3.right_jacobian(r_p)
    Sp = Jp.T @ params.prior_prec @ Jp
    L = jnp.where(_is_pd(L - Sp), L, L + Sp)
    P_inv = _sym(jnp.linalg.inv(state.cov) + L - Sp)
    d = jnp.linalg.solve(P_inv, L @ r - Sp @ r_p)
    Jd = se3.right_jacobian(d)
    return Belief(state.mean @ se3.exp(d), _sym(Jd @ jnp.linalg.inv(P_inv) @ Jd.T))


def step(params: FilterParams, state: Belief, twist, dt, measurement, cov, valid=True) -> Belief:
    """:func:`predict` then :func:`update`; where ``valid`` is False (no contact, no image) only predict."""
    pred = predict(params, state, twist, dt)
    post = update(params, pred, measurement, cov)
    ok = jnp.asarray(valid)
    return jax.tree_util.tree_map(lambda a, b: jnp.where(ok, a, b), post, pred)


def run(params: FilterParams, state: Belief, twists, dts, measurements, covs, valid=None):
    """:func:`step` over a sequence (leading axis ``n``): ``(final belief, beliefs after each step)``.

    ``twists (n, 6)``, ``dts (n,)`` or a scalar, ``measurements (n, 4, 4)``, ``covs (n, 6, 6)``,
    ``valid (n,)`` bools or None (all valid).
    """
    n = jnp.shape(twists)[0]
    dts = jnp.broadcast_to(jnp.asarray(dts, state.mean.dtype), (n,))
    valid = jnp.ones(n, bool) if valid is None else jnp.asarray(valid, bool)

    def body(b, xs):
        tw, dt, z, c, ok = xs
        b = step(params, b, tw, dt, z, c, ok)
        return b, b

    return jax.lax.scan(body, state, (jnp.asarray(twists), dts, jnp.asarray(measurements), jnp.asarray(covs), valid))
