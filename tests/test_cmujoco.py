"""The ``mujoco`` backend: its NumPy ports against the JAX code, its C trial, and ``auto``'s choice.

The cross-engine agreement of whole trials is ``tests/test_engine.py``'s (it shares that file's MJX compile).
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import no_randomization

from mjx_push import contact, control, engine, experiments, frames, geometry, randomize, schedule, trial, validation
from mjx_push.engine import backend, cbackend, cmujoco, np_ports
from mjx_push.engine.options import RunOptions
from mjx_push.placement import Placement
from mjx_push.scenario import Randomization
from mjx_push.scenes import catalog

#: float32 JAX vs float64 NumPy on poses of a few hundred mm.
ATOL_MM = 2e-3
ATOL_DEG = 2e-3


def _random_gains(rng):
    d = control.Gains.paper().to_dict()
    for f in ("kp", "ki", "kd"):
        d[f] = rng.uniform(0, 1.0, 6).tolist()
    d["int_clip"] = rng.uniform(1, 30, 6).tolist()
    for f in ("align_kp", "align_ki", "align_kd"):
        d[f] = float(rng.uniform(0, 1))
    d["align_clip"] = float(rng.uniform(1, 10))
    d["approach_radius"] = float(rng.uniform(0, 400))
    d["align_int_band"] = float(rng.uniform(5, 60))
    d["reference_contact"] = [0, 0, float(rng.uniform(1, 3)), float(rng.uniform(-5, 5)), float(rng.uniform(-5, 5)), 0]
    return control.Gains.from_dict(d)


def _random_pose(rng, t=300.0, a=180.0):
    return np.concatenate([rng.uniform(-t, t, 3), rng.uniform(-a, a, 3)])


def test_status_codes_and_records_match_the_trial():
    assert cmujoco.STATUS_NAMES == trial.STATUS_NAMES
    assert list(cmujoco.RECORD_SHAPES) == [f.name for f in dataclasses.fields(trial.MoveRecord)]
    assert (cmujoco.REACHED, cmujoco.DIVERGED) == (trial.REACHED, trial.DIVERGED)


def test_numpy_controller_knows_every_gains_field():
    """The NumPy port's field list is control's (a new Gains field must reach both), and none it removed."""
    assert set(np_ports.GAIN_FIELDS) == set(control.VECTOR_FIELDS + control.SCALAR_FIELDS)
    assert not set(np_ports.GAIN_FIELDS) & set(control.REMOVED_FIELDS)
    assert set(np_ports.init_state()) == {f.name for f in dataclasses.fields(control.ControllerState)}


def test_numpy_controller_matches_control_step():
    rng = np.random.default_rng(0)
    step = jax.jit(control.step)
    for i in range(40):
        g = _random_gains(rng)
        T_BS = np.asarray(geometry.pose_to_matrix(jnp.asarray(_random_pose(rng), jnp.float32)), np.float64)
        T_BT = np.asarray(geometry.pose_to_matrix(jnp.asarray(_random_pose(rng), jnp.float32)), np.float64)
        c = np.array([0, 0, rng.uniform(-1, 5), rng.uniform(-30, 30), rng.uniform(-30, 30), 0], np.float32)
        started = bool(i % 3)
        st = control.ControllerState(
            jnp.asarray(rng.uniform(-5, 5, 6), jnp.float32),
            jnp.asarray(rng.uniform(-5, 5, 6), jnp.float32),
            jnp.asarray(rng.uniform(-50, 50), jnp.float32),
            jnp.asarray(rng.uniform(-50, 50), jnp.float32),
            jnp.asarray(started),
        )
        new_j, out_j = step(g, st, jnp.asarray(T_BS, jnp.float32), jnp.asarray(c), jnp.asarray(T_BT, jnp.float32))
        st_np = {
            "integral": np.asarray(st.integral, np.float64),
            "e_prev": np.asarray(st.e_prev, np.float64),
            "align_integral": float(st.align_integral),
            "eps_prev": float(st.eps_prev),
            "started": started,
        }
        new_n, out_n = np_ports.control_step(np_ports.gains_from(g), st_np, T_BS, c.astype(np.float64), T_BT)
        np.testing.assert_allclose(out_n["matrix"], np.asarray(out_j.matrix), atol=ATOL_MM)
        np.testing.assert_allclose(out_n["error"], np.asarray(out_j.error), atol=ATOL_DEG)
        np.testing.assert_allclose(out_n["servo"], np.asarray(out_j.servo), atol=ATOL_DEG)
        np.testing.assert_allclose(out_n["bearing"], float(out_j.bearing), atol=5e-3)
        np.testing.assert_allclose(out_n["distance"], float(out_j.distance), rtol=1e-5, atol=ATOL_MM)
        np.testing.assert_allclose(out_n["align"], float(out_j.align), atol=2e-3)
        assert out_n["aligning"] == bool(out_j.aligning)
        np.testing.assert_allclose(new_n["integral"], np.asarray(new_j.integral), atol=ATOL_DEG)
        np.testing.assert_allclose(new_n["align_integral"], float(new_j.align_integral), atol=5e-3)
        d_n = np_ports.target_offset(T_BS, T_BT)
        d_j = control.target_offset(jnp.asarray(T_BS, jnp.float32), jnp.asarray(T_BT, jnp.float32))
        np.testing.assert_allclose(d_n, np.asarray(d_j, np.float64), rtol=1e-5, atol=ATOL_MM)


@pytest.mark.parametrize("name", ["blue_square", "yellow_triangle", "circle", "mug", "mustard_bottle"])
def test_numpy_contact_pose_matches_contact(name):
    if name not in catalog.BUILTIN_OBJECTS:
        pytest.skip(f"no built-in {name}")
    obj = catalog.BUILTIN_OBJECTS[name]
    prisms = contact.prism_set(obj.parts)
    prisms_np = np_ports.prism_arrays(prisms)
    rng = np.random.default_rng(1)
    fn = jax.jit(lambda T_BS, T_BO: contact.contact_pose(T_BS, T_BO, prisms)[0])
    for _ in range(40):
        T_BO = np.asarray(
            geometry.pose_to_matrix(
                jnp.asarray(np.concatenate([rng.uniform(-50, 50, 3), [0, 0], rng.uniform(-180, 180, 1)]), jnp.float32)
            ),
            np.float64,
        )
        p_BS = np.concatenate([T_BO[:3, 3] + rng.uniform(-80, 80, 3), rng.uniform(-180, 180, 3)])
        T_BS = np.asarray(geometry.pose_to_matrix(jnp.asarray(p_BS, jnp.float32)), np.float64)
        j = np.asarray(fn(jnp.asarray(T_BS, jnp.float32), jnp.asarray(T_BO, jnp.float32)), np.float64)
        n = np_ports.contact_pose(T_BS, T_BO, prisms_np, 20.0)
        np.testing.assert_allclose(n[2], j[2], atol=5e-3)
        if abs(j[2] - 20.0) > 1.0:  # angles are ill-defined with the tip centre on the surface
            np.testing.assert_allclose(n[3:5], j[3:5], atol=0.05)


def test_c_trial_runs_the_mjx_move(blue_scene):
    """A few closed-loop moves in C MuJoCo with the NumPy controller: pushes towards the target, undoes
    randomisation."""
    cfg = dataclasses.replace(trial.TrialConfig(), max_moves=6)
    spec = randomize.TrialSpec("planar", (0, 0, 0, 0, 0, 0), (0, 200, 400, 0, 0, 0), Placement("face"))
    params = randomize.draw_params(blue_scene, [spec], control.Gains.paper(), Randomization(), 0)
    p = jax.tree.map(lambda x: np.asarray(x[0]), params)
    job = {
        "gains": {f: np.asarray(getattr(p.gains, f)) for f in np_ports.GAIN_FIELDS},
        "T_start": p.T_start,
        "T_target": p.T_target,
        "object_qpos": p.object_qpos,
        "tip_friction": p.tip_friction,
        "surface_friction": p.surface_friction,
        "mass_scale": p.mass_scale,
        "com_offset_mm": p.com_offset_mm,
        "hfield_data": p.hfield_data,
    }
    prisms = np_ports.prism_arrays(blue_scene.prisms)
    ct = cmujoco.CTrial(
        blue_scene.mj_model,
        dataclasses.asdict(blue_scene.static),
        dataclasses.asdict(cfg),
        np.asarray(frames.work_frame_matrix(), np.float64),
        prisms,
    )
    mass0 = float(blue_scene.mj_model.body_mass[blue_scene.static.object_body_id])
    r = ct.run(job, np.zeros((cfg.max_moves, 3)))
    assert r["status"] == cmujoco.MAX_MOVES and r["moves"] == 6
    assert 380.0 < r["distance_mm"] < 447.0, "six ~5 mm moves towards the target, 447 mm away at the start"
    assert r["physics_steps"] == cfg.initial_settle_substeps + 6 * 52
    ct.apply({**job, "mass_scale": 1.0, "com_offset_mm": np.zeros(3)})
    assert float(blue_scene.mj_model.body_mass[blue_scene.static.object_body_id]) == pytest.approx(mass0)


def _schedule(rng):
    near, far = _random_gains(rng), _random_gains(rng)
    far = far.replace(stop_radius=near.stop_radius)
    return schedule.ScheduledGains(
        near, far, jnp.asarray(rng.uniform(40, 200), jnp.float32), jnp.asarray(rng.uniform(5, 30), jnp.float32)
    )


def test_numpy_schedule_matches_scheduled_step():
    """The gain schedule's blend and step, as the trial's controller for a ``ScheduledGains``."""
    rng = np.random.default_rng(2)
    step = jax.jit(schedule.scheduled_step)
    for _ in range(20):
        sg = _schedule(rng)
        T_BS = np.asarray(geometry.pose_to_matrix(jnp.asarray(_random_pose(rng), jnp.float32)), np.float64)
        T_BT = np.asarray(geometry.pose_to_matrix(jnp.asarray(_random_pose(rng), jnp.float32)), np.float64)
        c = np.array([0, 0, rng.uniform(-1, 5), rng.uniform(-30, 30), rng.uniform(-30, 30), 0], np.float32)
        _, out_j = step(
            sg, control.init_state(), jnp.asarray(T_BS, jnp.float32), jnp.asarray(c), jnp.asarray(T_BT, jnp.float32)
        )
        g = np_ports.gains_from(jax.tree.map(np.asarray, sg))
        _, out_n = np_ports.controller_step(g, np_ports.init_state(), T_BS, c.astype(np.float64), T_BT)
        np.testing.assert_allclose(out_n["matrix"], np.asarray(out_j.matrix), atol=ATOL_MM)
        np.testing.assert_allclose(out_n["align"], float(out_j.align), atol=2e-3)
        assert np_ports.stop_radius(g) == pytest.approx(float(sg.stop_radius))


def test_numpy_quaternions_match_geometry():
    rng = np.random.default_rng(3)
    for _ in range(40):
        T = np.asarray(geometry.pose_to_matrix(jnp.asarray(_random_pose(rng), jnp.float32)), np.float64)
        want = np.asarray(geometry.matrix_to_quat(jnp.asarray(T[:3, :3], jnp.float32)), np.float64)
        np.testing.assert_allclose(np_ports.matrix_to_quat(T[:3, :3]), want, atol=1e-5)


def test_noise_draws_are_the_mjx_oracles(blue_scene):
    """The backend's per-move noise is ``perception.oracle``'s with ``fold_in(key, move)``."""
    from mjx_push import perception

    specs = [randomize.TrialSpec("planar", experiments.STARTS_W["start1"], experiments.TARGET_W, Placement())]
    params = randomize.draw_params(blue_scene, specs * 2, control.Gains.paper(), Randomization(), 5)
    got = cbackend.noise_draws(jax.tree.map(np.asarray, params), 6, jnp.float32)
    for i in range(2):
        for k in (0, 5):
            key = jax.random.fold_in(params.key[i], k)
            want = perception.oracle(jnp.zeros(6), perception.OracleNoise(params.noise.sd[i]), key)[2:5]
            np.testing.assert_allclose(got[i, k], np.asarray(want, np.float64), rtol=1e-6)  # XLA's fusion: 1 ulp


def test_records_after_the_end_are_zero_and_inactive(blue_scene):
    """One trial through the backend (in this process): records of the moves it played, zero after."""
    specs = [randomize.TrialSpec("planar", experiments.STARTS_W["start1"], (0, 40, 160, 0, 0, 0), Placement())]
    params = randomize.draw_params(blue_scene, specs, control.Gains.paper(), no_randomization(), 0)
    out = engine.run_trials(
        blue_scene, params, trial.TrialConfig(max_moves=60), RunOptions(backend="mujoco", progress=False)
    )
    m = int(out.results["moves"][0])
    assert out.stats["backend"] == "mujoco" and out.stats["workers"] == 0
    assert out.status_names == ["reached"] and 5 < m < 60
    assert out.records["active"][0, :m].all() and not out.records["active"][0, m:].any()
    assert not out.records["sensor_pos_w"][0, m:].any()
    np.testing.assert_allclose(out.records["sensor_pos_w"][0, m - 1], out.results["T_sensor_w"][0, :3, 3])
    assert out.records["distance_mm"][0, m - 1] < 20.0 <= out.records["distance_mm"][0, m - 2]


def test_union_trials_run_in_their_own_objects_scene():
    """A union scene's trials map to their objects' own C scenes."""
    u = engine.build_union_scene(["blue_square", "hexagon"])
    specs = [randomize.TrialSpec("planar", experiments.STARTS_W["start1"], experiments.TARGET_W, Placement())]
    parts = [
        engine.with_variant(
            randomize.draw_params(engine.build_scene(n), specs * k, control.Gains.paper(), no_randomization(), 0), u, n
        )
        for n, k in (("hexagon", 2), ("blue_square", 1))
    ]
    params = jax.tree.map(lambda *x: np.concatenate(x), *[jax.tree.map(np.asarray, p) for p in parts])
    scenes, idx = cbackend.c_scenes(u, params)
    assert len(scenes) == 2 and list(idx) == [1, 1, 0]
    hexagon = contact.prism_set(catalog.get_object("hexagon").parts)
    np.testing.assert_array_equal(scenes[1][2]["verts_mm"], np.asarray(hexagon.verts_mm))


def _cfg(max_moves=300):
    return trial.TrialConfig(max_moves=max_moves)


def test_auto_takes_c_mujoco_on_a_cpu_and_mjx_on_an_accelerator_for_big_jobs():
    o = RunOptions(backend="auto")
    assert backend.choose(58, _cfg(200), o, None, device="cpu", cores=2).backend == "mujoco"
    assert backend.choose(4, _cfg(), o, None, device="gpu", cores=16).backend == "mujoco"
    big = backend.choose(4096, _cfg(), o, None, device="gpu", cores=16)
    assert big.backend == "mjx" and "estimated" in big.reason and big.estimates["mjx"] < big.estimates["mujoco"]
    assert backend.choose(8, _cfg(), o.replace(layout="pool"), None, device="cpu", cores=2).backend == "mjx"
    assert backend.choose(8, _cfg(), RunOptions(), None, device="cpu", cores=2).backend == "mjx"  # the default


def test_the_mujoco_backend_refuses_gradients_and_oversized_cnn_runs_naming_mjx():
    o = RunOptions(backend="mujoco")

    def f(x):
        backend.choose(1, _cfg(), o, {"x": x}, device="cpu", cores=2)
        return x

    with pytest.raises(validation.InputError, match="gradients.*mjx"):
        jax.grad(f)(1.0)
    with pytest.raises(validation.InputError, match="perception cnn.*backend mjx"):
        backend.choose(10_000, _cfg(), o.replace(perception="cnn"), None, device="cpu", cores=2)
    cnn = backend.choose(10_000, _cfg(), RunOptions(backend="auto", perception="cnn"), None, "cpu", 2)
    assert cnn.backend == "mjx"
    with pytest.raises(validation.ValidationError, match="backend"):
        RunOptions(backend="warp")


def test_the_commands_take_a_backend_mjx_by_default(tmp_path):
    """mjx stays the default (the calibration's engine); auto and mujoco are asked for, and reach the engine."""
    from mjx_push import cli
    from mjx_push.reproduce import cli as rcli
    from mjx_push.reproduce import simulate

    def reproduce(*argv):
        return rcli.config_from_args(rcli.build_parser().parse_args(["--out", str(tmp_path), "--quick", *argv]))

    assert simulate.run_options(reproduce()).backend == "mjx"
    assert simulate.run_options(reproduce("--backend", "mujoco")).backend == "mujoco"
    assert simulate.run_options(reproduce("--backend", "auto")).backend == "auto"
    args = cli.build_parser().parse_args(["run", "x.yaml", "--out", str(tmp_path)])
    assert args.backend == "mjx"
    with pytest.raises(SystemExit):
        cli.build_parser().parse_args(["run", "x.yaml", "--out", str(tmp_path), "--backend", "warp"])
