"""mjx-push replay: a recorded sim run reproduces exactly; tampered logs are caught, move by move."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from mjx_push import control
from mjx_push.hardware import deploy, deploy_config, perceivers, replay
from mjx_push.hardware.config import RobotConfig
from mjx_push.hardware.runlog import RunLog, read_run
from mjx_push.hardware.sim_robot import SimRobot, SimTacTip, build_push_twin

CFG = RobotConfig()


def record(path, scene, perception_kind, moves):
    tw, scene, _, _ = build_push_twin("blue_square", deploy_config.DEFAULT_START, scene=scene)
    cam = SimTacTip(tw, scene.prisms)
    cam.warm_up()
    perception = perceivers.CNNPerception() if perception_kind == "cnn" else perceivers.OraclePerception(cam)
    perception.warm_up()
    res = deploy.run_deploy(
        SimRobot(tw),
        cam,
        control.Gains.paper(),
        perception,
        deploy_config.DEFAULT_START,
        deploy_config.DEFAULT_TARGET,
        CFG.safety,
        RunLog(path),
        deploy_config.DeployConfig(max_moves=moves, frame_timeout_s=10.0, max_frame_age_s=5.0),
        CFG.work_frame,
    )
    assert res.moves == moves, res.message
    return path


@pytest.fixture(scope="module")
def cnn_run(tmp_path_factory, blue_scene):
    return record(tmp_path_factory.mktemp("replay") / "run", blue_scene, "cnn", 5)


def copy_run(src, tmp_path):
    dst = tmp_path / "copy"
    shutil.copytree(src, dst)
    return dst


def edit_move(run_dir, k, fn):
    path = run_dir / "moves.jsonl"
    lines = path.read_text().splitlines()
    rec = json.loads(lines[k])
    fn(rec)
    lines[k] = json.dumps(rec)
    path.write_text("\n".join(lines) + "\n")


def test_replay_reproduces_the_recorded_commands(cnn_run, capsys):
    rep = replay.replay_run(cnn_run)
    assert rep.ok, rep.mismatches
    assert (rep.moves, rep.commands) == (5, 5)
    assert all(v == 0.0 for v in rep.max_diff.values()), rep.max_diff  # same machine: bit for bit
    assert replay.main([str(cnn_run)]) == 0
    assert "5 commands reproduced within 0.001 mm / 0.001 deg" in capsys.readouterr().out


def test_replay_detects_a_tampered_command(cnn_run, tmp_path, capsys):
    run = copy_run(cnn_run, tmp_path)

    def nudge(rec):
        rec["command"][1][3] += 0.01  # 10 micrometres in base y: above the 1 micrometre tolerance

    edit_move(run, 2, nudge)
    rep = replay.replay_run(run)
    assert len(rep.mismatches) == 1 and rep.mismatches[0].startswith("move 2: command differs from the log by 0.01")
    assert replay.main([str(run)]) == 1
    err = capsys.readouterr().err
    assert "MISMATCH move 2: command differs" in err and "1 mismatch(es) in 5 moves" in err
    assert replay.main([str(run), "--tol-mm", "0.1"]) == 0  # named tolerance


def test_replay_detects_a_swapped_frame_and_a_doctored_prediction(cnn_run, tmp_path):
    run = copy_run(cnn_run, tmp_path)
    shutil.copy(run / "frames" / "move_0003.png", run / "frames" / "move_0001.png")
    edit_move(run, 4, lambda rec: rec["prediction"].__setitem__(0, rec["prediction"][0] + 0.3))
    rep = replay.replay_run(run)
    text = "\n".join(rep.mismatches)
    assert "move 1: preprocessed image differs" in text and "move 1: prediction" in text
    assert "move 4: prediction" in text
    # the replayed (true) perception drives the controller, so the doctored move's command disagrees too
    assert "move 4: command differs" in text


def test_replay_of_processed_only_and_killed_runs(cnn_run, tmp_path):
    run = copy_run(cnn_run, tmp_path)
    shutil.rmtree(run / "frames")
    for k in range(5):
        edit_move(run, k, lambda rec: rec.__setitem__("frame", None))
    (run / "summary.json").unlink()
    rep = replay.replay_run(run)
    assert rep.ok, rep.mismatches
    assert any("no summary.json" in n for n in rep.notes)
    edit_move(run, 4, lambda rec: rec.__setitem__("move", 7))
    assert any("out of order" in m for m in replay.replay_run(run).mismatches)


def test_replay_of_an_oracle_run(tmp_path, blue_scene):
    run = record(tmp_path / "run", blue_scene, "oracle", 4)
    rep = replay.replay_run(run)
    assert rep.ok and rep.commands == 4
    assert any("logged predictions drive the controller" in n for n in rep.notes)


def test_replay_of_a_missing_log(tmp_path, capsys):
    assert replay.main([str(tmp_path / "nothing")]) == 2
    assert "not a deploy run log" in capsys.readouterr().err


def test_run_log_round_trip(tmp_path):
    log = RunLog(tmp_path / "r")
    log.start({"gains": control.Gains.paper().to_dict(), "x": np.float32(1.5)})
    frame = (np.arange(480 * 640) % 251).astype(np.uint8).reshape(480, 640)
    log.move(
        {"move": 0, "prediction": np.array([2.0, 0.5, -0.5]), "sensor": np.eye(4)},
        frame,
        np.full((128, 128), 0.25, np.float32),
    )
    log.finish({"status": "max_moves", "moves": 1})
    run = read_run(tmp_path / "r")
    assert run.meta["x"] == 1.5 and run.meta["format"] == "mjx_push.deploy_run/1"
    np.testing.assert_array_equal(run.frame(0), frame)  # lossless
    assert run.processed(0).dtype == np.float32 and run.summary["moves"] == 1
    with pytest.raises(FileExistsError, match="not empty"):
        RunLog(tmp_path / "r")
    with pytest.raises(ValueError, match=r"run log frames: 'jpeg' is not one of \['raw', 'processed'\]"):
        RunLog(tmp_path / "q", frames="jpeg")
