"""The closed-loop MJX push trial: straight pushes, convergence, statuses, jvp, and C MuJoCo agreement.

All batch tests share one compiled function (conftest: 4 trials, 80 moves).
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import SMALL_BATCH, SMALL_MAX_MOVES, no_randomization, run_batch

from mjx_push import control, engine, frames, randomize, results, trial, twin
from mjx_push.placement import Placement
from mjx_push.scenario import Randomization
from mjx_push.scenes import catalog

NO_RAND = no_randomization()
LATERAL_OFFSET_MM = 20.0  # straight push: the object's centre stays this close to the sensor axis
OBJECT_AGREE_MM = 3.0  # MJX vs C MuJoCo: object position after a few moves
#: Regression bounds: the simulated loop does not yet reach the paper's accuracy (Experiment 1 on an
#: H100: 68 % reached, y_targ 9.6 +- 4.9 mm; benchmarks/RESULTS.md). These catch regressions.
Y_TARG_MEAN_MAX_MM = 12.0
MIN_REACHED = 3  # of the 4 trials
#: The held command's clearance against the exact arc: the heightfield's bilinear read (0.05 mm) plus float32.
CLEARANCE_TOL_MM = 0.1
#: How far the held command must climb for the clearance check to mean something: 50x its tolerance (the 700 mm
#: sheet's arc rises ~8.6 mm over the test's 80 moves).
MIN_CLIMB_MM = 5.0


def _params(scene, specs, gains=None, rand=NO_RAND, seed=0):
    specs = (specs * SMALL_BATCH)[:SMALL_BATCH]
    return randomize.draw_params(scene, specs, gains or control.Gains.paper(), rand, seed)


def _run(scene, params, cfg):
    return run_batch(scene, params, cfg, chunk=SMALL_BATCH)


def test_tip_friction_scale_multiplies_the_drawn_friction(blue_scene):
    """``Randomization.tip_friction_scale`` scales the calibrated tip friction and leaves every other draw alone."""
    spec = randomize.TrialSpec("planar", (0, 0, 0, 0, 0, 0), (0, 200, 400, 0, 0, 0), Placement("corner"))
    base = _params(blue_scene, [spec], rand=Randomization(), seed=5)
    assumed = _params(blue_scene, [spec], rand=Randomization().replace(tip_friction_scale=3.0), seed=5)
    np.testing.assert_allclose(assumed.tip_friction, 3.0 * base.tip_friction, rtol=1e-6)
    np.testing.assert_array_equal(assumed.surface_friction, base.surface_friction)
    np.testing.assert_array_equal(assumed.object_qpos, base.object_qpos)
    # the calibrated default: the prisms' skin coefficient 1.0 x 0.3, randomised by +-10 % (clipped to [0.5, 1.5])
    from mjx_push.scenes import objects

    assert catalog.BUILTIN_OBJECTS["blue_square"].tip_friction == pytest.approx(objects.SKIN_FRICTION_CALIBRATION)
    assert np.all((base.tip_friction > 0.15) & (base.tip_friction < 0.45))


def test_straight_push_keeps_prism_in_front(blue_scene, small_cfg):
    """Alignment off, pointing straight: the prism goes ahead of the tip without sliding off."""
    d = control.Gains.paper().to_dict()
    d.update(align_kp=0.0, align_kd=0.0)
    spec = randomize.TrialSpec("planar", (0, 0, 0, 0, 0, 0), (0, 0, 1000, 0, 0, 0), Placement("face"))
    res, rec = _run(blue_scene, _params(blue_scene, [spec], control.Gains.from_dict(d)), small_cfg)
    assert np.all(res["status"] == trial.MAX_MOVES), res["status"]
    for i in range(SMALL_BATCH):
        # In the surface plane (work y, z): the object's origin lies on its base, below the tip.
        o, s, a = rec["object_pos_w"][i][:, 1:], rec["sensor_pos_w"][i][:, 1:], rec["sensor_axis_w"][i][:, 1:]
        a = a / np.linalg.norm(a, axis=-1, keepdims=True)
        d = o - s
        ahead = np.sum(d * a, -1)
        lateral = np.linalg.norm(d - ahead[:, None] * a, axis=-1)
        assert np.linalg.norm(o[-1] - o[0]) > 100.0, "the object must be pushed along"
        assert np.all(ahead > 20.0), "the object stays ahead of the tip"
        assert np.all(lateral < LATERAL_OFFSET_MM), lateral.max()
        assert np.mean(rec["contact_true"][i, 5:, 0] > 0) > 0.9, "the tip stays in contact"


def test_small_closed_loop_batch_converges(blue_scene, small_cfg):
    specs = [
        randomize.TrialSpec("planar", (0, 0, 0, 0, 0, 0), (0, 0, 200, 0, 0, 0), Placement("face", off, 0.0))
        for off in (-10.0, 0.0, 10.0, 5.0)
    ]
    res, _ = _run(blue_scene, _params(blue_scene, specs, rand=Randomization()), small_cfg)
    reached = res["status"] == trial.REACHED
    assert reached.sum() >= MIN_REACHED, ([trial.STATUS_NAMES[s] for s in res["status"]], res["distance_mm"])
    assert float(np.mean(res["y_targ_mm"][reached])) < Y_TARG_MEAN_MAX_MM, res["y_targ_mm"]
    assert not np.any(res["status"] == trial.DIVERGED)


def test_commands_keep_the_start_clearance_on_a_curved_surface(blue_scene, small_cfg):
    """follow_surface (the default): every move's command sits at the start's height above the convex foam
    (the exact arc), while that height itself changes by more than MIN_CLIMB_MM along the push. The command is the
    recorded pose less the tap's net forward step along the sensor axis."""
    from mjx_push.scenes import surfaces

    assert small_cfg.follow_surface
    spec = randomize.TrialSpec("convex", (45, 0, 0, 0, 0, 0), (0, 200, 400, 0, 0, 0), Placement("face", 10.0, 10.0))
    p = _params(blue_scene, [spec], rand=Randomization(), seed=2)
    _, rec = _run(blue_scene, p, small_cfg)
    start_w = frames.base_point_to_work_np(np.asarray(p.T_start[0, :3, 3], np.float64))
    start_clear = start_w[0] - surfaces.surface_x_w_mm("convex", start_w[1], start_w[2])
    net_mm = small_cfg.tap_forward_mm - small_cfg.tap_back_mm
    for i in range(SMALL_BATCH):
        on = rec["active"][i]
        axis = rec["sensor_axis_w"][i][on] / np.linalg.norm(rec["sensor_axis_w"][i][on], axis=-1, keepdims=True)
        cmd = rec["sensor_pos_w"][i][on].astype(np.float64) - net_mm * axis
        clear = cmd[:, 0] - surfaces.surface_x_w_mm("convex", cmd[:, 1], cmd[:, 2])
        np.testing.assert_allclose(clear, start_clear, atol=CLEARANCE_TOL_MM)
        assert np.ptp(cmd[:, 0]) > MIN_CLIMB_MM, "the push must climb the arc for the hold to be tested"


