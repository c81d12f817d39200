"""Simulated TacTip frames: marker layout, geometry response beyond the label, determinism, jit/vmap, shear."""

from types import SimpleNamespace as NS

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_push import contact
from mjx_push.tactile import dataset as ds
from mjx_push.tactile import preprocess as pre
from mjx_push.tactile import render as rnd

CFG = rnd.RenderConfig()
PP = pre.PreprocessParams()
LABEL_TOL = 1e-3  # mm / deg: contact_pose recovers the label of a constructed flat contact
# An edge or corner under the tip must move markers by more than this many pixels
# somewhere (noise-free centres) relative to a flat face at the same label.
MIN_GEOMETRY_SHIFT_PX = 3.0
# ... and change the preprocessed image by this many times more than a nuisance-only change.
MIN_GEOMETRY_OVER_NOISE = 2.0


def _box(x0, x1, y0, y1):
    return NS(vertices_mm=[(x0, y0), (x1, y0), (x1, y1), (x0, y1)], z_min_mm=-50.0, z_max_mm=0.0)


FLAT = ds.flat_surface()
EDGE = contact.prism_set([_box(-150, 0, -150, 150)])  # edge along y at x = 0, object on -x
CORNER = contact.prism_set([_box(-150, 0, -150, 0)])  # corner at the origin

render_j = jax.jit(rnd.render, static_argnums=0)
markers_j = jax.jit(rnd.render_markers, static_argnums=0)


def test_marker_layout():
    assert CFG.n_markers == 127
    uv = rnd.marker_rest_uv(CFG)
    assert uv.shape == (127, 2)
    d = np.linalg.norm(uv[:, None] - uv[None], axis=-1) + np.eye(127) * 1e9
    np.testing.assert_allclose(d.min(1), CFG.marker_pitch_mm, rtol=1e-9)  # every marker has a neighbour at pitch
    p = rnd.marker_rest_positions(CFG)
    r = np.linalg.norm(p, axis=1)
    np.testing.assert_allclose(r, CFG.tip_radius_mm - CFG.pin_length_mm, rtol=1e-6)
    assert p[:, 2].min() > 0  # all on the dome (+z side)
    c, _ = markers_j(CFG, ds.flat_contact_transform(jnp.array([-5.0, 0, 0])), FLAT, jnp.zeros(2))
    c = np.asarray(c)
    x0, y0, x1, y1 = PP.crop
    assert (
        (c[:, 0] > x0 + 10).all()
        and (c[:, 0] < x1 - 10).all()
        and (c[:, 1] > y0 + 10).all()
        and (c[:, 1] < y1 - 10).all()
    )
    span = c.max(0) - c.min(0)
    assert 250 < span.min() and span.max() < 400  # the markers fill the central ~400 x 400 px


@pytest.mark.parametrize("label", [(1.0, 0.0, 0.0), (3.0, 12.0, -7.0), (5.0, -20.0, 20.0)])
def test_flat_contact_label_roundtrip(label):
    T = ds.flat_contact_transform(jnp.array(label))
    pose, _ = contact.contact_pose(T, jnp.eye(4), FLAT)
    np.testing.assert_allclose(np.asarray(pose)[2:5], label, atol=LABEL_TOL)


def test_indentation_matches_flat_geometry():
    """Ray depth through a flat face = depth of the undeformed dome below the face along the inward normal."""
    z = 4.0
    delta = np.asarray(rnd.skin_indentation(CFG, ds.flat_contact_transform(jnp.array([z, 0.0, 0.0])), FLAT))
    assert abs(delta.max() - z) < 1e-3
    # skin at polar angle th is inside by (R cos th - (R - z)) / cos th along the inward normal
    h, X, n, _ = rnd._skin_grid(CFG)
    cos_th = n[..., 2]
    R = CFG.tip_radius_mm
    expect = np.maximum((R * cos_th - (R - z)) / np.where(cos_th > 0.3, cos_th, 1.0), 0.0)
    mask = cos_th > 0.6
    np.testing.assert_allclose(delta[mask], expect[mask], atol=0.02)


