"""SE(3) helpers against SciPy and a NumPy reference: exp, log, adjoint, the right Jacobian, gradients at zero."""

import continuous_reference as ref
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg as sl

from mjx_push.continuous import pose_shear, se3

EXP_TOL = 1e-5  # relative to the transform's scale: float32 exp against SciPy's float64 expm
LOG_TOL = 2e-5  # relative: float32 log(exp(xi)) against xi
JAC_TOL = 2e-5  # relative: float32 J_r against the Frechet derivative of expm
MC_TOL = 0.1  # of sd_i sd_j: the linearised covariance against 4000 samples (sampling error ~0.02-0.03)


exp_b = jax.jit(jax.vmap(se3.exp))
log_b = jax.jit(jax.vmap(se3.log))
jr_b = jax.jit(jax.vmap(se3.right_jacobian))
jl_b = jax.jit(jax.vmap(se3.left_jacobian))


def _xis(n, seed, rot=1.2, trans=20.0):
    """Random tangent vectors: mm-scale translations, rotations up to ~2.5 rad, some near zero."""
    rng = np.random.default_rng(seed)
    xi = np.c_[rng.normal(0, trans, (n, 3)), rng.normal(0, rot, (n, 3))]
    xi[0, 3:] = 0.0
    xi[1] *= 1e-4
    xi[2, 3:] = [1e-4, -2e-4, 0.0]
    norms = np.linalg.norm(xi[:, 3:], axis=1, keepdims=True)
    return np.where(norms > 2.5, xi * np.r_[np.ones(3), np.full(3, 2.5)] / np.maximum(norms, 1e-12), xi)


@pytest.mark.parametrize("seed", [0, 1])
def test_exp_matches_expm_and_log_inverts_it(seed):
    xis = _xis(12, seed)
    T = np.asarray(exp_b(jnp.asarray(xis, jnp.float32)), np.float64)
    for x, t in zip(xis, T, strict=True):
        scale = 1.0 + np.linalg.norm(x[:3])
        np.testing.assert_allclose(t, sl.expm(ref.hat(x)), atol=EXP_TOL * scale)
        np.testing.assert_allclose(ref.exp(x), sl.expm(ref.hat(x)), atol=1e-12 * scale)  # the references agree
        np.testing.assert_allclose(ref.log(sl.expm(ref.hat(x))), x, atol=1e-9 * scale)
    back = np.asarray(log_b(jnp.asarray(T, jnp.float32)))
    for x, b in zip(xis, back, strict=True):
        np.testing.assert_allclose(b, x, atol=LOG_TOL * (1.0 + np.linalg.norm(x)))
    hats = np.asarray(jax.vmap(se3.hat)(jnp.asarray(xis, jnp.float32)))
    np.testing.assert_allclose(hats, np.stack([ref.hat(x) for x in xis]), rtol=1e-6)
    np.testing.assert_allclose(np.asarray(jax.vmap(se3.vee)(hats)), xis, rtol=1e-6)


def test_adjoint_moves_a_twist_between_frames():
    xis = _xis(6, 3)
    Ads = np.asarray(jax.vmap(se3.adjoint)(jnp.asarray(np.stack([ref.exp(a) for a in xis[:3]]), jnp.float32)))
    ads = np.asarray(jax.vmap(se3.ad)(jnp.asarray(xis[:3], jnp.float32)), np.float64)
    for a, b, Ad, ad in zip(xis[:3], xis[3:], Ads, ads, strict=True):
        T = ref.expm(a)
        lhs = T @ ref.expm(b) @ np.linalg.inv(T)
        np.testing.assert_allclose(Ad, ref.adjoint(T), atol=1e-5 * (1 + np.abs(T).max()))
        np.testing.assert_allclose(ref.expm(ref.adjoint(T) @ b), lhs, atol=1e-8 * (1 + np.abs(lhs).max()))
        # ad(xi) is the matrix of the Lie bracket: hat(ad(a) b) = [hat a, hat b]
        bracket = ref.hat(a) @ ref.hat(b) - ref.hat(b) @ ref.hat(a)
        np.testing.assert_allclose(ad @ b, ref.vee(bracket), atol=1e-5 * np.abs(bracket).max())


@pytest.mark.parametrize("seed", [0, 4])
def test_right_jacobian_matches_expm_frechet(seed):
    xis = _xis(8, seed)
    Jj = np.asarray(jr_b(jnp.asarray(xis, jnp.float32)))
    for x, J in zip(xis, Jj, strict=True):
        Jr = ref.right_jacobian_expm(x)
        np.testing.assert_allclose(J, Jr, atol=JAC_TOL * np.abs(Jr).max())
        np.testing.assert_allclose(ref.right_jacobian(x), Jr, atol=1e-9 * np.abs(Jr).max())  # closed form
    np.testing.assert_allclose(np.asarray(jl_b(jnp.asarray(-xis, jnp.float32))), Jj, atol=1e-6)


def test_gradients_are_finite_at_the_identity():
    def jacobians(x):
        roundtrip = lambda x: se3.log(se3.exp(x))
        return jax.jacfwd(roundtrip)(x), jax.jacrev(roundtrip)(x), jax.jacfwd(se3.exp)(x)

    fwd, rev, dexp = jax.jit(jacobians)(jnp.zeros(6))
    for J in (fwd, rev):
        np.testing.assert_allclose(np.asarray(J), np.eye(6), atol=1e-6)  # finite, and d log(exp) = I at zero
    dexp = np.asarray(dexp)  # d exp at 0 is hat
    np.testing.assert_allclose(np.moveaxis(dexp, -1, 0), np.stack([ref.hat(e) for e in np.eye(6)]), atol=1e-6)


def test_pose_shear_round_trip_and_measurement_covariance():
    ps = jnp.array([2.5, 12.0, -7.0, 1.5, -0.8, 3.0])
    T = pose_shear.to_matrix(ps)
    np.testing.assert_allclose(np.asarray(pose_shear.from_matrix(T)), np.asarray(ps), atol=1e-5)
    sd = jnp.array([0.1, 0.4, 0.4, 0.5, 0.5, 1.0])
    Z, R = jax.jit(pose_shear.to_measurement)(ps, sd)
    # the tangent covariance of Z maps back to the diagonal pose-and-shear covariance (a Monte Carlo check)
    rng = np.random.default_rng(0)
    samples = ps + rng.normal(size=(4000, 6)) * np.asarray(sd)
    Ts = np.asarray(jax.jit(jax.vmap(pose_shear.to_matrix))(jnp.asarray(samples, jnp.float32)), np.float64)
    xi = np.stack([ref.log(np.linalg.inv(np.asarray(Z, np.float64)) @ t) for t in Ts])
    cov_mc = np.cov(xi.T)
    sds = np.sqrt(np.diag(cov_mc))
    assert (np.abs(np.asarray(R) - cov_mc) / np.outer(sds, sds)).max() < MC_TOL
