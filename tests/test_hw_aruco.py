"""ArUco tracking on synthetic images rendered at known poses."""

import cv2
import numpy as np
import pytest
import transforms3d.axangles as ax

from mjx_push.hardware.aruco import (
    MarkerDetector,
    ObjectTracker,
    TrackingCamera,
    marker_centre_pixel,
    marker_object_points,
)

K = np.array([[800.0, 0.0, 320.0], [0.0, 800.0, 240.0], [0.0, 0.0, 1.0]])
L = 25.0
MARKER_PX = 600
SUPERSAMPLE = 4


def transform(axis, deg, t):
    T = np.eye(4)
    T[:3, :3] = ax.axangle2mat(axis, np.radians(deg))
    T[:3, 3] = t
    return T


# Camera 600 mm above the table looking down, in the base frame.
T_BASE_CAMERA = transform([1, 0, 0], 180.0, [-100.0, -330.0, 600.0])


def render(markers, shape=(480, 640)):
    """White image with ArUco markers {id: T_camera_marker} at their projected corners.

    Rendered at SUPERSAMPLE x the resolution and area-averaged down, so pixels
    integrate the scene as a camera's do (pixel centres at integer coordinates).
    """
    s = SUPERSAMPLE
    Ks = K.copy()
    Ks[:2, :2] *= s
    Ks[:2, 2] = s * K[:2, 2] + (s - 1) / 2.0
    big = (shape[1] * s, shape[0] * s)
    img = np.full(big[::-1], 255, np.uint8)
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50)
    S = MARKER_PX
    src = np.float32([[-0.5, -0.5], [S - 0.5, -0.5], [S - 0.5, S - 0.5], [-0.5, S - 0.5]])
    for marker_id, T in markers.items():
        tag = cv2.aruco.generateImageMarker(dictionary, marker_id, S)
        dst, _ = cv2.projectPoints(marker_object_points(L), cv2.Rodrigues(T[:3, :3])[0], T[:3, 3], Ks, np.zeros(5))
        H = cv2.getPerspectiveTransform(src, dst.reshape(4, 2).astype(np.float32))
        img = np.minimum(img, cv2.warpPerspective(tag, H, big, flags=cv2.INTER_LINEAR, borderValue=255))
    small = cv2.resize(img, (shape[1], shape[0]), interpolation=cv2.INTER_AREA)
    return cv2.cvtColor(small, cv2.COLOR_GRAY2BGR)


def angle_deg(Ra, Rb):
    return np.degrees(ax.mat2axangle(Ra.T @ Rb)[1])


def facing_camera(axis, tilt_deg, t):
    """Marker at ``t`` (camera frame, mm), its face turned to the camera and tilted by ``tilt_deg``."""
    return transform([1, 0, 0], 180.0, t) @ transform(axis, tilt_deg, [0, 0, 0])


# About 36 px per marker, like a 640x480 camera half a metre away.
TRUE = {
    3: facing_camera([0.3, 1.0, 0.0], 25.0, [-40.0, 20.0, 550.0]),
    7: facing_camera([1.0, -0.2, 0.5], 30.0, [45.0, -30.0, 560.0]),
    11: facing_camera([1.0, 1.0, 0.0], 45.0, [60.0, 40.0, 540.0]),
}


@pytest.fixture(scope="module")
def camera():
    return TrackingCamera(K=K, dist=np.zeros(5), T_base_camera=T_BASE_CAMERA)


@pytest.fixture(scope="module")
def image():
    return render(TRUE)


def test_pose_within_1mm_1deg(camera, image):
    obs = MarkerDetector(camera).detect(image)
    assert sorted(obs) == [3, 7, 11]
    for i, o in obs.items():
        T_true = T_BASE_CAMERA @ TRUE[i]
        assert np.linalg.norm(o.T_base_marker[:3, 3] - T_true[:3, 3]) < 1.0
        assert angle_deg(o.T_base_marker[:3, :3], T_true[:3, :3]) < 1.0
        np.testing.assert_allclose(o.T_camera_marker[:3, :3], TRUE[i][:3, :3], atol=0.02)
        assert o.reprojection_error_px < 0.1 and not o.depth_used


