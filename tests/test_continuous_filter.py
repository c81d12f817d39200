"""The discriminative SE(3) filter against an independent NumPy reference, the Euclidean DKF, vmap, gradients, and
on noisy synthetic trajectories."""

import continuous_reference as ref
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_push.continuous import filter as flt
from mjx_push.continuous import se3

MEAN_TOL_MM = 2e-3  # float32 filter against the float64 reference after 12 steps: translations (mm)
MEAN_TOL_RAD = 2e-5  # ... rotations (rad)
COV_RTOL = 2e-3  # ... covariances, relative to the largest entry of each block
VMAP_TOL = 1e-5  # vmapped batch against the one-by-one loop (relative to the entry's scale)
GRAD_RTOL = 2e-2  # float32 JAX derivative against float64 central differences of the reference
DT = 0.05  # s, a 20 Hz control loop
FILTER_GAIN = 0.5  # the filtered mean error must be below this share of the raw predictions' (seen: 0.31, 0.19)
ROT_VAR = 1e-6  # rad^2: "near-certain orientation" in the Euclidean comparison

run_j = jax.jit(flt.run)


def _spd(rng, scales):
    A = rng.normal(size=(6, 6)) * 0.3
    return np.diag(scales) + (A @ A.T) * np.outer(scales, scales) ** 0.5 * 0.2


def _sequence(seed, n=12, prior=None):
    """Random twists, measurements near the integrated path, random full measurement covariances."""
    rng = np.random.default_rng(seed)
    scales = np.r_[np.full(3, 0.2), np.full(3, 2e-4)]  # mm^2, rad^2
    x0 = np.r_[rng.normal(0, 3, 3), rng.normal(0, 0.3, 3)]
    mean0, cov0 = ref.exp(x0), _spd(rng, 4 * scales)
    twists = np.c_[rng.normal(0, 10, (n, 3)), rng.normal(0, 0.3, (n, 3))]
    X, Zs, Rs = mean0, [], []
    for tw in twists:
        X = X @ ref.exp(tw * DT)
        R = _spd(rng, scales)
        Zs.append(X @ ref.exp(rng.multivariate_normal(np.zeros(6), R)))
        Rs.append(R)
    proc = _spd(rng, np.r_[np.full(3, 0.3), np.full(3, 1e-3)])
    pm, pp = np.eye(4), np.zeros((6, 6))
    if prior is not None:
        pm = ref.exp(np.r_[rng.normal(0, 2, 3), rng.normal(0, 0.2, 3)])
        pp = np.linalg.inv(_spd(rng, prior * np.r_[np.full(3, 1.0), np.full(3, 1e-3)]))
    return (proc, pm, pp), mean0, cov0, twists, np.full(n, DT), np.stack(Zs), np.stack(Rs)


def _jax_run(params, mean0, cov0, twists, dts, Zs, Rs, valid=None):
    p = flt.FilterParams(*(jnp.asarray(a, jnp.float32) for a in params))
    f32 = lambda a: jnp.asarray(a, jnp.float32)
    valid = jnp.ones(len(dts), bool) if valid is None else jnp.asarray(valid)  # one compile for both uses
    return run_j(p, flt.init(mean0, cov0), f32(twists), f32(dts), f32(Zs), f32(Rs), valid)


def _assert_beliefs_close(mean, cov, ref_mean, ref_cov):
    np.testing.assert_allclose(np.asarray(mean)[:3, 3], ref_mean[:3, 3], atol=MEAN_TOL_MM)
    np.testing.assert_allclose(np.asarray(mean)[:3, :3], ref_mean[:3, :3], atol=MEAN_TOL_RAD)
    for blk in (np.s_[:3, :3], np.s_[3:, 3:], np.s_[:3, 3:]):
        np.testing.assert_allclose(np.asarray(cov)[blk], ref_cov[blk], atol=COV_RTOL * np.abs(ref_cov[blk]).max())


