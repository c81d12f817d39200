"""Object tracking for evaluation: ArUco markers on the pushed objects.

As in the paper (Section IV), 25 x 25 mm ArUco markers sit on the objects'
upper surfaces and a calibrated camera watches them. Each marker's pose in
the camera frame comes from ``cv2.solvePnP`` (``SOLVEPNP_IPPE_SQUARE``) on its
four corners; an optional depth image (mm, aligned with the colour image, as
from a RealSense D435) replaces the position by the deprojected depth at the
marker centre, which the paper uses for ~1 mm accuracy. Poses go to the robot
base frame with the camera extrinsic ``^B T_C`` (from hand-eye calibration).

Marker frame: origin at the marker centre, x to the right and y up in the
marker image, z out of the marker face (towards the camera). Units: mm.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
import yaml

from mjx_push.hardware.config import ConfigError
from mjx_push.hardware.robot import as_transform

#: Marker side length used by the paper (mm).
MARKER_LENGTH_MM = 25.0


def marker_object_points(length_mm: float) -> np.ndarray:
    """The marker's corners ``(4, 3)`` (mm) in the order ``cv2.aruco`` detects them and IPPE_SQUARE expects:
    top-left, top-right, bottom-right, bottom-left."""
    h = length_mm / 2.0
    return np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]])


@dataclass(frozen=True, eq=False)
class TrackingCamera:
    """Calibrated pinhole camera: intrinsics ``K`` (3x3, px), distortion ``dist``
    (OpenCV order k1, k2, p1, p2[, k3...]) and extrinsic ``T_base_camera`` (^B T_C, 4x4, mm)."""

    K: np.ndarray
    dist: np.ndarray = field(default_factory=lambda: np.zeros(5))
    T_base_camera: np.ndarray = field(default_factory=lambda: np.eye(4))

    def __post_init__(self):
        K = np.asarray(self.K, dtype=np.float64)
        if K.shape != (3, 3) or not np.all(np.isfinite(K)) or K[0, 0] <= 0 or K[1, 1] <= 0:
            raise ConfigError(f"tracking_camera.K: expected a 3x3 intrinsic matrix with fx, fy > 0, got {self.K!r}")
        dist = np.asarray(self.dist, dtype=np.float64).reshape(-1)
        if dist.size not in (4, 5, 8, 12, 14) or not np.all(np.isfinite(dist)):
            raise ConfigError(
                f"tracking_camera.dist: expected 4, 5, 8, 12 or 14 finite coefficients, got {self.dist!r}"
            )
        try:
            T = as_transform(self.T_base_camera, "T_base_camera")
        except ValueError as e:
            raise ConfigError(f"tracking_camera.T_base_camera: {e}") from None
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "dist", dist)
        object.__setattr__(self, "T_base_camera", T)


def load_tracking_camera(path) -> TrackingCamera:
    """Read a YAML file with keys ``K`` (3x3), ``dist`` (list) and ``T_base_camera`` (4x4, mm)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"tracking camera file not found: {path}")
    data = yaml.safe_load(path.read_text())
    if not isinstance(data, Mapping):
        raise ConfigError(f"{path}: expected a mapping with keys K, dist, T_base_camera")
    allowed = ["K", "dist", "T_base_camera"]
    unknown = sorted(set(data) - set(allowed), key=str)
    if unknown:
        raise ConfigError(f"{path}: unknown field(s) {unknown}; allowed: {allowed}")
    if "K" not in data:
        raise ConfigError(f"{path}: missing field 'K'")
    try:
        return TrackingCamera(**data)
    except (ConfigError, ValueError) as e:
        raise ConfigError(f"{path}: {e}") from None


@dataclass(frozen=True, eq=False)
class MarkerObservation:
    """One detected marker: ``corners`` (4, 2) px; ``T_camera_marker`` and ``T_base_marker`` (4x4, mm);
    ``reprojection_error_px`` (RMS over the corners); ``depth_used``: position from the depth image."""

    marker_id: int
    corners: np.ndarray
    T_camera_marker: np.ndarray
    T_base_marker: np.ndarray
    reprojection_error_px: float
    depth_used: bool


def _rt_to_matrix(rvec, tvec) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = cv2.Rodrigues(np.asarray(rvec, dtype=np.float64))[0]
    T[:3, 3] = np.asarray(tvec, dtype=np.float64).reshape(3)
    return T


def estimate_marker_pose(corners, length_mm: float, K, dist) -> tuple[np.ndarray, float]:
    """``^C T_M`` (4x4, mm) of a square marker from its 4 image corners, and the RMS reprojection error (px)."""
    obj = marker_object_points(length_mm)
    img = np.asarray(corners, dtype=np.float64).reshape(4, 2)
    ok, rvec, tvec = cv2.solvePnP(
        obj, img, np.asarray(K, np.float64), np.asarray(dist, np.float64), flags=cv2.SOLVEPNP_IPPE_SQUARE
    )
    if not ok:
        raise RuntimeError("solvePnP failed on the marker corners")
    proj, _ = cv2.projectPoints(obj, rvec, tvec, np.asarray(K, np.float64), np.asarray(dist, np.float64))
    err = float(np.sqrt(np.mean(np.sum((proj.reshape(4, 2) - img) ** 2, axis=1))))
    return _rt_to_matrix(rvec, tvec), err


