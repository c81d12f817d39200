"""`mjx-push deploy --robot 127.0.0.x` through the real ur_rtde client against `mjx-push ur-sim --twin blue_square`.

The simulator runs in a child process (ur_rtde's constructors hold the GIL while
they wait on the network); the deploy loop runs here, exactly as a user runs it
against a real arm, with the simulated TacTip's frames fetched from the twin.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

#: The real ur_rtde client has fixed network timeouts: these tests need the CPU to themselves.
pytestmark = pytest.mark.realtime

pytest.importorskip("rtde_control")
pytest.importorskip("rtde_receive")

from mjx_push.hardware import deploy, replay  # noqa: E402
from mjx_push.hardware.camera import CameraError  # noqa: E402
from mjx_push.hardware.runlog import read_run  # noqa: E402
from mjx_push.hardware.ur_sim import SubprocessServer  # noqa: E402
from mjx_push.hardware.ur_sim.tactip import UrSimTacTip  # noqa: E402

HOST = "127.0.0.21"
#: The twin renders each frame on request; on a loaded CI machine its render time (the frame's age) can
#: pass the 0.5 s default meant for a real camera.
LENIENT = ["--frame-timeout-s", "10", "--max-frame-age-s", "5"]
CONFIG = os.path.join(os.path.dirname(deploy.__file__), "configs", "ur_sim_tactip.yaml")
#: ur_rtde's C++ client calls std::terminate on some network timeouts; run it in a child process, as a user
#: does in a second terminal, so that an abort fails one test instead of the whole session.
DEPLOY_TIMEOUT_S = 600


def run_deploy(argv):
    """``mjx-push deploy ARGV`` in a child process: (exit code, stderr)."""
    p = subprocess.run(
        [sys.executable, "-m", "mjx_push.cli", "deploy", *argv],
        capture_output=True,
        text=True,
        timeout=DEPLOY_TIMEOUT_S,
    )
    return p.returncode, p.stderr


@pytest.fixture(scope="module")
def twin_server():
    # startup imports JAX, builds the scene and compiles the renderer: ~10 s on a loaded 2-core CPU
    with SubprocessServer(HOST, ["--twin", "blue_square", "--unlock-delay", "0"], startup_timeout=180) as server:
        yield server


def test_tactip_frame_server(twin_server):
    with UrSimTacTip(HOST) as cam:
        state = cam.state()
        frame, t = cam.latest(timeout_s=5.0)
        assert frame.shape == (480, 640) and frame.dtype == np.uint8 and frame.max() > 200
        info = cam.last_info
        assert info["index"] >= 1 and not info["protective_stop"]
        T_BS, T_BO = np.asarray(state["T_base_sensor"]), np.asarray(state["T_base_object"])
        # the arm starts 40 mm above start 1 with the object in front of the tip
        np.testing.assert_allclose(T_BS[:3, 3], [-85.0, -330.0, 110.0], atol=1e-3)
        assert 40.0 < T_BO[0, 3] - T_BS[0, 3] < 80.0
        with pytest.raises(CameraError, match="unknown request"):
            cam.request("SMILE")


def test_deploy_over_ur_rtde_pushes_toward_the_target_and_replays(twin_server, tmp_path, capsys):
    log = tmp_path / "run"
    argv = [
        "--robot",
        HOST,
        "--camera",
        "sim",
        "--config",
        CONFIG,
        "--max-moves",
        "6",
        "--log",
        str(log),
        "--quiet",
        *LENIENT,
    ]
    code, err = run_deploy(argv)
    assert code == 1 and "stopped after 6 moves" in err, err
    run = read_run(log)
    assert len(run.moves) == 6 and run.meta["robot"] == HOST and run.meta["perception"]["kind"] == "cnn"
    d_obj = [r["sim"]["object_target_yz_mm"] for r in run.moves]
    assert d_obj[0] - d_obj[-1] > 15.0, d_obj  # pushed ~5 mm a move toward the target
    for r in run.moves:
        assert 0.3 < r["sim"]["contact"][2] < 6.0  # in contact at every tap
        assert abs(r["prediction"][0] - r["sim"]["contact"][2]) < 0.5
    assert replay.main([str(log)]) == 0  # the ur-sim run replays offline too
    assert "6 commands reproduced" in capsys.readouterr().out


def test_protective_stop_surfaces_as_the_deploy_safety_stop(twin_server, tmp_path):
    # A start pose 9.5 mm below start 1: the safety layer allows it (in the workspace box), but the tip
    # dips into the foam on the way down and the twin's controller raises a protective stop.
    log = tmp_path / "run"
    argv = [
        "--robot",
        HOST,
        "--camera",
        "sim",
        "--config",
        CONFIG,
        "--perception",
        "oracle",
        "--start=-9.5,0,0,0,0,0",
        "--max-moves",
        "3",
        "--log",
        str(log),
        "--quiet",
        *LENIENT,
    ]
    code, err = run_deploy(argv)
    assert code == 6, err
    assert "SAFETY STOP: protective stop" in err
    summary = json.loads((log / "summary.json").read_text())
    assert summary["status"] == "protective_stop" and summary["moves"] == 0
    with UrSimTacTip(HOST) as cam:
        assert cam.state()["protective_stop"]


def test_ur_sim_twin_options_are_checked():
    from mjx_push.hardware.ur_sim import server

    with pytest.raises(SystemExit):
        server.main(["--host", "127.0.0.29", "--twin", "blue_square", "--arm", "a:b"])
    with pytest.raises(SystemExit):
        server.main(["--host", "127.0.0.29", "--tactip-port", "30101"])
