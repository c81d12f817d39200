"""The simulated twin behind the Robot interface: it pushes, and the safety layer guards it like a UR5."""

import numpy as np
import pytest
from conftest import no_randomization

from mjx_push import control, randomize, trial, twin
from mjx_push.hardware import config, safety
from mjx_push.hardware.sim_robot import SimRobot, SimTacTip
from mjx_push.placement import Placement

CONTACT_OVER_NOISE = 1.5  # a pressed frame differs from a free one by more than two free frames do


@pytest.fixture()
def sim(blue_scene):
    spec = randomize.TrialSpec("planar", (0, 0, 0, 0, 0, 0), (0, 200, 400, 0, 0, 0), Placement("face"))
    p = randomize.draw_params(blue_scene, [spec], control.Gains.paper(), no_randomization(), 0)
    tw = twin.PushTwin(blue_scene.mj_model, blue_scene.static, trial.TrialConfig())
    tw.reset(np.asarray(p.object_qpos[0]), np.asarray(p.T_start[0]))
    return tw, SimRobot(tw)


def test_taps_push_the_object(sim):
    tw, robot = sim
    z0 = tw.object_matrix()[0, 3]  # base x = work z, the push direction at start 1
    seen = []
    for _ in range(3):
        robot.tap(on_contact=seen.append)
    assert len(seen) == 3
    assert tw.object_matrix()[0, 3] - z0 > 5.0
    np.testing.assert_allclose(robot.sensor_pose()[:3, 3], seen[-1][:3, 3] - 5.0 * seen[-1][:3, 2], atol=1e-9)


def test_safe_robot_refuses_before_the_twin_moves(sim):
    tw, robot = sim
    cfg = config.RobotConfig(ip="sim")
    safe = safety.SafeRobot(robot, cfg.safety, cfg.work_frame)
    T = robot.sensor_pose()
    far = T.copy()
    far[:3, 3] += 200.0 * T[:3, 1]  # 200 mm sideways in one move
    with pytest.raises(safety.SafetyViolation):
        safe.move_to(far)
    np.testing.assert_array_equal(robot.sensor_pose(), T)
    assert robot.stops == 1
    robot.close()
    with pytest.raises(Exception, match="closed"):
        robot.move_to(T)


def test_sim_tactip_sees_contact(sim, blue_scene):
    tw, robot = sim
    cam = SimTacTip(tw, blue_scene.prisms)
    free, free2 = cam.frame(), cam.frame()
    images = []
    robot.tap(on_contact=lambda T: images.append(cam.frame()))
    assert free.shape == (480, 640) and free.dtype == np.uint8
    noise = np.abs(free2.astype(float) - free.astype(float)).mean()  # nuisance alone (new noise draw)
    pressed = np.abs(images[0].astype(float) - free.astype(float)).mean()
    assert pressed > CONTACT_OVER_NOISE * noise, (pressed, noise)


def test_a_slow_render_is_not_a_stale_frame(sim, blue_scene, monkeypatch):
    """The sim camera stamps its frame when the render ends: a render slower than the frame-age limit (a
    loaded CPU) passes the deploy/collect age check, while a frame really held back still fails it."""
    import time

    tw, _ = sim
    cam = SimTacTip(tw, blue_scene.prisms)
    slow = 0.3
    render = cam.frame
    monkeypatch.setattr(cam, "frame", lambda: (time.sleep(slow), render())[1])
    t_asked = time.monotonic()
    img, t_frame = cam.latest(newer_than=t_asked)
    assert t_frame - t_asked >= slow
    safety.check_frame_age(t_frame, max_age_s=0.1)
    with pytest.raises(safety.FrameTimeout):
        safety.check_frame_age(t_frame, max_age_s=0.1, now=t_frame + 0.2)
