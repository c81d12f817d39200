"""Shear in the tactile model: zero shear is today's frame bit for bit, a slide moves the contact markers as the
stick-slip model and the pinhole say, a twist turns them about the contact centre, and the shear computed from
MuJoCo poses (metres in; mm and deg out) matches hand-computed values."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_push import geometry
from mjx_push.continuous import pose_shear
from mjx_push.continuous import shear as sh
from mjx_push.tactile import dataset as ds
from mjx_push.tactile import render as rnd

CFG = rnd.RenderConfig()
FLAT = ds.flat_surface()
T_FLAT = ds.flat_contact_transform(jnp.array([3.0, 0.0, 0.0]))  # 3 mm deep, face-on: the contact centre on the axis
PX_TOL = 1e-3  # px: a marker centre against its hand-computed projection (float32 rounding)
MM_TOL = 1e-4  # mm: pin tips against the hand-computed skin displacement
SHEAR_TOL = 2e-3  # mm and deg: shear from poses against the hand computation (float32 of poses ~0.5 m from the origin)
ANTIPARALLEL_COS = -0.98  # every stuck marker's move against the slide: cosine below this
RIGID_TURN_TOL = 1e-4  # rad: spread of the inner ring's turn in the image (one rigid turn)
RADIUS_RTOL = 1e-3  # the inner ring's image radii kept under a twist
MIN_SLIDE_SHIFT_PX = 3.0  # a 0.5 mm slide moves the contact markers by more than this down the image
INNER_MM = 6.0  # markers this close to the contact centre (arc mm) stick fully at 3 mm depth (the contact is ~11)

markers_j = jax.jit(sh.marker_centres, static_argnums=0)


def test_zero_shear_frame_is_todays_frame_bit_for_bit():
    """Through jit with a traced zero shear, as a trial would pass it, against the renderer's shear-free call."""
    T = ds.flat_contact_transform(jnp.array([3.0, 5.0, -4.0]))

    def both(T, key, zeros2, shear):
        return rnd.render(CFG, T, FLAT, zeros2, key), sh.render(CFG, T, FLAT, key, shear)

    today, new = jax.jit(both)(T, jax.random.key(0), jnp.zeros(2), sh.Shear.zero())
    np.testing.assert_array_equal(np.asarray(new), np.asarray(today))
    assert new.dtype == jnp.uint8 and new.shape == (CFG.height_px, CFG.width_px)


def _project(p):
    """The pinhole by hand (camera_roll 0): columns along +y_S, rows along -x_S."""
    depth = p[..., 2] + CFG.camera_offset_mm
    return np.stack([0.5 * CFG.width_px + CFG.focal_px * p[..., 1] / depth,
                     0.5 * CFG.height_px - CFG.focal_px * p[..., 0] / depth], -1)  # fmt: skip


@pytest.mark.parametrize("slide", [(0.5, 0.0), (-0.3, 0.8), (4.0, -3.0)])
def test_slide_moves_the_contact_markers_with_the_object(slide):
    """The tip slides by ``s`` over the object; the skin at the contact centre sticks, so in the sensor frame the
    centre pin moves by ``-L tanh(|s| / L) s / |s|`` (``L`` the slip limit): with the object, against the tip."""
    c0, p0 = (np.asarray(a, np.float64) for a in markers_j(CFG, T_FLAT, FLAT, sh.Shear.zero()))
    c, p = (np.asarray(a, np.float64) for a in markers_j(CFG, T_FLAT, FLAT, sh.Shear.of(*slide)))
    s = np.asarray(slide)
    L = CFG.shear_limit_mm
    lag = -L * math.tanh(np.linalg.norm(s) / L) * s / np.linalg.norm(s)  # the stuck skin's move (x, y), mm
    np.testing.assert_allclose(p[0, :2] - p0[0, :2], lag, atol=MM_TOL)
    np.testing.assert_allclose(p[0, 2], p0[0, 2], atol=MM_TOL)
    np.testing.assert_allclose(c[0], _project(p0[0] + np.r_[lag, 0.0]), atol=PX_TOL)
    np.testing.assert_allclose(c0[0], _project(p0[0]), atol=PX_TOL)
    inner = np.linalg.norm(rnd.marker_rest_uv(CFG), axis=1) < INNER_MM
    d = (p - p0)[inner, :2]
    cos = d @ s / (np.linalg.norm(d, axis=1) * np.linalg.norm(s))
    assert (cos < ANTIPARALLEL_COS).all()  # every stuck marker moves against the slide
    if slide == (0.5, 0.0):
        assert (c - c0)[0, 1] > MIN_SLIDE_SHIFT_PX  # tip "up" (+x_S): the contact markers move down the image by pixels


