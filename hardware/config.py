"""Robot and safety configuration (frozen dataclasses) and their YAML files.

Units: mm, mm/s, mm/s^2 and degrees; poses are ``(x, y, z [mm], alpha, beta,
gamma [deg])`` in extrinsic-xyz Euler angles, as everywhere in the project.
Every value is checked when the dataclass is built, and the YAML loader
refuses unknown keys, so a typo never silently falls back to a default.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from mjx_push import frames
from mjx_push.hardware.robot import pose_to_matrix_np
from mjx_push.validation import read_yaml

#: ASSUMPTION -- measure it on your rig. Pose of the sensor frame S (tip centre,
#: z = central axis) in the UR tool-flange frame for the right-angle TacTip mount:
#: the tip centre 80 mm out along the flange's -y axis and 50 mm down its +z
#: axis, the central axis along -y_flange and the sensor x axis along -z_flange
#: (so with the flange pointing down, the sensor points horizontally and its x
#: axis is vertical, as the work frame expects). Rotation columns in the flange
#: frame: x_S = (0, 0, -1), y_S = (1, 0, 0), z_S = (0, -1, 0).
DEFAULT_TCP_OFFSET_POSE = (0.0, -80.0, 50.0, 90.0, 90.0, 0.0)


class ConfigError(ValueError):
    """A configuration value or key is invalid; the message names the field."""


def checked_number(where: str, value: Any, *, lo: float | None = None, hi: float | None = None, lo_open=False) -> float:
    """A finite float in the given range, else :class:`ConfigError` naming ``where`` and the allowed range.

    The one range check of every configuration number (robot, safety and camera fields).
    """
    bounds = []
    if lo is not None:
        bounds.append(f"{'>' if lo_open else '>='} {lo:g}")
    if hi is not None:
        bounds.append(f"<= {hi:g}")
    allowed = "a finite number" + (f" {' and '.join(bounds)}" if bounds else "")
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ConfigError(f"{where}: expected {allowed}, got {value!r}")
    v = float(value)
    if not math.isfinite(v) or (lo is not None and (v <= lo if lo_open else v < lo)) or (hi is not None and v > hi):
        raise ConfigError(f"{where}: expected {allowed}, got {value!r}")
    return v


def _vector(where: str, value: Any, n: int) -> tuple[float, ...]:
    """A length-``n`` tuple of finite floats, else :class:`ConfigError`."""
    if isinstance(value, (str, bytes, Mapping)) or not hasattr(value, "__len__") or len(value) != n:
        raise ConfigError(f"{where}: expected a list of {n} finite numbers, got {value!r}")
    return tuple(checked_number(f"{where}[{i}]", v) for i, v in enumerate(value))


@dataclass(frozen=True)
class SafetyLimits:
    """Limits every command must satisfy before it reaches the robot (see ``safety.py``).

    ``workspace_min_mm``/``workspace_max_mm``: box for the sensor-frame origin
    (tip centre) in the WORK frame (x up, yz the supporting surface), mm.
    ``max_translation_per_move_mm``: tip-centre displacement per move.
    ``max_rotation_per_move_deg``: angle of ``R_current^T R_command`` per move.
    ``max_linear_speed_mm_s``/``max_linear_accel_mm_s2``: caps on the tool
    speed and acceleration of any move.
    """

    workspace_min_mm: tuple[float, float, float] = (-10.0, -150.0, -100.0)
    workspace_max_mm: tuple[float, float, float] = (60.0, 350.0, 500.0)
    max_translation_per_move_mm: float = 25.0
    max_rotation_per_move_deg: float = 20.0
    max_linear_speed_mm_s: float = 100.0
    max_linear_accel_mm_s2: float = 500.0

    def __post_init__(self):
        lo = _vector("safety.workspace_min_mm", self.workspace_min_mm, 3)
        hi = _vector("safety.workspace_max_mm", self.workspace_max_mm, 3)
        for axis, a, b in zip("xyz", lo, hi, strict=True):
            if not a < b:
                raise ConfigError(f"safety.workspace_min_mm/workspace_max_mm: {axis} min {a:g} must be < max {b:g}")
        object.__setattr__(self, "workspace_min_mm", lo)
        object.__setattr__(self, "workspace_max_mm", hi)
        for name, hi_ in (
            ("max_translation_per_move_mm", None),
            ("max_rotation_per_move_deg", 180.0),
            ("max_linear_speed_mm_s", None),
            ("max_linear_accel_mm_s2", None),
        ):
            v = checked_number(f"safety.{name}", getattr(self, name), lo=0.0, hi=hi_, lo_open=True)
            object.__setattr__(self, name, v)


@dataclass(frozen=True)
class RobotConfig:
    """Connection, frames and motion parameters of the UR5 + TacTip.

    ``ip``: controller address. ``work_frame_pose``: ^B p_W (mm, deg), the
    paper's ``(-85, -330, 70, 180, -90, 0)``. ``tcp_offset_pose``: pose of the
    sensor frame in the tool-flange frame (mm, deg); the default is an
    ASSUMPTION for a right-angle mount (:data:`DEFAULT_TCP_OFFSET_POSE`) that
    must be measured. ``linear_speed_mm_s``/``linear_accel_mm_s2``: tool speed
    and acceleration of ordinary moves (paper-era defaults 20 mm/s,
    100 mm/s^2); they must not exceed the ``safety`` caps.
    ``stop_accel_mm_s2``: deceleration of :meth:`Robot.stop`.
    """

    ip: str = "192.168.1.10"
    work_frame_pose: tuple[float, ...] = frames.WORK_FRAME_POSE
    tcp_offset_pose: tuple[float, ...] = DEFAULT_TCP_OFFSET_POSE
    linear_speed_mm_s: float = 20.0
    linear_accel_mm_s2: float = 100.0
    stop_accel_mm_s2: float = 2000.0
    safety: SafetyLimits = field(default_factory=SafetyLimits)

    def __post_init__(self):
        if not isinstance(self.ip, str) or not self.ip.strip():
            raise ConfigError(f"robot.ip: expected a non-empty host name or address string, got {self.ip!r}")
        object.__setattr__(self, "work_frame_pose", _vector("robot.work_frame_pose", self.work_frame_pose, 6))
        object.__setattr__(self, "tcp_offset_pose", _vector("robot.tcp_offset_pose", self.tcp_offset_pose, 6))
        if not isinstance(self.safety, SafetyLimits):
            raise ConfigError(f"robot.safety: expected SafetyLimits, got {type(self.safety).__name__}")
        caps = {
            "linear_speed_mm_s": self.safety.max_linear_speed_mm_s,
            "linear_accel_mm_s2": self.safety.max_linear_accel_mm_s2,
            "stop_accel_mm_s2": None,
        }
        for name, cap in caps.items():
            v = checked_number(f"robot.{name}", getattr(self, name), lo=0.0, hi=cap, lo_open=True)
            object.__setattr__(self, name, v)

    @property
    def work_frame(self) -> np.ndarray:
        """^B T_W (4x4, mm)."""
        return pose_to_matrix_np(self.work_frame_pose)

    @property
    def tcp_offset(self) -> np.ndarray:
        """^F T_S, the sensor frame in the tool-flange frame (4x4, mm)."""
        return pose_to_matrix_np(self.tcp_offset_pose)


def _build(cls, data: Any, where: str):
    """Build dataclass ``cls`` from a mapping, refusing unknown keys."""
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where}: expected a mapping of fields, got {data!r}")
    names = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(set(data) - set(names), key=str)
    if unknown:
        raise ConfigError(f"{where}: unknown field(s) {unknown}; allowed: {names}")
    kwargs = dict(data)
    if cls is RobotConfig and "safety" in kwargs:
        kwargs["safety"] = _build(SafetyLimits, kwargs["safety"], "safety")
    return cls(**kwargs)


def robot_config_from_dict(data: Mapping | None) -> RobotConfig:
    """:class:`RobotConfig` from a plain mapping (YAML layout); missing keys take defaults."""
    return _build(RobotConfig, data, "robot")


def robot_config_to_dict(config: RobotConfig) -> dict:
    """Plain-Python mapping (lists, floats, str) of a :class:`RobotConfig`, YAML-ready."""

    def plain(v):
        if isinstance(v, tuple):
            return [float(x) for x in v]
        return v

    out = {f.name: plain(getattr(config, f.name)) for f in dataclasses.fields(RobotConfig) if f.name != "safety"}
    out["safety"] = {f.name: plain(getattr(config.safety, f.name)) for f in dataclasses.fields(SafetyLimits)}
    return out


def load_yaml_config(path, from_dict, what: str):
    """Read YAML at ``path`` and build it with ``from_dict``; errors name the file (``what``: for messages)."""
    path = Path(path)
    data = read_yaml(path, ConfigError, what, missing=FileNotFoundError)
    try:
        return from_dict(data)
    except ConfigError as e:
        raise ConfigError(f"{path}: {e}") from None


def save_yaml_config(data: dict, path) -> None:
    """Write ``data`` as YAML (atomically: temp file, then rename)."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(yaml.safe_dump(data, sort_keys=False))
    tmp.replace(path)


def load_robot_config(path) -> RobotConfig:
    """Read a robot YAML file (layout of ``hardware/configs/ur5_tactip.yaml``)."""
    return load_yaml_config(path, robot_config_from_dict, "robot config")


def save_robot_config(config: RobotConfig, path) -> None:
    """Write ``config`` as YAML (atomically)."""
    save_yaml_config(robot_config_to_dict(config), path)


def parse_pose(text: str, what: str = "pose") -> tuple[float, ...]:
    """A 6-number pose ``"x,y,z,alpha,beta,gamma"`` (mm, deg; commas and/or spaces) for command lines.

    Raises :class:`ConfigError` naming ``what`` (e.g. ``--start``) and the expected form.
    """
    parts = [p for p in str(text).replace(",", " ").split() if p]
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        values = ()
    if len(values) != 6 or not all(math.isfinite(v) for v in values):
        raise ConfigError(f"{what}: expected 6 finite numbers x,y,z,alpha,beta,gamma (mm, deg), got {text!r}")
    return values