@pytest.mark.parametrize(("seed", "prior"), [(0, None), (1, 30.0), (2, 0.2)])
def test_steps_match_the_numpy_reference(seed, prior):
    """No prior; a broad prior divided out; a prior tighter than the measurements (the fallback branch)."""
    seq = _sequence(seed, prior=prior)
    branches = []
    want = ref.run(*seq, branches=branches)
    _, got = _jax_run(*seq)
    for k, (m, c) in enumerate(want):
        _assert_beliefs_close(got.mean[k], got.cov[k], m, c)
    if prior == 0.2:
        assert any(branches)  # the tight prior takes the reference code's fallback ...
    else:
        assert not any(branches)  # ... a broad one or none does not


def test_pure_translation_is_the_euclidean_dkf():
    """With no rotation and a near-certain orientation, SE(3) is R^3 and the filter is the notes' Euclidean DKF,
    equation by equation (an uncertain orientation would couple in: the body frame's translation depends on it)."""
    rng = np.random.default_rng(5)
    n = 12
    Gam, S = np.diag([0.4, 0.2, 0.3]), np.diag([25.0, 16.0, 9.0])
    mu, Sig = rng.normal(0, 2, 3), np.diag([1.0, 0.5, 0.8])
    v, f = rng.normal(0, 10, (n, 3)), rng.normal(0, 3, (n, 3))
    Qs = [np.diag(rng.uniform(0.05, 0.5, 3)) for _ in range(n)]
    pad = lambda A, fill: np.block([[A, np.zeros((3, 3))], [np.zeros((3, 3)), fill * np.eye(3)]])
    trans = lambda t: np.block([[np.eye(3), t[:, None]], [np.zeros((1, 3)), np.ones((1, 1))]])
    params = (pad(Gam, ROT_VAR), np.eye(4), pad(np.linalg.inv(S), 0.0))
    _, got = _jax_run(
        params, trans(mu), pad(Sig, ROT_VAR), np.c_[v, np.zeros((n, 3))], np.full(n, DT),
        np.stack([trans(x) for x in f]), np.stack([pad(Q, ROT_VAR) for Q in Qs]),
    )  # fmt: skip
    for k in range(n):
        nu, M = mu + v[k] * DT, Sig + DT * Gam  # A = I: the sensor's own motion moves the mean
        Sig = np.linalg.inv(np.linalg.inv(M) + np.linalg.inv(Qs[k]) - np.linalg.inv(S))
        mu = Sig @ (np.linalg.solve(M, nu) + np.linalg.solve(Qs[k], f[k]))
        np.testing.assert_allclose(np.asarray(got.mean[k])[:3, 3], mu, atol=MEAN_TOL_MM)
        np.testing.assert_allclose(np.asarray(got.cov[k])[:3, :3], Sig, atol=COV_RTOL * np.abs(Sig).max())
        np.testing.assert_allclose(np.asarray(got.mean[k])[:3, :3], np.eye(3), atol=1e-5)


def test_vmap_over_a_batch_equals_the_loop():
    seqs = [_sequence(s) for s in (10, 11, 12, 13)]
    stacked = [np.stack(parts) for parts in zip(*seqs, strict=True) if not isinstance(parts[0], tuple)]
    param_parts = [np.stack(p) for p in zip(*(s[0] for s in seqs), strict=True)]
    params = flt.FilterParams(*(jnp.asarray(a, jnp.float32) for a in param_parts))
    init = jax.vmap(flt.init)(jnp.asarray(stacked[0], jnp.float32), jnp.asarray(stacked[1], jnp.float32))
    rest = [jnp.asarray(a, jnp.float32) for a in stacked[2:]]
    final_b, _ = jax.jit(jax.vmap(flt.run))(params, init, *rest)
    for i, seq in enumerate(seqs):
        final, _ = _jax_run(*seq)
        for a, b in ((final_b.mean[i], final.mean), (final_b.cov[i], final.cov)):
            np.testing.assert_allclose(np.asarray(a), np.asarray(b), atol=VMAP_TOL * (1 + np.abs(np.asarray(b)).max()))


