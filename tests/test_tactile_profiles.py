"""Sensor profiles: the ring layout, the franka_tactip profile against its fitted rest layout, the label convention
against the geometry, the traced skin, the data set's adaptive preprocessing against OpenCV, marker tracking."""

import cv2
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_push import contact, geometry
from mjx_push.tactile import (
    adaptive,
    cnn,
    domain,
    fit_profile,
    layout,
    markers,
    profiles,
    sim2real,
    train,
    train_report,
)
from mjx_push.tactile import dataset as ds
from mjx_push.tactile import render as rnd

FRANKA = profiles.get("franka_tactip")
REST_TOL_PX = 1e-2  # the profile's rest markers on the fitted ring model (float32 projection)
LABEL_TOL_MM = 1e-3  # contact depth of a constructed pose (sphere tracing of a flat face, float32)
SKIN_TOL_PX = 1e-3  # traced skin of the config's values vs the config's constants (float32)
TRACK_TOL_PX = 0.5  # tracked blob centres vs the drawn ones (discs rasterised at integer pixels)
# The shipped rendered-only network on fresh renders: its validation MAE is about 0.23 mm and 2 deg.
SIM_NET_TOL = (0.8, 6.0, 6.0)


def test_ring_layout_counts_and_spacing():
    uv = layout.ring_lattice(10, phase_deg=30.0)
    assert len(uv) == layout.n_markers(10) == 331
    r = np.hypot(uv[:, 0], uv[:, 1])
    for k in range(1, 11):
        ring = np.isclose(r, k)
        assert ring.sum() == 6 * k
    first = uv[1]  # ring 1 starts at the phase
    np.testing.assert_allclose(np.degrees(np.arctan2(first[1], first[0])), 30.0, atol=1e-9)
    assert FRANKA.render.n_markers == 331 and rnd.RenderConfig().n_markers == 127


def test_franka_rest_layout_is_the_fitted_ring_model():
    """Camera roll, ring phase, principal point and distance put the rendered rest markers on the fit's rings."""
    p = profiles.FRANKA_REST
    model = fit_profile.ring_model(
        np.array(
            [
                *p["centre_px"],
                p["focal_px"],
                p["distance_ratio"],
                np.radians(p["ring_pitch_deg"]),
                np.radians(p["spoke_deg"]),
            ]
        )
    )
    from mjx_push.tactile import compare_real

    np.testing.assert_allclose(compare_real.rest_layout(FRANKA), model, atol=REST_TOL_PX)


@pytest.mark.parametrize("label", [(2.0, 0.0, 0.0), (4.0, 20.0, -10.0), (1.0, -15.0, 18.0)])
def test_label_convention_is_a_tilt_about_the_pivot(label):
    """The data set's pose, built as a turn about the pivot, presses the tip ``profile.depth`` deep."""
    prof = profiles.SensorProfile("p", "", rnd.RenderConfig(), None, pivot_mm=12.0, z_offset_mm=0.3)
    z, rx, ry = label
    R = rnd.RenderConfig().tip_radius_mm
    # Pivot frame P at depth z + offset on the surface normal, turned by (Rx, Ry); the tip centre sits pivot_mm
    # behind P along the sensor axis, and at zero tilt the tip just touches at z = -offset.
    T_OP = geometry.compose(
        geometry.make_transform(geometry.rot_x(jnp.float32(jnp.pi)), jnp.array([0.0, 0.0, R - 12.0], jnp.float32)),
        geometry.pose_to_matrix(jnp.array([0.0, 0.0, z + 0.3, rx, ry, 0.0], jnp.float32)),
    )
    T_OS = geometry.compose(T_OP, geometry.make_transform(jnp.eye(3), jnp.array([0.0, 0.0, -12.0], jnp.float32)))
    pose, _ = contact.contact_pose(T_OS, jnp.eye(4), ds.flat_surface())
    np.testing.assert_allclose(float(pose[2]), float(prof.depth(jnp.array(label))), atol=LABEL_TOL_MM)
    np.testing.assert_allclose(np.asarray(pose[3:5]), label[1:], atol=1e-3)
    back = prof.to_label(prof.to_contact(jnp.array(label)))
    np.testing.assert_allclose(np.asarray(back), label, atol=1e-5)


def test_traced_skin_equals_the_config():
    cfg = FRANKA.render
    T = ds.flat_contact_transform(jnp.array([4.0, 10.0, -5.0]), cfg.tip_radius_mm)
    a, _ = rnd.render_markers(cfg, T, ds.flat_surface(), jnp.array([1.0, -2.0]), 2.0)
    b, _ = rnd.render_markers(cfg, T, ds.flat_surface(), jnp.array([1.0, -2.0]), 2.0, rnd.Skin.of(cfg))
    np.testing.assert_allclose(np.asarray(a), np.asarray(b), atol=SKIN_TOL_PX)
    soft, _ = rnd.render_markers(cfg, T, ds.flat_surface(), jnp.array([1.0, -2.0]), 2.0, rnd.Skin.of(cfg).scaled(0.5))
    T_free = ds.flat_contact_transform(jnp.array([-5.0, 0, 0]))
    rest, _ = rnd.render_markers(cfg, T_free, ds.flat_surface(), jnp.zeros(2))
    assert np.abs(np.asarray(soft - rest)).max() > 1.2 * np.abs(np.asarray(a - rest)).max()  # softer: moves more


