"""Gradient estimators and the estimator check on a cheap analytic problem, and the smooth loss."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_push.tuning import check, estimators, loss, spec
from mjx_push.tuning.toy import ToyProblem

SPEC = spec.parse_spec(
    {
        "train": {"starts": ["start1"]},
        "heldout": {"starts": ["start2"]},
        "free": {"align_kp": True},
        # auto tries pathwise first here (the order these checks were written for; a spec may name it)
        "estimator": {"sigma": 0.05, "pairs": 64, "prefer": ["pathwise", "smoothed"]},
        "check": {"settings": 3, "trials": 16, "pairs": 64, "radius": 0.3},
    }
)


@pytest.mark.parametrize("n_sets", [1, 3])
def test_estimators_agree_with_central_fd_on_a_smooth_problem(n_sets):
    pr = ToyProblem(d=3, n_sets=n_sets, wobble=0.2)
    rows = pr.check_rows(24)
    theta = np.random.default_rng(0).normal(0, 0.3, pr.param.d)
    fd = estimators.estimate(pr, "fd", theta, rows, sigma=1e-2)
    pw = estimators.estimate(pr, "pathwise", theta, rows)
    rev = estimators.estimate(pr, "pathwise", theta, rows, reverse=True)
    sm = estimators.estimate(pr, "smoothed", theta, rows, sigma=0.05, pairs=128, rng=np.random.default_rng(1))
    np.testing.assert_allclose(pw.grad, fd.grad, rtol=2e-3, atol=2e-3)
    np.testing.assert_allclose(rev.grad, pw.grad, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(rev.per_trial, pw.per_trial, rtol=1e-5, atol=1e-6)
    assert rev.vjp_rows == rows.n and rev.jvp_rows == 0 and rev.value == pytest.approx(pw.value, rel=1e-6)
    assert estimators.cosine(sm.grad, fd.grad) > 0.97
    assert estimators.rel_error(sm.grad, fd.grad) < 0.25
    # Rows only for the coordinates a trial depends on (its gain set's block).
    assert pw.jvp_rows == rows.n * 3 and fd.rows == 2 * rows.n * 3 and sm.rows == 2 * 128 * rows.n
    assert pw.value == pytest.approx(float(np.mean(pr.evaluate(np.tile(theta, (rows.n, 1)), rows).loss)), rel=1e-6)


def test_check_accepts_pathwise_on_a_smooth_problem():
    c = check.run_check(ToyProblem(d=3), SPEC, log=lambda m: None)
    assert c["chosen"] == "pathwise" and c["pathwise_passes"], check.format_check(c)
    assert len(c["settings"]) == 3
    for e in c["settings"]:
        assert e["pathwise"]["cosine"] > 0.999 and e["fd_small_cosine"] > 0.999
    assert c["cost"]["fd"]["rows_per_gradient"] == 2 * 16 * 3


def test_check_rejects_pathwise_where_the_objective_jumps():
    """Piecewise-constant jumps (a stand-in for contact events): pathwise misses their slope, FD sees it."""
    c = check.run_check(ToyProblem(d=3, jump=1.5, steps=40.0), SPEC, log=lambda m: None)
    assert c["chosen"] == "smoothed" and not c["pathwise_passes"], check.format_check(c)
    assert c["smoothed_passes"]
    assert min(e["smoothed"]["cosine"] for e in c["settings"]) > 0.9


def test_auto_follows_the_measured_order(tmp_path):
    """auto trains with the first estimator of the evidence's order that passes, not a fixed one."""
    smooth = ToyProblem(d=3)
    first_smoothed = SPEC.replace(estimator=SPEC.estimator.model_copy(update={"prefer": ("smoothed", "pathwise")}))
    c = check.run_check(smooth, first_smoothed, log=lambda m: None)
    assert c["chosen"] == "smoothed" and c["pathwise_passes"] and c["order"] == ["smoothed", "pathwise"]
    f = tmp_path / "se.json"
    measured = {"ranking": ["smoothed_pathwise", "smoothed"], "device": "cpu", "date": "2026-12-24"}
    f.write_text(json.dumps({**measured, "command": "python benchmarks/sample_efficiency.py --tiny"}))
    from_file = SPEC.replace(estimator=SPEC.estimator.model_copy(update={"prefer": None, "evidence": str(f)}))
    c = check.run_check(smooth, from_file, log=lambda m: None)
    assert c["order"] == ["smoothed_pathwise", "smoothed", "pathwise"] and c["chosen"] == "smoothed_pathwise"
    assert "smoothed_pathwise" in c["settings"][0] and "se.json, cpu, 2026-12-24" in c["order_source"]
    assert c["order_source"].startswith("measured: ")
    unmeasured = tmp_path / "order.json"  # an order no benchmark wrote is followed, and not called a measurement
    unmeasured.write_text(json.dumps(measured))
    spec = SPEC.replace(estimator=SPEC.estimator.model_copy(update={"prefer": None, "evidence": str(unmeasured)}))
    assert check.unchecked(spec)["chosen"] == "smoothed_pathwise"
    assert check.run_check(smooth, spec, log=lambda m: None)["order_source"].startswith("not measured: ")
    jumps = check.run_check(ToyProblem(d=3, jump=1.5, steps=40.0), from_file, log=lambda m: None)
    assert jumps["chosen"] == "smoothed" and "smoothed_pathwise failed" in jumps["reason"]
    assert check.unchecked(from_file)["chosen"] == "smoothed_pathwise"