def test_pose_with_blur_and_noise(camera, image):
    rng = np.random.default_rng(1)
    blurred = cv2.GaussianBlur(image, (0, 0), 0.7).astype(np.float64)
    noisy = np.clip(0.7 * blurred + 40.0 + rng.normal(0.0, 4.0, image.shape), 0, 255).astype(np.uint8)
    obs = MarkerDetector(camera).detect(noisy)
    assert sorted(obs) == [3, 7, 11]
    for i, o in obs.items():
        assert np.linalg.norm(o.T_camera_marker[:3, 3] - TRUE[i][:3, 3]) < 1.0
        assert angle_deg(o.T_camera_marker[:3, :3], TRUE[i][:3, :3]) < 1.0


def test_edge_refinement_beats_aruco_corners(camera, image):
    raw = MarkerDetector(camera, edge_refine=False).detect(image)
    for i, o in MarkerDetector(camera).detect(image).items():
        T = TRUE[i]
        true, _ = cv2.projectPoints(marker_object_points(L), cv2.Rodrigues(T[:3, :3])[0], T[:3, 3], K, np.zeros(5))
        err_refined = np.abs(o.corners - true.reshape(4, 2)).max()
        err_raw = np.abs(raw[i].corners - true.reshape(4, 2)).max()
        assert err_refined < 0.05 < err_raw


def test_depth_refines_position(camera, image):
    depth = np.full(image.shape[:2], np.nan)
    for T in TRUE.values():
        corners, _ = cv2.projectPoints(marker_object_points(L), cv2.Rodrigues(T[:3, :3])[0], T[:3, 3], K, np.zeros(5))
        u, v = np.round(marker_centre_pixel(corners.reshape(4, 2))).astype(int)
        depth[v - 3 : v + 4, u - 3 : u + 4] = T[2, 3]  # depth of the marker centre
    obs = MarkerDetector(camera).detect(image, depth_mm=depth)
    for i, o in obs.items():
        assert o.depth_used
        assert np.linalg.norm(o.T_camera_marker[:3, 3] - TRUE[i][:3, 3]) < 0.5


def test_centre_pixel_is_projected_centre():
    T = TRUE[3]
    rvec = cv2.Rodrigues(T[:3, :3])[0]
    corners, _ = cv2.projectPoints(marker_object_points(L), rvec, T[:3, 3], K, np.zeros(5))
    centre, _ = cv2.projectPoints(np.zeros((1, 3)), rvec, T[:3, 3], K, np.zeros(5))
    np.testing.assert_allclose(marker_centre_pixel(corners.reshape(4, 2)), centre.reshape(2), atol=1e-6)


def test_object_tracker_logs_trajectories(camera, tmp_path):
    T_mo = transform([0, 0, 1], 0.0, [0.0, 0.0, -20.0])  # object centre 20 mm below the marker
    tracker = ObjectTracker(MarkerDetector(camera), marker_to_object={3: T_mo}, ids={3})
    for k, dx in enumerate([0.0, 5.0, 10.0]):
        T = TRUE[3].copy()
        T[0, 3] += dx
        poses = tracker.update(render({3: T, 7: TRUE[7]}), t=0.5 * k)
        assert list(poses) == [3]
    t, Ts = tracker.trajectory(3)
    np.testing.assert_allclose(t, [0.0, 0.5, 1.0])
    expected = T_BASE_CAMERA @ TRUE[3] @ T_mo
    assert np.linalg.norm(Ts[0, :3, 3] - expected[:3, 3]) < 1.0
    steps = np.linalg.norm(np.diff(Ts[:, :3, 3], axis=0), axis=1)
    np.testing.assert_allclose(steps, 5.0, atol=0.5)
    tracker.save(tmp_path / "traj.npz")
    data = np.load(tmp_path / "traj.npz")
    assert data["T_3"].shape == (3, 4, 4) and "T_7" not in data
    with pytest.raises(KeyError, match="never seen"):
        tracker.trajectory(7)


def test_no_markers(camera):
    assert MarkerDetector(camera).detect(np.full((480, 640, 3), 255, np.uint8)) == {}