def test_diverging_gains_reported_as_diverged(blue_scene, small_cfg):
    """Absurd servo gains throw the object: the trial must say so, not average it in."""
    d = control.Gains.paper().to_dict()
    d["kp"] = [0, 0, 400.0, 0.9, 0.9, 0]
    spec = randomize.TrialSpec("planar", (0, 0, 0, 0, 0, 0), (0, 200, 400, 0, 0, 0), Placement("face"))
    res, _ = _run(blue_scene, _params(blue_scene, [spec], control.Gains.from_dict(d)), small_cfg)
    assert np.all(res["status"] == trial.DIVERGED), [trial.STATUS_NAMES[s] for s in res["status"]]
    summary = results.summarize(res)
    assert summary["reached"] == 0 and summary["y_targ_mean_mm"] is None


def test_mjx_trial_matches_c_mujoco_twin(blue_scene):
    """Open-loop taps (all gains zero: each command is the robot's pose) in MJX and in C MuJoCo agree."""
    cfg = dataclasses.replace(trial.TrialConfig(), max_moves=4)
    zero = jax.tree.map(jnp.zeros_like, control.Gains.paper()).replace(stop_radius=jnp.array(20.0))
    spec = randomize.TrialSpec("planar", (0, 0, 0, 0, 0, 0), (0, 200, 400, 0, 0, 0), Placement("face", 10.0, 0.0))
    p = _params(blue_scene, [spec], gains=zero)
    res, rec = run_batch(blue_scene, jax.tree.map(lambda x: x[:1], p), cfg)
    p1 = jax.tree.map(lambda x: np.asarray(x[0]), p)
    tw = twin.PushTwin(blue_scene.mj_model, blue_scene.static, cfg)
    tw.reset(p1.object_qpos, p1.T_start)
    for k in range(cfg.max_moves):
        tw.move_to(tw.T)
        tw.tap()
        tw.finish_tap()
        o_w = np.linalg.inv(np.asarray(frames.work_frame_matrix(), np.float64)) @ tw.object_matrix()
        np.testing.assert_allclose(o_w[:3, 3], rec["object_pos_w"][0, k], atol=OBJECT_AGREE_MM)
    assert rec["object_pos_w"][0, -1, 2] - rec["object_pos_w"][0, 0, 2] > 5.0, "the taps must push the object"