def test_snr_and_cosine_ceiling():
    g = estimators.GradResult("x", 0.0, np.array([3.0, 4.0]), np.array([0.0, 0.0]), 0, 0, 0)
    noisy = estimators.GradResult("y", 0.0, np.array([3.0, 4.0]), np.array([3.0, 4.0]), 0, 0, 0)
    assert estimators.snr(g) == np.inf and estimators.snr(noisy) == pytest.approx(1.0)
    assert estimators.cosine_ceiling(g, g) == pytest.approx(1.0)
    assert estimators.cosine_ceiling(noisy, g) == pytest.approx(0.0)  # all of |g_y| is its noise
    half = estimators.GradResult("z", 0.0, np.array([3.0, 4.0]), np.array([0.0, 5.0 * np.sqrt(0.75)]), 0, 0, 0)
    assert estimators.cosine_ceiling(half, g) == pytest.approx(0.5)  # signal^2 = 25 - 18.75, sqrt(6.25 * 25) / 25


def test_check_says_when_its_reference_is_noise():
    """Where the batch-mean gradient is ~0 but trials disagree, FD's SNR is < 1 and the check says so."""
    pr = ToyProblem(d=3, wobble=0.0)
    ids = pr.check_rows(16).trial
    pr.c = pr.c.at[ids].set(pr.c[ids] - pr.c[ids].mean(0))  # the check rows' mean gradient at theta = 0 is 0
    c = check.run_check(pr, SPEC, log=lambda m: None)
    first = c["settings"][0]
    assert first["fd_snr"] < 0.2 and 0 in c["noisy_reference_settings"]
    assert first["smoothed"]["cosine_ceiling"] < 0.3
    assert "mostly noise" in c["reason"]
    assert all(e["fd_snr"] > 1 for e in c["settings"][1:])  # away from theta = 0 the slope stands out


def test_smoothed_estimate_is_unbiased_for_a_quadratic():
    pr = ToyProblem(d=2, wobble=0.0)
    rows = pr.check_rows(8)
    theta = np.array([0.2, -0.1])
    exact = estimators.estimate(pr, "pathwise", theta, rows).grad
    draws = np.stack(
        [
            estimators.estimate(pr, "smoothed", theta, rows, sigma=0.3, pairs=16, rng=np.random.default_rng(s)).grad
            for s in range(20)
        ]
    )
    se = draws.std(0, ddof=1) / np.sqrt(len(draws))
    assert np.all(np.abs(draws.mean(0) - exact) < 4 * se + 1e-6), (draws.mean(0), exact, se)


LP = loss.LossParams(jnp.array(1.0), jnp.array(1.0), jnp.array(5.0))


def _comps(d, y, active, r=20.0, M=10):
    return np.asarray(
        loss.components(
            jnp.asarray(d, jnp.float32), jnp.asarray(y, jnp.float32), jnp.asarray(active), jnp.asarray(r), M, LP
        )
    )


