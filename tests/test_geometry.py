"""SE(3) helpers against transforms3d (the paper's own Euler library), incl. near gimbal lock."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import transforms3d.axangles as t3a
import transforms3d.euler as t3e
from hypothesis import given, settings
from hypothesis import strategies as st

from mjx_push import frames
from mjx_push import geometry as g

ROT_TOL_F64 = 1e-12  # rotation-matrix entries, float64
ROT_TOL_F32 = 5e-6  # rotation-matrix entries, float32 (~40 eps: angles of up to pi round to ~1e-7 rad)
MM_TOL_F32 = 1e-3  # translation, mm, float32 with |t| ~ 1e3 mm


def _ref_matrix(p):
    T = np.eye(4)
    T[:3, :3] = t3e.euler2mat(*np.deg2rad(p[3:]), "sxyz")
    T[:3, 3] = p[:3]
    return T


angle = st.floats(-180, 180)
near_lock = st.floats(1e-9, 1e-2)


@settings(max_examples=200, deadline=None)
@given(st.tuples(st.floats(-500, 500), st.floats(-500, 500), st.floats(-500, 500), angle, st.floats(-90, 90), angle))
def test_pose_to_matrix_matches_transforms3d(p):
    p = np.array(p)
    with jax.enable_x64(True):
        T = np.asarray(g.pose_to_matrix(jnp.asarray(p, jnp.float64)))
    np.testing.assert_allclose(T, _ref_matrix(p), atol=ROT_TOL_F64 * 1e3)


@settings(max_examples=300, deadline=None)
@given(angle, st.floats(-89.999, 89.999), angle)
def test_matrix_to_pose_matches_transforms3d_away_from_lock(a, b, c):
    R = t3e.euler2mat(*np.deg2rad([a, b, c]), "sxyz")
    with jax.enable_x64(True):
        e = np.asarray(g.matrix_to_euler(jnp.asarray(R)))
    ref = np.array(t3e.mat2euler(R, "sxyz"))
    # Angles agree modulo 2*pi; compare the reconstructed matrices too.
    d = (e - ref + np.pi) % (2 * np.pi) - np.pi
    np.testing.assert_allclose(d, 0, atol=1e-7)
    np.testing.assert_allclose(t3e.euler2mat(*e, "sxyz"), R, atol=ROT_TOL_F64)


@settings(max_examples=300, deadline=None)
@given(angle, st.sampled_from([-1.0, 1.0]), near_lock, angle)
def test_matrix_round_trip_near_gimbal_lock(a, sign, delta, c):
    """At beta -> +-90 deg only alpha -+ gamma is defined; the matrix must still round-trip."""
    b = sign * (np.pi / 2 - delta)
    R = t3e.euler2mat(np.deg2rad(a), b, np.deg2rad(c), "sxyz")
    with jax.enable_x64(True):
        e = np.asarray(g.matrix_to_euler(jnp.asarray(R)))
    np.testing.assert_allclose(t3e.euler2mat(*e, "sxyz"), R, atol=ROT_TOL_F64)
    e32 = np.asarray(g.matrix_to_euler(jnp.asarray(R, jnp.float32)), np.float64)
    np.testing.assert_allclose(t3e.euler2mat(*e32, "sxyz"), R, atol=ROT_TOL_F32)


def test_work_frame_exact_lock_round_trip_float32():
    T = g.pose_to_matrix(jnp.asarray(frames.WORK_FRAME_POSE, jnp.float32))
    np.testing.assert_allclose(np.asarray(g.pose_to_matrix(g.matrix_to_pose(T))), np.asarray(T), atol=ROT_TOL_F32 * 1e3)
    np.testing.assert_allclose(np.asarray(T), _ref_matrix(np.array(frames.WORK_FRAME_POSE)), atol=MM_TOL_F32)
    # The work frame's axes in base coordinates (NOTES.md): x_w up, y_w = -y_b, z_w = x_b.
    np.testing.assert_allclose(np.asarray(T[:3, :3]), [[0, 0, 1], [0, -1, 0], [1, 0, 0]], atol=ROT_TOL_F32)


@pytest.mark.parametrize(
    "p",
    [np.zeros(6), np.array([1.0, 2, 3, 0, 90, 0]), np.array([1.0, 2, 3, 0, -90, 0]), np.array(frames.WORK_FRAME_POSE)],
)
def test_gradients_finite_at_identity_and_lock(p):
    def f(q):
        return jnp.sum(g.matrix_to_pose(g.pose_to_matrix(q)) ** 2) + jnp.sum(
            g.matrix_to_quat(g.pose_to_matrix(q)[:3, :3])
        )

    gr = jax.grad(f)(jnp.asarray(p, jnp.float32))
    assert np.all(np.isfinite(np.asarray(gr)))
    _, tangent = jax.jvp(
        lambda q: g.matrix_to_pose(g.pose_to_matrix(q)), (jnp.asarray(p, jnp.float32),), (jnp.ones(6),)
    )
    assert np.all(np.isfinite(np.asarray(tangent)))


def test_inverse_compose_batched_and_vmapped():
    rng = np.random.default_rng(0)
    p = np.concatenate([rng.uniform(-100, 100, (5, 3, 3)), rng.uniform(-180, 180, (5, 3, 3))], -1)
    T = g.pose_to_matrix(jnp.asarray(p, jnp.float32))
    eye = np.broadcast_to(np.eye(4), (5, 3, 4, 4))
    np.testing.assert_allclose(np.asarray(g.compose(T, g.inverse(T))), eye, atol=1e-4)
    v = jax.vmap(jax.vmap(g.pose_inverse))(jnp.asarray(p, jnp.float32))
    for i in range(5):
        for j in range(3):
            ref = np.linalg.inv(_ref_matrix(p[i, j]))
            np.testing.assert_allclose(np.asarray(g.pose_to_matrix(v[i, j])), ref, atol=1e-3)


@settings(max_examples=100, deadline=None)
@given(
    st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1)).filter(lambda v: np.linalg.norm(v) > 1e-3),
    st.floats(0, np.pi),
)
def test_rotvec_against_axangle(axis, theta):
    axis = np.array(axis) / np.linalg.norm(axis)
    R = t3a.axangle2mat(axis, theta)
    with jax.enable_x64(True):
        np.testing.assert_allclose(np.asarray(g.rotvec_to_matrix(jnp.asarray(axis * theta))), R, atol=1e-10)
        rv = np.asarray(g.matrix_to_rotvec(jnp.asarray(R)))
    np.testing.assert_allclose(
        t3a.axangle2mat(rv, np.linalg.norm(rv)) if np.linalg.norm(rv) > 0 else np.eye(3), R, atol=1e-7
    )
    assert np.linalg.norm(rv) <= np.pi + 1e-9


def test_quaternion_round_trip_including_half_turns():
    for R in [
        np.eye(3),
        np.diag([1.0, -1, -1]),
        np.diag([-1.0, 1, -1]),
        np.diag([-1.0, -1, 1]),
        t3e.euler2mat(0.3, -1.2, 2.9, "sxyz"),
    ]:
        q = g.matrix_to_quat(jnp.asarray(R, jnp.float32))
        np.testing.assert_allclose(np.asarray(g.quat_to_matrix(q)), R, atol=ROT_TOL_F32)