@pytest.mark.parametrize("obj", ["edge", "corner"])
def test_edge_and_corner_differ_from_flat_face_at_same_label(obj):
    prisms = EDGE if obj == "edge" else CORNER
    label = jnp.array([4.0, 5.0, -3.0])
    T = ds.flat_contact_transform(label)  # tip centre straight above the edge / corner
    pose_obj, _ = contact.contact_pose(T, jnp.eye(4), prisms)
    np.testing.assert_allclose(np.asarray(pose_obj)[2:5], np.asarray(label), atol=LABEL_TOL)  # same label
    c_flat, _ = markers_j(CFG, T, FLAT, jnp.zeros(2))
    c_obj, _ = markers_j(CFG, T, prisms, jnp.zeros(2))
    shift = np.linalg.norm(np.asarray(c_obj - c_flat), axis=1)
    assert shift.max() > MIN_GEOMETRY_SHIFT_PX, shift.max()
    key = jax.random.key(7)
    im_flat = pre.preprocess_jax(render_j(CFG, T, FLAT, jnp.zeros(2), key), PP)
    im_obj = pre.preprocess_jax(render_j(CFG, T, prisms, jnp.zeros(2), key), PP)
    im_flat2 = pre.preprocess_jax(render_j(CFG, T, FLAT, jnp.zeros(2), jax.random.key(8)), PP)
    geometry_change = float(jnp.abs(im_obj - im_flat).mean())
    nuisance_change = float(jnp.abs(im_flat2 - im_flat).mean())
    assert geometry_change > MIN_GEOMETRY_OVER_NOISE * nuisance_change, (geometry_change, nuisance_change)


def test_deterministic_and_key_dependent():
    T = ds.flat_contact_transform(jnp.array([3.0, 4.0, 2.0]))
    a = render_j(CFG, T, FLAT, jnp.array([0.5, -0.2]), jax.random.key(1))
    b = render_j(CFG, T, FLAT, jnp.array([0.5, -0.2]), jax.random.key(1))
    c = render_j(CFG, T, FLAT, jnp.array([0.5, -0.2]), jax.random.key(2))
    assert a.dtype == jnp.uint8 and a.shape == (480, 640)
    np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    assert np.abs(np.asarray(a, float) - np.asarray(c, float)).mean() > 1.0  # noise / lighting differ
    # pins bright, skin dark
    assert np.percentile(np.asarray(a), 50) < 60 and np.asarray(a).max() > 200


def test_jit_vmap_matches_single():
    labels = jnp.array([[1.5, 0.0, 0.0], [4.0, -15.0, 10.0], [2.5, 8.0, 19.0]])
    T = ds.flat_contact_transform(labels)
    shear = jnp.array([[0.0, 0.0], [1.0, 0.5], [-2.0, 0.0]])
    keys = jax.random.split(jax.random.key(3), 3)
    batch = jax.jit(jax.vmap(rnd.render, in_axes=(None, 0, None, 0, 0)), static_argnums=0)(CFG, T, FLAT, shear, keys)
    for i in range(3):
        single = render_j(CFG, T[i], FLAT, shear[i], keys[i])
        # identical up to rare one-level rounding differences between batched and single float math
        diff = np.abs(np.asarray(batch[i], int) - np.asarray(single, int))
        assert diff.max() <= 1 and (diff > 0).mean() < 1e-3


def test_out_of_contact_is_rest_and_shear_saturates():
    T_free = ds.flat_contact_transform(jnp.array([-2.0, 0.0, 0.0]))
    rest = rnd.project(CFG, jnp.asarray(rnd.marker_rest_positions(CFG), jnp.float32))
    c_free, _ = markers_j(CFG, T_free, FLAT, jnp.array([3.0, 1.0]))
    np.testing.assert_allclose(np.asarray(c_free), np.asarray(rest), atol=1e-3)  # no contact: no shear either
    T = ds.flat_contact_transform(jnp.array([3.0, 0.0, 0.0]))
    c0, _ = markers_j(CFG, T, FLAT, jnp.zeros(2))

    def shift(s):
        c, _ = markers_j(CFG, T, FLAT, jnp.array([s, 0.0]))
        return float(np.abs(np.asarray(c - c0)).max())

    small, big, huge = shift(0.1), shift(5.0), shift(20.0)
    assert 0 < small < 0.2 * big
    assert huge < 1.01 * big  # slipped: past the limit the skin shear stops growing
    # the skin lags the tip: moving the tip +x (image up) moves the contact markers down the image
    c, _ = markers_j(CFG, T, FLAT, jnp.array([1.0, 0.0]))
    assert float(np.asarray(c - c0)[:, 1].mean()) > 0


def test_config_validation_names_field():
    with pytest.raises(ValueError, match="window_px"):
        rnd.RenderConfig(window_px=24)
    with pytest.raises(ValueError, match="marker_max_polar_deg"):
        rnd.RenderConfig(marker_max_polar_deg=95.0)
    with pytest.raises(ValueError, match="n_rings"):
        rnd.RenderConfig(n_rings=0)
