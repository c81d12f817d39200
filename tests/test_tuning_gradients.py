"""Derivatives of the batch-mean tuning objective through the MJX closed loop on the default (elliptic) physics.

Two trials x 8 moves of the blue square with the tactile servo on, float64, three free gains (alignment PD and the
alpha servo's Kp). Forward mode (``jax.jvp`` traced through ``mjx_adapter``) is checked against central differences
of the same realisation at several gain settings, reverse mode against forward mode. Central differences use a step
of 1e-4 in theta: at 1e-3 the step crosses contact and solver events, below 1e-5 the solver's stopping tests make
the value step by ~1e-9 (both measured on this problem).
"""

import jax
import numpy as np
import pytest

from mjx_push.tuning import estimators, spec
from mjx_push.tuning.mjx_problem import MJXProblem

TARGET = [0, 30, 400, 0, 0, 0]
SPEC = {
    "name": "gradients",
    "seed": 1,
    "max_moves": 8,
    "precision": "float64",
    "train": {"surfaces": ["planar"], "starts": ["start1"], "contact_offset_mm": [-10, 10], "target": TARGET},
    "heldout": {"surfaces": ["planar"], "starts": ["start1"], "contact_offset_mm": [0], "target": TARGET},
    "free": {"align_kp": True, "align_kd": True, "kp": ["alpha"]},
    "batch_size": 2,
    "chunk": 2,
    "fast_compile": True,
}
FD_STEP = 1e-4
MIN_COSINE = 0.95


@pytest.fixture(scope="module")
def x64_problem():
    with jax.enable_x64(True):
        pr = MJXProblem(spec.parse_spec(SPEC), log=lambda m: None)
        yield pr, pr.check_rows(2)


def _settings(d):
    rng = np.random.default_rng(0)
    return [np.zeros(d)] + [0.2 * rng.standard_normal(d) for _ in range(2)]


def test_forward_mode_matches_central_differences_on_the_elliptic_cone(x64_problem):
    pr, rows = x64_problem
    assert pr.spec.physics.cone == "elliptic" and pr.has_jvp and rows.n == 2
    for k, theta in enumerate(_settings(pr.param.d)):
        pw = estimators.estimate(pr, "pathwise", theta, rows)
        fd = estimators.estimate(pr, "fd", theta, rows, sigma=FD_STEP, primal_via_jvp=True)
        assert pw.n_bad == 0 and np.all(np.isfinite(pw.grad)), (k, pw.grad)
        assert estimators.cosine(pw.grad, fd.grad) >= MIN_COSINE, (k, pw.grad, fd.grad)
        assert pw.value == pytest.approx(fd.value, rel=1e-6)


def test_reverse_mode_gives_the_forward_mode_gradient(x64_problem):
    """One backward pass per trial, every coordinate at once: the same per-trial derivatives as forward mode."""
    pr, rows = x64_problem
    theta = _settings(pr.param.d)[1]
    fw = estimators.estimate(pr, "pathwise", theta, rows)
    rv = estimators.estimate(pr, "pathwise", theta, rows, reverse=True)
    assert rv.n_bad == 0 and rv.vjp_rows == rows.n and rv.jvp_rows == 0
    # the two are different XLA programs (the backward one recomputes each move): their float64 realisations part
    # by rounding, which the closed loop amplifies to ~2e-5 of the derivatives
    np.testing.assert_allclose(rv.per_trial, fw.per_trial, rtol=1e-4, atol=1e-8)
    assert rv.value == pytest.approx(fw.value, rel=1e-6)