def test_twist_turns_the_stuck_markers_about_the_contact_centre():
    """A tip twist ``t`` turns the stuck skin by ``-L tanh(t / L)`` about the normal through the contact centre:
    each pin moves by the skin point's rotation ``(R - I) X``, and in the image the inner ring turns rigidly
    about the contact centre's image (the principal point, where the axis meets the image)."""
    t = 2.0
    _, p0 = (np.asarray(a, np.float64) for a in markers_j(CFG, T_FLAT, FLAT, sh.Shear.zero()))
    c, p = (np.asarray(a, np.float64) for a in markers_j(CFG, T_FLAT, FLAT, sh.Shear.of(0.0, 0.0, t)))
    th = -math.radians(CFG.twist_limit_deg * math.tanh(t / CFG.twist_limit_deg))
    X, _, _, _ = rnd.layout.embed(rnd.marker_rest_uv(CFG), CFG.tip_radius_mm)
    R = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    inner = np.linalg.norm(rnd.marker_rest_uv(CFG), axis=1) < INNER_MM
    np.testing.assert_allclose((p - p0)[inner, :2], (X[inner, :2] @ R.T - X[inner, :2]), atol=MM_TOL)
    np.testing.assert_allclose((p - p0)[:, 2], 0.0, atol=MM_TOL)  # a twist moves nothing along the axis
    centre = np.array([0.5 * CFG.width_px, 0.5 * CFG.height_px])
    np.testing.assert_allclose(c[0], centre, atol=PX_TOL)  # the contact centre does not move
    ring = inner & (np.linalg.norm(rnd.marker_rest_uv(CFG), axis=1) > 1.0)
    c0 = _project(p0)
    turn = np.arctan2(*(c - centre)[ring].T[::-1]) - np.arctan2(*(c0 - centre)[ring].T[::-1])
    assert np.all(np.sign(turn) == np.sign(th)) and np.ptp(turn) < RIGID_TURN_TOL  # one rigid turn, the skin's sense
    np.testing.assert_allclose(np.linalg.norm((c - centre)[ring], axis=1), np.linalg.norm((c0 - centre)[ring], axis=1),
                               rtol=RADIUS_RTOL)  # fmt: skip


def test_no_shear_markers_are_todays_markers():
    """No shear gives the renderer's shear-free marker centres exactly, like for like: the default (None: constant
    zeros) against the renderer's call without a twist, a zero ``Shear`` argument (traced zeros) against a traced
    zero twist. A traced zero twist against none at all differs by XLA's fusion only: ulps."""
    markers = jax.jit(rnd.render_markers, static_argnums=0)
    no_twist = markers(CFG, T_FLAT, FLAT, jnp.zeros(2))
    traced_twist = markers(CFG, T_FLAT, FLAT, jnp.zeros(2), jnp.float32(0.0))
    none, zero = markers_j(CFG, T_FLAT, FLAT, None), markers_j(CFG, T_FLAT, FLAT, sh.Shear.zero())
    for got, today in ((none, no_twist), (zero, traced_twist)):
        for a, b in zip(got, today, strict=True):
            np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    np.testing.assert_allclose(np.asarray(zero[0]), np.asarray(no_twist[0]), atol=PX_TOL)


def _touch(T_WS_mm, T_WO_mm, normal_w):
    (ps, qs), (po, qo) = geometry.matrix_mm_to_mujoco(T_WS_mm), geometry.matrix_mm_to_mujoco(T_WO_mm)
    return sh.Touch(ps, qs, po, qo, jnp.asarray(normal_w, jnp.float32))


def _setup():
    """A sensor pointing along world -y, an object turned and placed elsewhere, one rigid motion ``G`` for both."""
    T_WS0 = geometry.pose_to_matrix(jnp.array([400.0, -120.0, 250.0, 90.0, 0.0, 30.0]))
    T_WO0 = geometry.pose_to_matrix(jnp.array([380.0, -160.0, 240.0, 0.0, 0.0, -20.0]))
    G = geometry.pose_to_matrix(jnp.array([30.0, -12.0, 5.0, 2.0, -3.0, 15.0]))
    return T_WS0, T_WO0, G


def test_shear_from_mujoco_poses_matches_the_hand_computation():
    """The tip moves by ``(2, -1, 0.5)`` mm and turns 4 deg about its axis in its first-touch frame while tip and
    object together undergo one rigid motion: only the relative motion counts, in metres in and mm and deg out.
    Face-on and with the normal tilted 20 deg off the axis (its part of the move is taken out), vmapped."""
    T_WS0, T_WO0, G = _setup()
    move = geometry.pose_to_matrix(jnp.array([2.0, -1.0, 0.5, 0.0, 0.0, 4.0]))  # in the first-touch sensor frame
    T_WS = G @ T_WS0 @ move
    firsts, nows, want = [], [], []
    c, s = math.cos(math.radians(4.0)), math.sin(math.radians(4.0))
    Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    for tilt in (0.0, math.radians(20.0)):
        n_S0 = np.array([math.sin(tilt), 0.0, math.cos(tilt)])  # the contact normal in the first-touch frame
        firsts.append(_touch(T_WS0, T_WO0, np.asarray(T_WS0[:3, :3]) @ n_S0))
        nows.append(_touch(T_WS, G @ T_WO0, np.asarray(G[:3, :3] @ T_WS0[:3, :3]) @ n_S0))  # rides with the object
        d_S, n_S = Rz.T @ np.array([2.0, -1.0, 0.5]), Rz.T @ n_S0  # seen from the turned sensor
        d_tan = d_S - (d_S @ n_S) * n_S
        half = math.radians(2.0)
        want.append(np.r_[d_tan[:2], math.degrees(2 * math.atan2(math.sin(half) * n_S[2], math.cos(half)))])
    stack = lambda ts: jax.tree_util.tree_map(lambda *a: jnp.stack(a), *ts)
    got = jax.jit(jax.vmap(sh.shear_from_contact))(stack(firsts), stack(nows))
    got = np.c_[np.asarray(got.slide_mm), np.asarray(got.twist_deg)]
    np.testing.assert_allclose(got, np.stack(want), atol=SHEAR_TOL)
    np.testing.assert_allclose(got[0], [2 * c - s, -2 * s - c, 4.0], atol=SHEAR_TOL)  # face-on: the plain answer