def refine_corners_by_edges(
    grey: np.ndarray,
    corners,
    cells: int = 6,
    samples_per_side: int = 24,
    step_px: float = 0.25,
    min_contrast: float = 20.0,
    iterations: int = 3,
) -> np.ndarray:
    """Sub-pixel marker corners from straight-line fits to the four outer edges.

    ``cv2.aruco``'s corners are biased by a few tenths of a pixel (the corner
    window also sees the inner bits), which at 30-40 px per marker costs
    several mm of depth and about a degree of tilt. Here each edge is sampled
    along its normal at ``samples_per_side`` points; the edge position on each
    profile is found by the area method (``e = r - integral of the
    normalised profile``, unbiased for a blurred or pixel-integrated step);
    a line is fitted through those points; adjacent lines intersect at the
    corners. ``cells``: marker width in cells, border included (6 for 4x4
    dictionaries); it bounds the search so the profile stays inside the black
    border. The fit is repeated ``iterations`` times, each centred on the
    last corners (the area method is exact only when the profile ends reach
    the plateaus). Falls back to the input when an edge has too little contrast.
    """
    g = np.asarray(grey, np.float32)
    c = np.asarray(corners, np.float64).reshape(4, 2)
    for _ in range(iterations):
        c = _fit_edges_once(g, c, cells, samples_per_side, step_px, min_contrast)
    return c


def _fit_edges_once(g, c, cells, samples_per_side, step_px, min_contrast) -> np.ndarray:
    """One pass of :func:`refine_corners_by_edges` around corners ``c`` (4, 2) px."""
    centre = c.mean(0)
    side = float(np.mean([np.linalg.norm(c[(k + 1) % 4] - c[k]) for k in range(4)]))
    r = min(3.0, 0.45 * side / cells)
    offs = np.arange(-r, r + 1e-9, step_px)
    lines = []
    for k in range(4):
        a, b = c[k], c[(k + 1) % 4]
        d = (b - a) / np.linalg.norm(b - a)
        n = np.array([-d[1], d[0]])
        if np.dot(centre - a, n) > 0:
            n = -n  # outward normal: profiles run from the black border out to the white surround
        pts = a + np.linspace(0.15, 0.85, samples_per_side)[:, None] * (b - a)
        xy = (pts[:, None, :] + offs[None, :, None] * n).astype(np.float32)
        prof = cv2.remap(g, xy[..., 0], xy[..., 1], cv2.INTER_LINEAR).astype(np.float64)
        lo, hi = prof[:, :2].mean(1), prof[:, -2:].mean(1)
        ok = hi - lo > min_contrast
        if ok.sum() < 4:
            return c
        q = np.clip((prof[ok] - lo[ok, None]) / (hi[ok] - lo[ok])[:, None], 0.0, 1.0)
        area = step_px * (q.sum(1) - 0.5 * (q[:, 0] + q[:, -1]))
        edge = pts[ok] + (offs[-1] - area)[:, None] * n
        m = edge.mean(0)
        direction = np.linalg.svd(edge - m)[2][0]
        normal = np.array([-direction[1], direction[0]])
        lines.append(np.array([normal[0], normal[1], -normal @ m]))
    out = np.empty((4, 2))
    for k in range(4):
        x = np.cross(lines[(k - 1) % 4], lines[k])
        out[k] = x[:2] / x[2]
    return out


def marker_centre_pixel(corners) -> np.ndarray:
    """Image of the marker centre (px): the intersection of the corner diagonals (exact under perspective)."""
    c = np.hstack([np.asarray(corners, dtype=np.float64).reshape(4, 2), np.ones((4, 1))])
    x = np.cross(np.cross(c[0], c[2]), np.cross(c[1], c[3]))
    return x[:2] / x[2]


def sample_depth(depth_mm: np.ndarray, uv, window: int = 5) -> float | None:
    """Median of the valid (finite, > 0) depths (mm) in a ``window`` x ``window`` patch at pixel ``uv``, or None."""
    u, v = int(round(uv[0])), int(round(uv[1]))
    r = window // 2
    H, W = depth_mm.shape[:2]
    patch = np.asarray(depth_mm[max(v - r, 0) : min(v + r + 1, H), max(u - r, 0) : min(u + r + 1, W)], dtype=np.float64)
    valid = patch[np.isfinite(patch) & (patch > 0)]
    return float(np.median(valid)) if valid.size else None


def deproject(uv, depth_mm: float, K, dist) -> np.ndarray:
    """Camera-frame point (mm) of pixel ``uv`` at z-depth ``depth_mm`` (undistorted with ``dist``)."""
    pt = cv2.undistortPoints(
        np.asarray(uv, dtype=np.float64).reshape(1, 1, 2), np.asarray(K, np.float64), np.asarray(dist, np.float64)
    )
    x, y = pt.reshape(2)
    return depth_mm * np.array([x, y, 1.0])