def _loss_jax(theta, seq, scan=True):
    """Squared final error against the last measurement plus the final covariance's trace, as a function of
    ``theta = (log process scale, a tangent nudge (6,) of the first measurement)``: through :func:`flt.run`
    (``scan``) or through :func:`flt.step` unrolled."""
    (proc, pm, pp), mean0, cov0, twists, dts, Zs, Rs = (jax.tree_util.tree_map(jnp.float32, s) for s in seq)
    params = flt.FilterParams(proc * jnp.exp(theta[0]), pm, pp)
    Zs = Zs.at[0].set(Zs[0] @ se3.exp(theta[1:]))
    final = flt.init(mean0, cov0)
    if scan:
        final, _ = flt.run(params, final, twists, dts, Zs, Rs)
    else:
        for k in range(len(dts)):
            final = flt.step(params, final, twists[k], dts[k], Zs[k], Rs[k])
    e = se3.between(final.mean, Zs[-1])
    return jnp.sum(e * e) + 1e3 * jnp.trace(final.cov)


def _loss_ref(theta, seq):
    (proc, pm, pp), mean0, cov0, twists, dts, Zs, Rs = seq
    Zs = np.array(Zs)
    Zs[0] = Zs[0] @ ref.exp(theta[1:])
    mean, cov = ref.run((proc * np.exp(theta[0]), pm, pp), mean0, cov0, twists, dts, Zs, Rs)[-1]
    e = ref.log(np.linalg.inv(mean) @ Zs[-1])
    return e @ e + 1e3 * np.trace(cov)


THETA = np.r_[0.3, 0.2, -0.1, 0.15, 0.01, -0.02, 0.015]
FD_STEP = 1e-5  # central differences of the float64 reference


def _central(seq, direction):
    return (_loss_ref(THETA + FD_STEP * direction, seq) - _loss_ref(THETA - FD_STEP * direction, seq)) / (2 * FD_STEP)


def test_grad_matches_central_differences():
    seq = _sequence(7, n=1, prior=30.0)
    seq32 = jax.tree_util.tree_map(jnp.float32, seq)  # arguments, not constants: XLA would fold them at compile
    grad = jax.jit(jax.grad(lambda th, s: _loss_jax(th, s, scan=False)))
    g = np.asarray(grad(jnp.asarray(THETA, jnp.float32), seq32))
    assert np.isfinite(g).all()
    fd = np.array([_central(seq, e) for e in np.eye(7)])
    np.testing.assert_allclose(g, fd, rtol=GRAD_RTOL, atol=GRAD_RTOL * np.abs(fd).max())


def test_jvp_through_the_scan_matches_central_differences():
    seq = _sequence(8, n=3, prior=30.0)
    seq32 = jax.tree_util.tree_map(jnp.float32, seq)
    jvp = jax.jit(lambda th, d, s: jax.jvp(lambda x: _loss_jax(x, s), (th,), (d,))[1])
    for direction in np.random.default_rng(0).normal(size=(2, 7)):
        t = float(jvp(jnp.asarray(THETA, jnp.float32), jnp.asarray(direction, jnp.float32), seq32))
        assert np.isfinite(t)
        np.testing.assert_allclose(t, _central(seq, direction), rtol=GRAD_RTOL)