def test_follow_latches_on_first_touch_and_lets_go():
    T_WS0, T_WO0, _ = _setup()
    n_w = np.asarray(T_WS0[:3, 2])
    slide = geometry.pose_to_matrix(jnp.array([1.5, 0.0, 0.0, 0.0, 0.0, 0.0]))
    poses = [T_WS0 @ geometry.pose_to_matrix(jnp.array([0.0, 0.0, -3.0, 0, 0, 0])), T_WS0, T_WS0 @ slide, T_WS0]
    touching = [False, True, True, False]
    first, was, out = _touch(poses[0], T_WO0, n_w), False, []
    step = jax.jit(sh.follow)
    for T, tc in zip(poses, touching, strict=True):
        first, s = step(first, _touch(T, T_WO0, n_w), was, tc)
        was = tc
        out.append(np.asarray(s.slide_mm))
    np.testing.assert_allclose(out[0], 0.0, atol=SHEAR_TOL)  # not touching
    np.testing.assert_allclose(out[1], 0.0, atol=SHEAR_TOL)  # the first touch itself
    np.testing.assert_allclose(out[2], [1.5, 0.0], atol=SHEAR_TOL * 10)  # slid 1.5 mm along x_S since
    np.testing.assert_allclose(out[3], 0.0, atol=SHEAR_TOL)  # contact lost


def test_shear_from_simulated_contact_drives_the_renderer():
    """End to end: a tip that slides 0.5 mm along x_S on the flat surface after touching; the shear from the poses
    moves the centre marker as the slide test's hand computation says."""
    T_WO = jnp.eye(4)
    T_WS0 = T_FLAT  # the object frame is the world here
    T_WS = T_WS0 @ geometry.pose_to_matrix(jnp.array([0.5, 0.0, 0.0, 0.0, 0.0, 0.0]))
    n_w = np.asarray(T_WS0[:3, 2])
    s = jax.jit(sh.shear_from_contact)(_touch(T_WS0, T_WO, n_w), _touch(T_WS, T_WO, n_w))
    np.testing.assert_allclose(np.asarray(s.slide_mm), [0.5, 0.0], atol=SHEAR_TOL * 10)
    _, p0 = markers_j(CFG, T_WS, FLAT, sh.Shear.zero())
    _, p = markers_j(CFG, T_WS, FLAT, s)
    np.testing.assert_allclose(np.asarray(p - p0)[0, :2], [-math.tanh(0.5), 0.0], atol=10 * MM_TOL)


@pytest.mark.parametrize("label", [(3.0, 0.0, 0.0, 1.5, -0.8, 4.0), (2.0, 15.0, -10.0, -2.0, 1.0, -3.0)])
def test_a_labels_shear_is_the_shear_from_contact_of_its_motion(label):
    """A label's shear for the renderer (``pose_shear.to_shear``) is what ``shear_from_contact`` measures when
    the sensor touches at the label's pose without shear and then slides and turns to the label, the object
    still (its frame is the contact frame F here)."""
    z, a, b, dx, dy, tw = label
    T_first = pose_shear.to_matrix(jnp.array([z, a, b, 0.0, 0.0, 0.0]))
    T_now = pose_shear.to_matrix(jnp.array(label))
    n_w = np.array([0.0, 0.0, 1.0])  # F's z axis: the normal into the object
    got = jax.jit(sh.shear_from_contact)(_touch(T_first, jnp.eye(4), n_w), _touch(T_now, jnp.eye(4), n_w))
    want = jax.jit(pose_shear.to_shear)(jnp.array(label))
    np.testing.assert_allclose(np.asarray(got.slide_mm), np.asarray(want.slide_mm), atol=SHEAR_TOL)
    np.testing.assert_allclose(float(got.twist_deg), float(want.twist_deg), atol=SHEAR_TOL)
    if a == 0.0 and b == 0.0:  # face-on: the slide turned back by the twist
        c, s = math.cos(math.radians(tw)), math.sin(math.radians(tw))
        np.testing.assert_allclose(np.asarray(got.slide_mm), [c * dx + s * dy, -s * dx + c * dy], atol=SHEAR_TOL)
