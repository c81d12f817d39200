"""The deploy loop: end to end on the simulated twin (CNN and oracle), every safety stop, the dry run, the CLI."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest

from mjx_push import control
from mjx_push.hardware import deploy, deploy_cli, deploy_config, perceivers, push_control
from mjx_push.hardware.config import ConfigError, RobotConfig, SafetyLimits
from mjx_push.hardware.robot import ProtectiveStop, Robot, RobotDisconnected, pose_to_matrix_np
from mjx_push.hardware.runlog import RunLog, read_run
from mjx_push.hardware.safety import FrameTimeout
from mjx_push.hardware.sim_robot import SimRobot, SimTacTip, build_push_twin
from mjx_push.tactile.preprocess import PreprocessParams

CFG = RobotConfig()
W = CFG.work_frame
START = deploy_config.DEFAULT_START
TARGET = deploy_config.DEFAULT_TARGET
FAST = deploy_config.DeployConfig(max_moves=5)
#: The twin renders each frame on request, so its render time is the frame's age: generous limits keep
#: these tests steady on a loaded CI machine (the timeout tests below use fakes and the defaults).
LENIENT = dict(frame_timeout_s=10.0, max_frame_age_s=5.0)
#: pose_to_matrix_np's float32 rotations are orthonormal to ~1e-7: a few 1e-6 mm over ~600 mm.
POSE_TOL_MM = 1e-5


@pytest.fixture(scope="module")
def cnn():
    p = perceivers.CNNPerception()  # the shipped checkpoint
    p.warm_up()
    return p


@pytest.fixture()
def sim(blue_scene):
    tw, scene, T_start, T_home = build_push_twin("blue_square", START, scene=blue_scene)
    cam = SimTacTip(tw, scene.prisms)
    cam.warm_up()  # compiles once per session (the jitted renderer is shared)
    return SimRobot(tw), cam


def obj_dist(rec):
    return rec["sim"]["object_target_yz_mm"]


# --- end to end on the twin -------------------------------------------------------------


def test_deploy_pushes_the_blue_square_toward_the_target_with_the_cnn(sim, cnn, tmp_path):
    robot, cam = sim
    log = RunLog(tmp_path / "run")
    res = deploy.run_deploy(
        robot,
        cam,
        control.Gains.paper(),
        cnn,
        START,
        TARGET,
        CFG.safety,
        log,
        deploy_config.DeployConfig(max_moves=10, **LENIENT),
        W,
    )
    assert (res.status, res.exit_code, res.moves) == ("max_moves", 1, 10), res.message
    run = read_run(tmp_path / "run")
    assert len(run.moves) == 10 and run.summary["status"] == "max_moves"
    assert run.meta["perception"]["kind"] == "cnn" and len(run.meta["perception"]["sha256"]) == 64
    d_obj = [obj_dist(r) for r in run.moves]
    d_tip = [r["distance_mm"] for r in run.moves]
    assert d_obj[0] - d_obj[-1] > 25.0, d_obj  # ~3.5 mm a move toward the target
    assert d_tip[0] - d_tip[-1] > 12.0, d_tip  # the first moves go mostly sideways (alignment clipped at 5 mm)
    for k, r in enumerate(run.moves):
        assert r["move"] == k and r["event"] is None
        assert (tmp_path / "run" / r["frame"]).is_file() and run.processed(k).shape == (128, 128)
        assert np.asarray(r["command"]).shape == (4, 4)
        assert set(r["timings_s"]) >= {"move", "tap", "preprocess", "perception", "control", "total"}
        true_z = r["sim"]["contact"][2]
        assert abs(r["prediction"][0] - true_z) < 0.5 and 0.5 < true_z < 6.0  # in contact, seen by the CNN
        # every command keeps the start's height above the planar surface (DeployConfig.hold_height)
        height_w = (np.linalg.inv(W) @ np.asarray(r["command"]))[0, 3]
        assert height_w == pytest.approx(
            (np.linalg.inv(W) @ np.asarray(run.meta["T_base_start"]))[0, 3], abs=POSE_TOL_MM
        )
        # every command is at most one safe step from where the robot was
        assert np.linalg.norm(np.asarray(r["command"])[:3, 3] - np.asarray(r["sensor"])[:3, 3]) < 25.0
    assert run.frame(0).shape == (480, 640)


def test_deploy_reaches_a_near_target_with_the_oracle(sim, tmp_path):
    robot, cam = sim
    target = (0.0, 0.0, 100.0, 0.0, 0.0, 0.0)  # 100 mm straight ahead: ~20 moves
    res = deploy.run_deploy(
        robot,
        cam,
        control.Gains.paper(),
        perceivers.OraclePerception(cam),
        START,
        target,
        CFG.safety,
        RunLog(tmp_path / "run"),
        deploy_config.DeployConfig(max_moves=40, **LENIENT),
        W,
    )
    assert (res.status, res.exit_code) == ("reached", 0), res.message
    assert res.distance_mm < 20.0 and 10 < res.moves < 40
    run = read_run(tmp_path / "run")
    assert run.moves[-1]["event"] == "reached" and run.moves[-1]["command"] is None
    assert len(run.moves) == res.moves and run.summary["exit_code"] == 0


# --- fakes for the safety stops -----------------------------------------------------------


class KinematicRobot(Robot):
    """Goes exactly where it is told; records every call; ``fail(name, n)`` may return an error to raise."""

    def __init__(self, T0, fail=None):
        self.T = np.asarray(T0, float).copy()
        self.calls: list = []
        self.fail = fail

    def move_to(self, T, *, speed_mm_s=None, accel_mm_s2=None):
        self.calls.append(("move_to", np.asarray(T, float).copy()))
        n = sum(c[0] == "move_to" for c in self.calls)
        if self.fail is not None and (e := self.fail("move_to", n)) is not None:
            raise e
        self.T = np.asarray(T, float).copy()

    def sensor_pose(self):
        return self.T.copy()

    def stop(self):
        self.calls.append(("stop",))

    def close(self):
        self.calls.append(("close",))

    def names(self):
        return [c[0] for c in self.calls]

    def moves(self):
        return [c[1] for c in self.calls if c[0] == "move_to"]


class FakeCamera:
    """A blank TacTip frame on request; ``fail_at`` (1-based frame) raises, ``stale`` stamps frames 10 s old."""

    def __init__(self, fail_at=None, stale=False, error=FrameTimeout("no new frame from the fake within 1 s")):
        self.n = 0
        self.fail_at, self.stale, self.error = fail_at, stale, error

    def latest(self, timeout_s=1.0, newer_than=None):
        self.n += 1
        if self.fail_at is not None and self.n >= self.fail_at:
            raise self.error
        return np.zeros((480, 640), np.uint8), time.monotonic() - (10.0 if self.stale else 0.0)


class FakePerception:
    """Perceives ``depths[k]`` (default the 2 mm reference) and zero angles; ``interrupt_at`` raises Ctrl-C."""

    kind = "fake"

    def __init__(self, depths=(), interrupt_at=None):
        self.params = PreprocessParams()
        self.depths, self.interrupt_at, self.n = list(depths), interrupt_at, 0

    def __call__(self, image):
        self.n += 1
        if self.interrupt_at is not None and self.n >= self.interrupt_at:
            raise KeyboardInterrupt
        z = self.depths[self.n - 1] if self.n <= len(self.depths) else 2.0
        return np.array([z, 0.0, 0.0])

    def describe(self):
        return {"kind": self.kind, "preprocess": self.params.to_dict()}


def start_pose():
    return W @ pose_to_matrix_np(START)


def run_fake(tmp_path, robot=None, camera=None, perception=None, gains=None, config=FAST, limits=CFG.safety):
    robot = robot or KinematicRobot(start_pose())
    log = RunLog(tmp_path / "run")
    res = deploy.run_deploy(
        robot,
        camera or FakeCamera(),
        gains or control.Gains.paper(),
        perception or FakePerception(),
        START,
        TARGET,
        limits,
        log,
        config,
        W,
    )
    return res, robot, read_run(tmp_path / "run")


def test_fake_loop_logs_every_move(tmp_path):
    res, robot, run = run_fake(tmp_path)
    assert (res.status, res.moves) == ("max_moves", 5) and len(run.moves) == 5
    # approach (from the start itself: lift 40 mm in 2 steps, down in 2), then per move: [move], tap fwd, tap back
    assert robot.names().count("move_to") == 4 + 2 + 4 * 3
    assert "stop" not in robot.names()


def test_lost_contact_stops_the_robot(tmp_path):
    res, robot, run = run_fake(tmp_path, perception=FakePerception(depths=[2.0, 0.1, 0.2, 0.0]))
    assert (res.status, res.exit_code) == ("lost_contact", 4)
    assert "lost contact" in res.message and "3 consecutive moves" in res.message
    assert robot.names()[-1] == "stop"
    assert [r["event"] for r in run.moves] == [None, None, None, "lost_contact"]
    assert run.summary["status"] == "lost_contact"


@pytest.mark.parametrize("camera, what", [(FakeCamera(fail_at=3), "no new frame"), (FakeCamera(stale=True), "s old")])
def test_camera_timeout_stops_the_robot(tmp_path, camera, what):
    res, robot, run = run_fake(tmp_path, camera=camera)
    assert (res.status, res.exit_code) == ("camera", 5) and what in res.message
    assert robot.names()[-1] == "stop"
    assert run.summary["exit_code"] == 5


def test_protective_stop_and_disconnection(tmp_path):
    for err, status, code in (
        (ProtectiveStop("UR5 is stopped by its safety system: protective stop"), "protective_stop", 6),
        (RobotDisconnected("lost the RTDE connection to 192.168.1.10"), "disconnected", 7),
    ):
        robot = KinematicRobot(start_pose(), fail=lambda name, n, err=err: err if n == 8 else None)
        res, robot, run = run_fake(tmp_path / status, robot=robot)
        assert (res.status, res.exit_code) == (status, code), res.message
        assert str(err) in res.message and robot.names()[-1] == "stop"
        assert run.summary["status"] == status


def test_refused_command_never_reaches_the_robot(tmp_path):
    wild = control.Gains.from_dict(dict(control.Gains.paper().to_dict(), align_kp=50.0, align_clip=60.0))
    res, robot, run = run_fake(tmp_path, gains=wild)
    assert (res.status, res.exit_code) == ("safety_refusal", 3)
    assert "max_translation_per_move_mm" in res.message
    # the refused command is logged, but the robot only ever got short, in-box moves
    refused = np.asarray(run.moves[-1]["command"])
    moves = robot.moves()
    assert not any(np.allclose(T, refused) for T in moves)
    steps = [np.linalg.norm(b[:3, 3] - a[:3, 3]) for a, b in zip([start_pose()] + moves, moves, strict=False)]
    assert max(steps) <= CFG.safety.max_translation_per_move_mm
    assert robot.names()[-1] == "stop"


def test_workspace_refusal_before_the_first_move(tmp_path):
    box = SafetyLimits(workspace_min_mm=(-10, -150, -100), workspace_max_mm=(60, 350, 300))  # target beyond z 300
    res, robot, run = run_fake(tmp_path, limits=box, config=deploy_config.DeployConfig(max_moves=60))
    assert res.status == "safety_refusal" and "workspace" in res.message
    assert all(push_control.work_pose(T, W)[2] <= 300.0 for T in robot.moves())


def test_ctrl_c_stops_first(tmp_path):
    # Ctrl-C in the middle of a move (a blocking moveL returns, then the interrupt lands) ...
    robot = KinematicRobot(start_pose(), fail=lambda name, n: KeyboardInterrupt() if n == 9 else None)
    res, robot, run = run_fake(tmp_path / "a", robot=robot)
    assert (res.status, res.exit_code) == ("interrupted", 130)
    assert robot.names()[-2:] == ["move_to", "stop"]  # the very next thing is stop
    assert run.summary["status"] == "interrupted" and "Ctrl-C" in run.summary["message"]
    # ... or while the CNN runs
    res, robot, run = run_fake(tmp_path / "b", perception=FakePerception(interrupt_at=3))
    assert res.status == "interrupted" and robot.names()[-1] == "stop" and robot.names().count("stop") == 1
    assert len(run.moves) == 2


def test_ctrl_c_and_protective_stop_through_the_ur5_driver(tmp_path):
    from test_hw_ur5 import make_ur5

    ur5, fake = make_ur5()
    moveL = fake.control.moveL
    count = {"n": 0}

    def interrupted_moveL(pose, speed, accel):
        count["n"] += 1
        if count["n"] == 9:
            fake.calls.append(("moveL", list(pose), speed, accel))
            raise KeyboardInterrupt
        return moveL(pose, speed, accel)

    fake.control.moveL = interrupted_moveL
    res, _, _ = run_fake(tmp_path / "a", robot=ur5)
    assert res.status == "interrupted"
    assert fake.names()[-2:] == ["moveL", "stopL"]  # stopL straight after the interrupted moveL

    ur5, fake = make_ur5()
    moveL = fake.control.moveL

    def stopping_moveL(pose, speed, accel):
        count["n"] += 1
        fake.fail_moves = count["n"] >= 20
        return moveL(pose, speed, accel)

    fake.control.moveL = stopping_moveL
    res, _, run = run_fake(tmp_path / "b", robot=ur5)
    assert (res.status, res.exit_code) == ("protective_stop", 6) and "protective stop" in res.message
    assert run.summary["status"] == "protective_stop"


def test_dry_run_moves_nothing(capsys):
    robot = KinematicRobot(push_control.lifted(start_pose(), 80.0, W))
    lines = []
    res = deploy.dry_run(
        robot,
        FakeCamera(),
        control.Gains.paper(),
        FakePerception(),
        START,
        TARGET,
        CFG.safety,
        FAST,
        W,
        say=lines.append,
    )
    assert (res.status, res.exit_code) == ("dry_run", 0)
    assert robot.calls == []  # no move_to, tap or stop
    text = "\n".join(lines)
    assert "approach step 1" in text and "first push move" in text and "within the safety limits" in text


def test_dry_run_reports_a_refused_plan():
    far = np.eye(4)
    far[:3, :3] = W[:3, :3]
    far[:3, 3] = W[:3, 3]
    robot = KinematicRobot(far)
    box = SafetyLimits(workspace_min_mm=(-10, 50, -100), workspace_max_mm=(60, 350, 500))  # start (y 0) outside
    res = deploy.dry_run(
        robot, FakeCamera(), control.Gains.paper(), FakePerception(), START, TARGET, box, FAST, W, say=lambda m: None
    )
    assert (res.status, res.exit_code) == ("safety_refusal", 3) and "workspace" in res.message
    assert robot.calls == []


# --- configuration and the command line --------------------------------------------------


def test_deploy_config_errors_name_the_field():
    with pytest.raises(ConfigError, match=r"deploy.max_moves: expected an integer >= 1, got 0"):
        deploy_config.DeployConfig(max_moves=0)
    with pytest.raises(ConfigError, match=r"deploy.min_depth_mm"):
        deploy_config.DeployConfig(min_depth_mm=7.0, max_depth_mm=6.0)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--robot", "sim", "--log", "L", "--start", "1,2,3"], "--start: expected 6 finite numbers"),
        (["--robot", "10.0.0.9", "--log", "L"], "--camera is required with --robot IP"),
        (["--robot", "sim", "--start", "0,0,0,0,0,0"], "--log RUNDIR is required"),
        (["--robot", "10.0.0.9", "--camera", "0", "--perception", "oracle", "--log", "L"], "needs --camera sim"),
        (["--robot", "sim", "--camera", "0", "--log", "L"], "--robot sim renders its own TacTip frames"),
    ],
)
def test_cli_usage_errors(argv, message, capsys):
    assert deploy_cli.main(argv) == 2
    assert message in capsys.readouterr().err


def test_cli_refuses_a_used_log_directory(tmp_path, capsys):
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "meta.json").write_text("{}")
    assert deploy_cli.main(["--robot", "sim", "--log", str(tmp_path / "run")]) == 2
    assert "not empty" in capsys.readouterr().err


def test_cli_sim_oracle_run_and_dry_run(tmp_path, capsys):
    log = tmp_path / "run"
    code = deploy_cli.main(
        [
            "--robot",
            "sim",
            "--perception",
            "oracle",
            "--max-moves",
            "3",
            "--log",
            str(log),
            "--quiet",
            "--frame-timeout-s",
            "10",
            "--max-frame-age-s",
            "5",
        ]
    )
    out = capsys.readouterr()
    assert code == 1 and "stopped after 3 moves" in out.err
    meta = json.loads((log / "meta.json").read_text())
    assert meta["robot"] == "sim" and meta["sim"]["object"] == "blue_square"
    assert meta["command"].startswith("mjx-push deploy")
    assert len(read_run(log).moves) == 3
    assert deploy_cli.main(["--robot", "sim", "--perception", "oracle", "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "dry run (nothing moves)" in out and "nothing was moved" in out


def test_hold_work_height_moves_a_command_only_along_the_surface_normal():
    """On a tilted work frame too: the command's work x becomes the start's, its work y, z and rotation stay."""
    W_tilt = pose_to_matrix_np((-85.0, -330.0, 70.0, 170.0, -80.0, 5.0))
    T_start = W_tilt @ pose_to_matrix_np((3.0, 0.0, 0.0, 0.0, 0.0, 0.0))
    T_cmd = W_tilt @ pose_to_matrix_np((-4.0, 12.0, 30.0, 10.0, 5.0, 0.0))
    held_w = np.linalg.inv(W_tilt) @ push_control.hold_work_height(T_cmd, T_start, W_tilt)
    cmd_w = np.linalg.inv(W_tilt) @ T_cmd
    assert held_w[0, 3] == pytest.approx(3.0, abs=POSE_TOL_MM)
    np.testing.assert_allclose(held_w[1:3, 3], cmd_w[1:3, 3], atol=POSE_TOL_MM)
    np.testing.assert_allclose(held_w[:3, :3], cmd_w[:3, :3], atol=1e-12)