def test_loss_reached_and_unreached():
    # Reached at move 4 (d < 20); later moves are frozen ghosts (inactive).
    d = [40, 32, 25, 17, 12, 9, 5, 3, 1, 0]
    y = [9, 8, 6, 2.5, 0, 0, 0, 0, 0, 0]
    act = [True] * 4 + [False] * 6
    y_term, hinge, moves, fail, d_soft = _comps(d, y, act)
    assert fail == 0.0 and hinge == 0.0
    assert y_term == pytest.approx(2.5, abs=0.01) and moves == pytest.approx(0.4, abs=0.01)
    assert d_soft == pytest.approx(17.0, abs=0.01)
    # Never reached: closest approach 30 mm, 10 mm short.
    y_term, hinge, moves, fail, d_soft = _comps([60, 45, 35, 30, 31, 33, 36, 40, 45, 50], [5] * 10, [True] * 10)
    assert 29.0 < d_soft < 30.0 and hinge == pytest.approx(d_soft - 20 - 0.5, abs=1e-4)
    assert fail == pytest.approx(1 - np.exp(-hinge / 5), abs=1e-5)
    assert moves == pytest.approx((4 + fail * 6) / 10, abs=0.01)  # closest approach at move 4
    assert y_term == pytest.approx((1 - fail) * 5 + fail * 20, abs=0.01)


def test_loss_is_continuous_at_the_stop_radius_and_masks_nan():
    w = loss.weights(spec.LossSpec())
    base = np.array([40.0, 30.0, 25.0, 21.0, 22.0, 23.0, 24.0, 25.0, 26.0, 27.0])
    y = np.full(10, 3.0)
    just_in = base.copy()
    just_in[3] = 19.9
    act_in = [True] * 4 + [False] * 6
    L_in = _comps(just_in, y, act_in) @ w
    just_out = base.copy()
    just_out[3] = 20.1
    L_out = _comps(just_out, y, [True] * 10) @ w
    assert abs(L_in - L_out) < 0.6, (L_in, L_out)  # a hard success indicator would jump by fail_weight = 10
    # A diverged trial: NaN after move 2 must not reach the loss or its tangent.
    d = jnp.array([40.0, 35.0, jnp.nan, jnp.nan, 0, 0, 0, 0, 0, 0])
    f = lambda s: loss.components(
        d * s,
        jnp.full(10, 1.0) * s,
        jnp.array([True] * 4 + [False] * 6),  # noqa: E731
        jnp.array(20.0),
        10,
        LP,
    )
    val, tan = jax.jvp(f, (jnp.array(1.0),), (jnp.array(1.0),))
    assert np.all(np.isfinite(np.asarray(val))) and np.all(np.isfinite(np.asarray(tan)))


class _NaNRows(ToyProblem):
    """A toy whose first row's derivative (forward or reverse) is NaN, as a diverged trial's can be."""

    def evaluate_jvp(self, theta_rows, tangent_rows, rows, smoothing=None):
        ev, d = super().evaluate_jvp(theta_rows, tangent_rows, rows, smoothing)
        d[rows.trial == rows.trial[0]] = np.nan
        return ev, d

    def evaluate_grad(self, theta_rows, rows, smoothing=None):
        ev, g = super().evaluate_grad(theta_rows, rows, smoothing)
        g[0] = np.nan
        return ev, g


@pytest.mark.parametrize("reverse", [False, True])
def test_non_finite_derivatives_are_masked_and_counted(reverse):
    """A trial with a NaN derivative drops out of the mean (counted in n_bad); the rest is the clean mean."""
    pr, clean = _NaNRows(d=3), ToyProblem(d=3)
    rows = pr.check_rows(8)
    theta = np.full(3, 0.1)
    got = estimators.estimate(pr, "pathwise", theta, rows, reverse=reverse)
    ref = estimators.estimate(clean, "pathwise", theta, rows.take(np.arange(1, rows.n)), reverse=reverse)
    assert got.n_bad == 1 and np.all(np.isfinite(got.grad))
    np.testing.assert_allclose(got.grad, ref.grad, rtol=1e-6)