def test_filtering_beats_the_raw_predictions_on_a_noisy_smooth_path():
    """A known smooth SE(3) path, the robot's exact twist, an object that also drifts a little, and noisy
    predictions at the shear network's error level: the filter's error is well below the predictions'."""
    rng = np.random.default_rng(3)
    n, chunk = 144, 12  # run in chunks of the other tests' length: one compiled scan for the file
    t = np.arange(n) * DT
    twists = np.c_[10 * np.sin(t), 6 * np.cos(0.7 * t), 1.0 + 0 * t, 0.2 * np.sin(2 * t), 0.1 + 0 * t, 0.3 * np.cos(t)]
    proc_sd = np.r_[np.full(3, 0.3), np.full(3, np.radians(0.3))]  # per sqrt(s): the object's own drift
    meas_sd = np.r_[np.full(3, 0.6), np.full(3, np.radians(1.3))]  # the notes' shear-network MAE level
    X, truth, Zs = ref.exp(np.r_[1.0, -0.5, 3.0, 0.1, -0.1, 0.05]), [], []
    for tw in twists:
        X = X @ ref.exp(tw * DT) @ ref.exp(rng.normal(size=6) * proc_sd * np.sqrt(DT))
        truth.append(X)
        Zs.append(X @ ref.exp(rng.normal(size=6) * meas_sd))
    R = np.diag(meas_sd**2)
    params = flt.FilterParams.make(process_sd_mm=0.3, process_sd_deg=0.3)
    f32 = lambda a: jnp.asarray(np.asarray(a), jnp.float32)
    belief, means = flt.init(f32(Zs[0]), f32(R)), []
    for k in range(0, n, chunk):
        part = np.s_[k : k + chunk]
        belief, got = run_j(params, belief, f32(twists[part]), f32(np.full(chunk, DT)), f32(Zs[part]),
                            f32(np.broadcast_to(R, (chunk, 6, 6))), jnp.ones(chunk, bool))  # fmt: skip
        means.extend(np.asarray(got.mean))

    def errors(estimates):
        e = np.stack(
            [ref.log(np.linalg.inv(x) @ np.asarray(y, np.float64)) for x, y in zip(truth, estimates, strict=True)]
        )
        return np.linalg.norm(e[20:, :3], axis=1).mean(), np.degrees(np.linalg.norm(e[20:, 3:], axis=1)).mean()

    (raw_mm, raw_deg), (filt_mm, filt_deg) = errors(Zs), errors(means)
    assert filt_mm < FILTER_GAIN * raw_mm and filt_deg < FILTER_GAIN * raw_deg, (raw_mm, filt_mm, raw_deg, filt_deg)


def test_invalid_steps_only_predict_and_bad_params_name_the_field():
    seq = _sequence(4)
    valid = np.arange(12) % 3 != 1  # every third image missing
    _, got = _jax_run(*seq, valid=valid)
    (proc, _, _), _, _, twists, dts, _, _ = seq
    for k in np.flatnonzero(~valid):
        m, c = ref.predict(proc, np.asarray(got.mean[k - 1], np.float64), np.asarray(got.cov[k - 1], np.float64),
                           twists[k], dts[k])  # fmt: skip
        _assert_beliefs_close(got.mean[k], got.cov[k], m, c)
    with pytest.raises(ValueError, match="process_sd_deg"):
        flt.FilterParams.make(process_sd_deg=-1.0)
    with pytest.raises(ValueError, match="prior_sd_mm and prior_sd_deg"):
        flt.FilterParams.make(prior_sd_mm=1.0)
    with pytest.raises(ValueError, match="process_sd_mm"):
        flt.FilterParams.make(process_sd_mm=[0.1, 0.2])
    for bad in (np.eye(3), 2.0 * np.eye(4)):
        with pytest.raises(ValueError, match="prior_mean"):
            flt.FilterParams.make(prior_mean=bad, prior_sd_mm=1.0, prior_sd_deg=1.0)
    p = flt.FilterParams.make(process_sd_mm=[0.1, 0.2, 0.3], process_sd_deg=1.0, prior_sd_mm=2.0, prior_sd_deg=5.0)
    np.testing.assert_allclose(np.diag(np.asarray(p.process_cov)), [0.01, 0.04, 0.09] + [np.radians(1.0) ** 2] * 3,
                               rtol=1e-6)  # fmt: skip
    np.testing.assert_allclose(np.diag(np.asarray(p.prior_prec)), [0.25] * 3 + [np.radians(5.0) ** -2] * 3, rtol=1e-5)