class MarkerDetector:
    """ArUco detection (``DICT_4X4_50`` by default) and per-marker pose in the base frame.

    Corners are refined with :func:`refine_corners_by_edges` unless
    ``edge_refine`` is off (then ``cv2.aruco``'s sub-pixel corners are used).
    """

    def __init__(
        self,
        camera: TrackingCamera,
        marker_length_mm: float = MARKER_LENGTH_MM,
        dictionary: int = cv2.aruco.DICT_4X4_50,
        parameters: cv2.aruco.DetectorParameters | None = None,
        edge_refine: bool = True,
    ):
        if not marker_length_mm > 0:
            raise ValueError(f"marker_length_mm must be > 0, got {marker_length_mm}")
        self.camera = camera
        self.marker_length_mm = float(marker_length_mm)
        if parameters is None:
            parameters = cv2.aruco.DetectorParameters()
            parameters.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
        aruco_dict = cv2.aruco.getPredefinedDictionary(dictionary)
        self._cells = int(aruco_dict.markerSize) + 2
        self.edge_refine = bool(edge_refine)
        self._detector = cv2.aruco.ArucoDetector(aruco_dict, parameters)

    def detect(self, image: np.ndarray, depth_mm: np.ndarray | None = None) -> dict[int, MarkerObservation]:
        """Markers in a BGR or grey ``image``, by id; ``depth_mm`` (HxW, mm, aligned) refines positions."""
        grey = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        corners, ids, _ = self._detector.detectMarkers(grey)
        out: dict[int, MarkerObservation] = {}
        if ids is None:
            return out
        cam = self.camera
        for c, i in zip(corners, ids.reshape(-1), strict=True):
            c = c.reshape(4, 2).astype(np.float64)
            if self.edge_refine:
                c = refine_corners_by_edges(grey, c, cells=self._cells)
            T_cm, err = estimate_marker_pose(c, self.marker_length_mm, cam.K, cam.dist)
            used = False
            if depth_mm is not None:
                uv = marker_centre_pixel(c)
                d = sample_depth(depth_mm, uv)
                if d is not None:
                    T_cm[:3, 3] = deproject(uv, d, cam.K, cam.dist)
                    used = True
            out[int(i)] = MarkerObservation(int(i), c, T_cm, cam.T_base_camera @ T_cm, err, used)
        return out


class ObjectTracker:
    """Object poses in the base frame from their markers, logged as trajectories.

    ``marker_to_object``: ``^M T_O`` (4x4, mm) per marker id, the object
    frame in the marker frame (default identity: the object pose is the
    marker pose, e.g. its top-face centre). ``ids``: ids to keep (default all).
    """

    def __init__(
        self,
        detector: MarkerDetector,
        marker_to_object: Mapping[int, np.ndarray] | None = None,
        ids: set[int] | None = None,
        clock: Callable[[], float] | None = None,
    ):
        self.detector = detector
        self.marker_to_object = {
            int(k): as_transform(v, f"marker_to_object[{k}]") for k, v in (marker_to_object or {}).items()
        }
        self.ids = None if ids is None else {int(i) for i in ids}
        self._clock = clock
        self._log: dict[int, tuple[list[float], list[np.ndarray]]] = {}

    def object_poses(self, image: np.ndarray, depth_mm: np.ndarray | None = None) -> dict[int, np.ndarray]:
        """``^B T_O`` (4x4, mm) per visible marker id (not logged)."""
        obs = self.detector.detect(image, depth_mm)
        return {
            i: o.T_base_marker @ self.marker_to_object.get(i, np.eye(4))
            for i, o in obs.items()
            if self.ids is None or i in self.ids
        }

    def update(
        self, image: np.ndarray, t: float | None = None, depth_mm: np.ndarray | None = None
    ) -> dict[int, np.ndarray]:
        """Detect, log under time ``t`` (s; default the clock) and return the object poses."""
        if t is None:
            if self._clock is None:
                raise ValueError("update() needs a time t (or construct the tracker with a clock)")
            t = self._clock()
        poses = self.object_poses(image, depth_mm)
        for i, T in poses.items():
            ts, Ts = self._log.setdefault(i, ([], []))
            ts.append(float(t))
            Ts.append(T)
        return poses

    @property
    def tracked_ids(self) -> list[int]:
        """Ids seen so far, sorted."""
        return sorted(self._log)

    def trajectory(self, marker_id: int) -> tuple[np.ndarray, np.ndarray]:
        """Times ``(N,)`` (s) and poses ``(N, 4, 4)`` (mm) logged for ``marker_id``."""
        if marker_id not in self._log:
            raise KeyError(f"marker {marker_id} was never seen; seen: {self.tracked_ids}")
        ts, Ts = self._log[marker_id]
        return np.asarray(ts), np.stack(Ts)

    def save(self, path) -> None:
        """Write all trajectories to ``.npz``: ``t_<id>`` (N,) s and ``T_<id>`` (N, 4, 4) mm."""
        arrays = {}
        for i in self.tracked_ids:
            t, T = self.trajectory(i)
            arrays[f"t_{i}"] = t
            arrays[f"T_{i}"] = T
        np.savez(Path(path), **arrays)