def test_jvp_wrt_gains_runs_through_a_trial():
    """Forward mode through a whole trial: finite tangents on the pyramidal cone (MJX 3.17's elliptic gives NaN)."""
    from mjx_push.physics import Physics

    scene = engine.build_scene(catalog.BUILTIN_OBJECTS["blue_square"], Physics(cone="pyramidal"))
    cfg = dataclasses.replace(trial.TrialConfig(), max_moves=2, initial_settle_substeps=4)
    spec = randomize.TrialSpec("planar", (0, 0, 0, 0, 0, 0), (0, 200, 400, 0, 0, 0), Placement("face", 10.0, 5.0))
    p = jax.tree.map(lambda x: x[0], _params(scene, [spec]))

    def final_x(gains):
        r, _ = trial.run_trial(scene.mjx_model, scene.static, scene.prisms, p.replace(gains=gains), cfg)
        return r.T_sensor_w[:3, 3]

    tangent_dir = jax.tree.map(jnp.zeros_like, p.gains).replace(kp=jnp.array([0, 0, 1.0, 0, 0, 0]))
    val, tan = jax.jit(lambda g, t: jax.jvp(final_x, (g,), (t,)))(p.gains, tangent_dir)
    assert np.all(np.isfinite(np.asarray(val))) and np.all(np.isfinite(np.asarray(tan)))
    assert float(jnp.abs(tan).max()) > 0, "the depth gain must move the sensor"


def test_cli_run_pushes_a_scenario_only_prism(tmp_path):
    """A prism defined only in a scenario file runs through `mjx-push run` like the built-ins."""
    import json

    import yaml

    from mjx_push import cli

    sc = {
        "name": "wedge",
        "seed": 4,
        "trials": 1,
        "max_moves": SMALL_MAX_MOVES,
        "object": {
            "name": "wedge",
            "vertices_mm": [[-35, -30], [35, -30], [35, 10], [0, 35], [-35, 10]],
            "height_mm": 50,
            "mass_kg": 0.15,
            "friction": 0.5,
        },
        "target": [0, 0, 200, 0, 0, 0],
        "contact_offset_mm": [-10, 0, 10, 5],
    }
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(sc))
    assert cli.main(["run", str(tmp_path / "s.yaml"), "--out", str(tmp_path / "out"), "--no-progress"]) == 0
    out = json.loads((tmp_path / "out" / "results.json").read_text())
    assert (tmp_path / "out" / "trajectories.png").stat().st_size > 10_000
    assert len(np.load(tmp_path / "out" / "trajectories.npz")["move_active"]) == SMALL_BATCH
    reached = [t for t in out["trials"] if t["status"] == "reached"]
    assert len(reached) >= MIN_REACHED, [t["status"] for t in out["trials"]]
    assert out["summary"]["y_targ_mean_mm"] < Y_TARG_MEAN_MAX_MM
    assert out["sheet"] == {"length_mm": 700.0, "rise_mm": 45.0}, "results.json records the (default) sheet"


def test_c_twin_closed_loop_runs_the_same_controller(blue_scene):
    """The C MuJoCo twin plays a closed-loop trial with the MJX trial's controller and oracle."""
    cfg = dataclasses.replace(trial.TrialConfig(), max_moves=6)
    spec = randomize.TrialSpec("planar", (0, 0, 0, 0, 0, 0), (0, 200, 400, 0, 0, 0), Placement("face"))
    p = jax.tree.map(lambda x: np.asarray(x[0]), _params(blue_scene, [spec], rand=Randomization()))
    tw = twin.PushTwin(blue_scene.mj_model, blue_scene.static, cfg)
    mass0 = float(tw.model.body_mass[blue_scene.static.object_body_id])
    status, moves, y_targ, distance = twin.run_closed_loop(tw, p, blue_scene.prisms)
    assert status == trial.MAX_MOVES and moves == 6
    assert 380.0 < distance < 447.0, "six ~5 mm moves towards the target, 447 mm away at the start"
    assert float(tw.model.body_mass[blue_scene.static.object_body_id]) == pytest.approx(mass0), "randomisation undone"
