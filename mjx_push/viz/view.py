"""``mjx-push view SCENARIO``: the model a scenario's trials really run, opened in MuJoCo's interactive viewer.

The model is built as the batch builds it (``engine.build_scene(object, physics)``: the scenario's solver,
timestep, cone and contact settings), with one trial's randomised physics written into it as
``trial.trial_model`` writes them into the MJX model (surface heightfield, tip and foam friction, mass and centre
of mass), the object placed and the TacTip at the start pose. The MJCF files in ``scenes/mjcf/`` are the default
physics only; this is the scenario's.
"""

from __future__ import annotations

import argparse
import os
import sys

import jax
import mujoco
import mujoco.viewer
import numpy as np

from mjx_push import engine, geometry, randomize
from mjx_push.scenario import Scenario, ScenarioError, load_scenario


def apply_trial(model: mujoco.MjModel, static, p) -> None:
    """Write one trial's randomised physics (``TrialParams`` of one trial, NumPy leaves) into the C ``model``."""
    tip, surf = list(static.tip_object_pair_ids), list(static.object_surface_pair_ids)
    model.pair_friction[tip, :2] = float(p.tip_friction)
    model.pair_friction[surf, :2] = float(p.surface_friction)
    b = static.object_body_id
    model.body_mass[b] *= float(p.mass_scale)
    model.body_inertia[b] *= float(p.mass_scale)
    model.body_ipos[b] += np.asarray(p.com_offset_mm, np.float64) / geometry.MM_PER_M
    hid = model.geom_dataid[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "surface")]
    adr, data = model.hfield_adr[hid], np.asarray(p.hfield_data)
    model.hfield_data[adr : adr + data.size] = data


def viewer_model(sc: Scenario, trial_index: int = 0) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """The C model and state of trial ``trial_index`` of ``sc`` at its start (object placed, tip at the start)."""
    n = sc.n_trials
    if isinstance(trial_index, bool) or not isinstance(trial_index, int) or not 0 <= trial_index < n:
        raise ScenarioError(f"--trial {trial_index}: out of range; {sc.name} has trials 0 to {n - 1}")
    scene = engine.build_scene(sc.object, sc.physics)
    params = randomize.draw_params(scene, sc.trial_specs(), sc.controller(), sc.randomization, sc.seed)
    p = jax.tree.map(lambda x: np.asarray(x[trial_index]), params)
    model = scene.mj_model
    apply_trial(model, scene.static, p)
    data = mujoco.MjData(model)
    a = scene.static.object_qpos_adr
    data.qpos[a : a + 7] = p.object_qpos
    T = np.asarray(p.T_start, np.float64)
    data.mocap_pos[scene.static.mocap_id] = T[:3, 3] / geometry.MM_PER_M
    mujoco.mju_mat2Quat(data.mocap_quat[scene.static.mocap_id], np.ascontiguousarray(T[:3, :3]).ravel())
    mujoco.mj_forward(model, data)
    return model, data


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="mjx-push view",
        description="Open a scenario's simulated model (its physics "
        "options, one trial's randomised physics, the object placed) in mujoco.viewer.",
    )
    p.add_argument("scenario", help="scenario YAML (see mjx_push/scenes/examples/)")
    p.add_argument("--trial", type=int, default=0, help="whose randomised physics and placement (default 0)")
    return p


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        print(
            "mjx-push view: error: no desktop (DISPLAY is not set); the viewer needs one. On a headless machine "
            "`mjx-push video RUN_DIR --trial N` renders a run instead",
            file=sys.stderr,
        )
        return 2
    try:
        model, data = viewer_model(load_scenario(args.scenario), args.trial)
    except (ScenarioError, FileNotFoundError) as e:
        print(f"mjx-push view: error: {e}", file=sys.stderr)
        return 2
    solver, cone = mujoco.mjtSolver(model.opt.solver).name[6:].title(), mujoco.mjtCone(model.opt.cone).name[7:].lower()
    print(
        f"timestep {model.opt.timestep:g} s, {solver} {model.opt.iterations}/{model.opt.ls_iterations} iterations, "
        f"{cone} cone; the TacTip is a mocap body: drag it with Ctrl + right mouse"
    )
    mujoco.viewer.launch(model, data)
    return 0


if __name__ == "__main__":
    sys.exit(main())
