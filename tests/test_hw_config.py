"""Robot and camera configuration files: defaults, round trips, errors naming the field."""

from pathlib import Path

import pytest

from mjx_push import frames
from mjx_push.hardware import camera
from mjx_push.hardware.aruco import load_tracking_camera
from mjx_push.hardware.camera import (
    CameraCalibration,
    camera_calibration_from_dict,
    load_camera_calibration,
    save_camera_calibration,
)
from mjx_push.hardware.config import (
    ConfigError,
    RobotConfig,
    SafetyLimits,
    load_robot_config,
    robot_config_from_dict,
    save_robot_config,
)

CONFIGS = Path(__file__).resolve().parents[1] / "hardware" / "configs"


def test_defaults():
    cfg = RobotConfig()
    assert cfg.work_frame_pose == frames.WORK_FRAME_POSE
    assert cfg.linear_speed_mm_s == 20.0 and cfg.linear_accel_mm_s2 == 100.0
    assert isinstance(cfg.safety, SafetyLimits)
    with pytest.raises(AttributeError):
        cfg.linear_speed_mm_s = 50.0


def test_shipped_files_load():
    assert load_robot_config(CONFIGS / "ur5_tactip.yaml") == RobotConfig()
    assert load_camera_calibration(CONFIGS / "tactip_camera.yaml").crop == (128, 48, 512, 432)
    assert load_tracking_camera(CONFIGS / "tracking_camera.yaml").K.shape == (3, 3)


def test_round_trip(tmp_path):
    cfg = robot_config_from_dict(
        {"ip": "10.0.0.2", "linear_speed_mm_s": 30, "safety": {"max_rotation_per_move_deg": 10}}
    )
    save_robot_config(cfg, tmp_path / "r.yaml")
    assert load_robot_config(tmp_path / "r.yaml") == cfg
    cal = CameraCalibration(device="clip.avi", exposure=50, preprocess_extra={"block_size": 11})
    save_camera_calibration(cal, tmp_path / "c.yaml")
    assert load_camera_calibration(tmp_path / "c.yaml") == cal


@pytest.mark.parametrize(
    "data, words",
    [
        ({"linear_sped_mm_s": 20}, ["unknown field", "linear_sped_mm_s", "linear_speed_mm_s"]),
        ({"safety": {"max_step": 3}}, ["safety", "max_step", "max_translation_per_move_mm"]),
        ({"linear_speed_mm_s": "fast"}, ["robot.linear_speed_mm_s", "finite number", "'fast'"]),
        ({"linear_speed_mm_s": -1}, ["robot.linear_speed_mm_s", "> 0"]),
        ({"linear_speed_mm_s": 150}, ["robot.linear_speed_mm_s", "<= 100"]),
        ({"linear_accel_mm_s2": 1e4}, ["robot.linear_accel_mm_s2", "<= 500"]),
        ({"tcp_offset_pose": [0, 0, 1]}, ["robot.tcp_offset_pose", "6 finite numbers"]),
        ({"work_frame_pose": [0, 0, 0, 0, 0, "x"]}, ["robot.work_frame_pose[5]"]),
        ({"ip": ""}, ["robot.ip"]),
        (
            {"safety": {"workspace_min_mm": [0, 0, 0], "workspace_max_mm": [10, 0, 10]}},
            ["workspace", "y min 0 must be < max 0"],
        ),
        ({"safety": {"max_rotation_per_move_deg": 270}}, ["safety.max_rotation_per_move_deg", "<= 180"]),
        ({"safety": {"max_translation_per_move_mm": True}}, ["safety.max_translation_per_move_mm"]),
        ([1, 2], ["robot", "mapping"]),
    ],
)
def test_robot_config_errors(data, words):
    with pytest.raises(ConfigError) as e:
        robot_config_from_dict(data)
    for w in words:
        assert w in str(e.value)


def test_file_errors(tmp_path):
    with pytest.raises(FileNotFoundError):
        load_robot_config(tmp_path / "missing.yaml")
    p = tmp_path / "bad.yaml"
    p.write_text("linear_speed_mm_s: 20\nbogus: 1\n")
    with pytest.raises(ConfigError, match="bad.yaml.*bogus"):
        load_robot_config(p)


@pytest.mark.parametrize(
    "data, words",
    [
        ({"crop": [0, 0, 700, 480]}, ["camera.crop", "x1 <= width (640)"]),
        ({"crop": [10, 10, 5, 100]}, ["camera.crop"]),
        ({"crop": [0, 0, 100]}, ["camera.crop", "x0, y0, x1, y1"]),
        ({"threshold": 300}, ["camera.threshold", "<= 255"]),
        ({"size": 0}, ["camera.size", ">= 1"]),
        ({"crop": [0, 0, 100, 100], "size": 128}, ["camera.size", "<= 100"]),
        ({"device": -1}, ["camera.device"]),
        ({"exposure": "auto"}, ["camera.exposure"]),
        ({"preprocess_extra": {"size": 64}}, ["preprocess_extra", "size"]),
        ({"gain": 3}, ["unknown field", "gain", "threshold"]),
    ],
)
def test_camera_calibration_errors(data, words):
    with pytest.raises(ConfigError) as e:
        camera_calibration_from_dict(data)
    for w in words:
        assert w in str(e.value)


def test_camera_calibration_builds_preprocess_params(monkeypatch):
    """PreprocessParams is built by keyword."""

    class PreprocessParams:
        def __init__(self, **kw):
            self.kw = kw

    monkeypatch.setattr(camera, "PreprocessParams", PreprocessParams)
    cal = CameraCalibration(crop=(0, 0, 480, 480), threshold=90, size=64, preprocess_extra={"adaptive": True})
    assert cal.to_preprocess_params().kw == {
        "crop": (0, 0, 480, 480),
        "threshold": 90.0,
        "size": 64,
        "frame_size": (640, 480),
        "adaptive": True,
    }


def test_camera_calibration_matches_the_real_preprocess_params():
    from mjx_push.tactile.preprocess import PreprocessParams

    assert CameraCalibration().to_preprocess_params() == PreprocessParams()
    cal = CameraCalibration(width=800, height=600, crop=(100, 50, 700, 550), threshold=120, size=96)
    assert cal.to_preprocess_params() == PreprocessParams(
        crop=(100, 50, 700, 550), threshold=120.0, size=96, frame_size=(800, 600)
    )