def _frames(n=3, seed=0):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        f = rng.normal(60, 20, (480, 640)) + (rng.uniform(size=(480, 640)) < 0.01) * 150
        out.append(cv2.GaussianBlur(f.clip(0, 255).astype(np.uint8), (5, 5), 1.5))
    cfg = FRANKA.render
    T = ds.flat_contact_transform(jnp.array([3.0, 5.0, 5.0]), cfg.tip_radius_mm)
    out.append(np.asarray(rnd.render(cfg, T, ds.flat_surface(), jnp.array([1.0, 0.0]), jax.random.PRNGKey(1))))
    return out


def test_adaptive_threshold_equals_opencv():
    p = adaptive.AdaptiveParams()
    for frame in _frames():
        np.testing.assert_array_equal(np.asarray(adaptive.binary_jax(frame, p)) > 0.5, adaptive.binary_cv(frame, p) > 0)
        np.testing.assert_allclose(np.asarray(adaptive.process_jax(frame, p)), adaptive.process_cv(frame, p), atol=1e-5)
    frame = _frames()[0]
    lo = np.asarray(adaptive.binary_jax(frame, p, jnp.float32(2.0))).mean()  # the offset is traced: more with more
    hi = np.asarray(adaptive.binary_jax(frame, p, jnp.float32(9.0))).mean()
    assert hi > lo
    cv = cv2.adaptiveThreshold(frame[20:460, 105:550].copy(), 255, cv2.ADAPTIVE_THRESH_MEAN_C, cv2.THRESH_BINARY, 61, 9)
    count = (np.asarray(adaptive.binary_jax(frame, p, jnp.float32(9.0))) > 0.5).sum()
    assert count == (cv[adaptive.circle_mask(cv.shape, 230)] > 0).sum()


def test_adaptive_params_from_the_data_sets_json_and_errors():
    d = {"type": "standard", "thresh": [61, 5], "circle_mask_radius": 230, "bbox": [105, 20, 550, 460]}
    assert adaptive.AdaptiveParams.from_dataset_json(d) == adaptive.AdaptiveParams()
    with pytest.raises(ValueError, match="block=60: must be an odd int"):
        adaptive.AdaptiveParams(block=60)
    with pytest.raises(ValueError, match="bbox=.*inside the frame"):
        adaptive.AdaptiveParams(bbox=(0, 0, 700, 100))
    with pytest.raises(ValueError, match="no 'thresh'"):
        adaptive.AdaptiveParams.from_dataset_json({"bbox": [0, 0, 10, 10]})


def test_tracking_follows_markers_moved_beyond_half_a_pitch():
    """Coherent drift finds each marker's own blob where nearest-neighbour matching takes its neighbour's."""
    rest = np.asarray(layout.ring_lattice(6)) * 20.0 + 150.0
    centre = rest[0]
    r = np.linalg.norm(rest - centre, axis=1, keepdims=True)
    moved = rest + (rest - centre) * 0.14 * np.exp(-((r / 80.0) ** 2)) + np.array([6.0, -4.0])  # up to ~0.6 pitch
    img = np.zeros((300, 300), np.uint8)
    for x, y in np.round(moved).astype(int):
        cv2.circle(img, (int(x), int(y)), 5, 255, -1)
    got = markers.track(rest, img, pitch_px=20.0)
    np.testing.assert_allclose(got, np.round(moved), atol=TRACK_TOL_PX)
    from scipy.spatial import cKDTree

    _, nn = cKDTree(moved).query(rest)
    assert (nn != np.arange(len(rest))).sum() > 5  # the naive match would be wrong here


def test_label_sampler_draws_the_data_sets_discs():
    lab = domain.LabelSampler().sample(4000, 0)
    assert lab.shape == (4000, 6) and lab[:, 0].min() >= 0.5 and lab[:, 0].max() <= 6.0
    tilt, shear = np.hypot(lab[:, 1], lab[:, 2]), np.hypot(lab[:, 3], lab[:, 4])
    assert tilt.max() <= 25.2 and shear.max() <= 5.0 and np.abs(lab[:, 5]).max() <= 5.0
    assert abs(np.mean(tilt < 25.2 / 2) - 0.25) < 0.03  # uniform over the disc: a quarter inside half the radius


def test_shipped_sim_network_matches_the_profile_and_reads_its_renders():
    """franka_tactip_sim was trained on this profile's renders: same renderer and label convention, and it reads
    fresh renders (other seed, no randomisation) about as well as its validation set."""
    graphdef, state, meta = train.load_checkpoint(sim2real.SIM_CHECKPOINT)
    assert meta["profile"] == "franka_tactip"
    assert meta["render"] == train_report.cfg_dict(FRANKA.render)
    assert meta["label_convention"] == {"pivot_mm": FRANKA.pivot_mm, "z_offset_mm": FRANKA.z_offset_mm}
    labels6 = domain.LabelSampler().sample(16, 12345)
    images = domain.render_set(FRANKA, labels6, 777, domain.NO_RANDOMISATION, batch=16)
    pred = np.asarray(cnn.predict(graphdef, state, images.astype(np.float32) / 255.0))
    mae = np.abs(pred - labels6[:, :3]).mean(0)
    assert np.all(mae < SIM_NET_TOL), mae
