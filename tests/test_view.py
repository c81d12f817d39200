"""``mjx-push view``: the model handed to mujoco.viewer is the one the batch runs (options, one trial's physics)."""

import dataclasses

import jax
import mujoco
import mujoco.viewer
import numpy as np
import pytest
import yaml
from mujoco import mjx

from mjx_push import cli, engine, geometry, randomize, trial
from mjx_push.scenario import load_scenario
from mjx_push.viz import view

#: float32 (MJX) against float64 (C model) values of the same product: a few ulps.
RTOL = 1e-6
#: Model arrays a trial's physics lives in (trial.trial_model writes the randomised ones).
MODEL_ARRAYS = (
    "pair_friction",
    "pair_solref",
    "pair_solimp",
    "pair_margin",
    "body_mass",
    "body_inertia",
    "body_ipos",
    "hfield_data",
    "geom_size",
    "geom_pos",
    "numeric_data",
)

SCENARIO = {
    "name": "view_check",
    "surface": "convex",
    "object": "hexagon",
    "contact_offset_mm": [-10, 5],
    "trials": 2,
    "seed": 4,
    "sheet": {"length_mm": 760, "rise_mm": 40},
    "physics": {
        "timestep_s": 0.004,
        "iterations": 7,
        "ls_iterations": 5,
        "tip_timeconst_s": 0.03,
        "cone": "pyramidal",
        "tip_condim": 6,
        "tip_rolling_mm": 0.2,
    },
    "randomization": {"friction_rel_sd": 0.2, "mass_rel_sd": 0.2, "com_offset_sd_mm": 4.0},
}


def _runtime_model(sc, i):
    """What trial ``i`` of ``sc`` runs on in the batch: the scene's MJX model through trial.trial_model."""
    scene = engine.build_scene(sc.object, sc.physics)
    params = randomize.draw_params(scene, sc.trial_specs(), sc.controller(), sc.randomization, sc.seed)
    p = jax.tree.map(lambda x: x[i], params)
    return trial.trial_model(scene.mjx_model, scene.static, p), p, scene.static


def test_view_hands_the_viewer_the_runtime_model(tmp_path, monkeypatch):
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(SCENARIO))
    seen = {}
    monkeypatch.setattr(mujoco.viewer, "launch", lambda model, data: seen.update(model=model, data=data))
    monkeypatch.setenv("DISPLAY", ":0")  # the viewer's launch is replaced; the command only checks there is a desktop
    assert cli.main(["view", str(path), "--trial", "3"]) == 0
    model, data = seen["model"], seen["data"]
    runtime, p, static = _runtime_model(load_scenario(path), 3)
    shown = mjx.put_model(model)
    for f in dataclasses.fields(runtime.opt):
        if f.name != "_impl":
            np.testing.assert_array_equal(
                np.asarray(getattr(shown.opt, f.name)),
                np.asarray(getattr(runtime.opt, f.name)),
                err_msg=f"opt.{f.name}",
            )
    assert model.opt.timestep == pytest.approx(0.004) and model.opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL
    for name in MODEL_ARRAYS:
        np.testing.assert_allclose(
            np.asarray(getattr(shown, name)), np.asarray(getattr(runtime, name)), rtol=RTOL, atol=1e-9, err_msg=name
        )
    # trial 3's randomised physics differ from the scene's defaults, so the comparison above could fail
    default = engine.build_scene(load_scenario(path).object, load_scenario(path).physics).mj_model
    assert not np.allclose(default.pair_friction, model.pair_friction)
    assert not np.allclose(default.body_mass, model.body_mass)
    a = static.object_qpos_adr
    np.testing.assert_allclose(data.qpos[a : a + 7], np.asarray(p.object_qpos), rtol=RTOL)
    pos, quat = geometry.matrix_mm_to_mujoco(p.T_start)
    np.testing.assert_allclose(data.mocap_pos[static.mocap_id], np.asarray(pos), atol=1e-7)
    q = np.asarray(quat)
    assert abs(abs(np.dot(data.mocap_quat[static.mocap_id], q)) - 1) < 1e-6


def test_view_without_a_desktop_or_with_a_bad_trial_says_so(tmp_path, monkeypatch, capsys):
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump({"object": "blue_square", "trials": 2}))
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert view.main([str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert "DISPLAY" in err and "mjx-push video" in err and len(err.splitlines()) == 1
    monkeypatch.setenv("DISPLAY", ":0")
    assert view.main([str(path), "--trial", "2"]) == 2
    err = capsys.readouterr().err.strip()
    assert "--trial 2: out of range" in err and "0 to 1" in err
