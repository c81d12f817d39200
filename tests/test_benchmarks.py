"""The benchmarks' library pieces: the NumPy/C MuJoCo baseline against the JAX code, the plots, a C-only smoke run.

The MJX benchmark scripts are not run here: each compiles MJX programs
(20-60 s apiece on a 2-core CPU); run them with ``--quick`` by hand.
"""

import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

import np_push  # noqa: E402

from mjx_push import contact, control, geometry, randomize, trial  # noqa: E402
from mjx_push.scenes import (
    catalog,  # noqa: E402
)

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


def test_status_codes_match_the_trial():
    assert np_push.STATUS_NAMES == trial.STATUS_NAMES
    assert (np_push.REACHED, np_push.DIVERGED) == (trial.REACHED, trial.DIVERGED)


def test_numpy_controller_knows_every_gains_field():
    """The NumPy port's field list is control's (a new Gains field must reach both), and none it removed."""
    assert set(np_push.GAIN_FIELDS) == set(control.VECTOR_FIELDS + control.SCALAR_FIELDS)
    assert not set(np_push.GAIN_FIELDS) & set(control.REMOVED_FIELDS)
    assert set(np_push.init_state()) == {f.name for f in dataclasses.fields(control.ControllerState)}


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
            jnp.asarray(rng.uniform(-5, 5, 6), jnp.float32), jnp.asarray(rng.uniform(-5, 5, 6), jnp.float32),
            jnp.asarray(rng.uniform(-50, 50), jnp.float32), jnp.asarray(rng.uniform(-50, 50), jnp.float32),
            jnp.asarray(started))
        new_j, out_j = step(g, st, jnp.asarray(T_BS, jnp.float32), jnp.asarray(c), jnp.asarray(T_BT, jnp.float32))
        st_np = {"integral": np.asarray(st.integral, np.float64), "e_prev": np.asarray(st.e_prev, np.float64),
                 "align_integral": float(st.align_integral), "eps_prev": float(st.eps_prev), "started": started}
        new_n, out_n = np_push.control_step(np_push.gains_from(g), st_np, T_BS, c.astype(np.float64), T_BT)
        np.testing.assert_allclose(out_n["matrix"], np.asarray(out_j.matrix), atol=ATOL_MM)
        np.testing.assert_allclose(out_n["error"], np.asarray(out_j.error), atol=ATOL_DEG)
        np.testing.assert_allclose(out_n["servo"], np.asarray(out_j.servo), atol=ATOL_DEG)
        np.testing.assert_allclose(out_n["bearing"], float(out_j.bearing), atol=5e-3)
        np.testing.assert_allclose(out_n["distance"], float(out_j.distance), rtol=1e-5, atol=ATOL_MM)
        np.testing.assert_allclose(out_n["align"], float(out_j.align), atol=2e-3)
        assert out_n["aligning"] == bool(out_j.aligning)
        np.testing.assert_allclose(new_n["integral"], np.asarray(new_j.integral), atol=ATOL_DEG)
        np.testing.assert_allclose(new_n["align_integral"], float(new_j.align_integral), atol=5e-3)
        d_n = np_push.target_offset(T_BS, T_BT)
        d_j = control.target_offset(jnp.asarray(T_BS, jnp.float32), jnp.asarray(T_BT, jnp.float32))
        np.testing.assert_allclose(d_n, np.asarray(d_j, np.float64), rtol=1e-5, atol=ATOL_MM)


@pytest.mark.parametrize("name", ["blue_square", "yellow_triangle", "circle", "mug", "mustard_bottle"])
def test_numpy_contact_pose_matches_contact(name):
    if name not in catalog.BUILTIN_OBJECTS:
        pytest.skip(f"no built-in {name}")
    obj = catalog.BUILTIN_OBJECTS[name]
    prisms = contact.prism_set(obj.parts)
    prisms_np = np_push.prism_arrays(prisms)
    rng = np.random.default_rng(1)
    fn = jax.jit(lambda T_BS, T_BO: contact.contact_pose(T_BS, T_BO, prisms)[0])
    for _ in range(40):
        T_BO = np.asarray(geometry.pose_to_matrix(jnp.asarray(
            np.concatenate([rng.uniform(-50, 50, 3), [0, 0], rng.uniform(-180, 180, 1)]), jnp.float32)), np.float64)
        p_BS = np.concatenate([T_BO[:3, 3] + rng.uniform(-80, 80, 3), rng.uniform(-180, 180, 3)])
        T_BS = np.asarray(geometry.pose_to_matrix(jnp.asarray(p_BS, jnp.float32)), np.float64)
        j = np.asarray(fn(jnp.asarray(T_BS, jnp.float32), jnp.asarray(T_BO, jnp.float32)), np.float64)
        n = np_push.contact_pose(T_BS, T_BO, prisms_np, 20.0)
        np.testing.assert_allclose(n[2], j[2], atol=5e-3)
        if abs(j[2] - 20.0) > 1.0:  # angles are ill-defined with the tip centre on the surface
            np.testing.assert_allclose(n[3:5], j[3:5], atol=0.05)


def test_c_trial_runs_the_mjx_move(blue_scene):
    """A few closed-loop moves in C MuJoCo with the NumPy controller: pushes towards the target, undoes
    randomisation."""
    from mjx_push import frames
    from mjx_push.placement import Placement
    from mjx_push.scenario import Randomization

    cfg = dataclasses.replace(trial.TrialConfig(), max_moves=6)
    spec = randomize.TrialSpec("planar", (0, 0, 0, 0, 0, 0), (0, 200, 400, 0, 0, 0), Placement("face"))
    params = randomize.draw_params(blue_scene, [spec], control.Gains.paper(), Randomization(), 0)
    p = jax.tree.map(lambda x: np.asarray(x[0]), params)
    job = {"gains": {f: np.asarray(getattr(p.gains, f)) for f in np_push.GAIN_FIELDS}, "T_start": p.T_start,
           "T_target": p.T_target, "object_qpos": p.object_qpos, "tip_friction": p.tip_friction,
           "surface_friction": p.surface_friction, "mass_scale": p.mass_scale, "com_offset_mm": p.com_offset_mm,
           "hfield_data": p.hfield_data}
    prisms = np_push.prism_arrays(blue_scene.prisms)
    ct = np_push.CTrial(blue_scene.mj_model, dataclasses.asdict(blue_scene.static), dataclasses.asdict(cfg),
                        np.asarray(frames.work_frame_matrix(), np.float64), prisms)
    mass0 = float(blue_scene.mj_model.body_mass[blue_scene.static.object_body_id])
    r = ct.run(job, np.zeros((cfg.max_moves, 3)))
    assert r["status"] == np_push.MAX_MOVES and r["moves"] == 6
    assert 380.0 < r["distance_mm"] < 447.0, "six ~5 mm moves towards the target, 447 mm away at the start"
    assert r["physics_steps"] == cfg.initial_settle_substeps + 6 * 52
    ct.apply({**job, "mass_scale": 1.0, "com_offset_mm": np.zeros(3)})
    assert float(blue_scene.mj_model.body_mass[blue_scene.static.object_body_id]) == pytest.approx(mass0)


def test_plot_results_writes_pngs(tmp_path):
    import plot_results

    step = {"benchmark": "step_throughput", "info": {"device": "cpu"}, "moves": 3, "rows": [
        {"batch": 1, "steps_per_s": 1e3, "compile_s": 1.0, "run_s": 0.1},
        {"batch": 8, "steps_per_s": 5e3, "compile_s": 1, "run_s": 0.2}]}
    closed = {"benchmark": "closed_loop", "info": {"device": "cpu"}, "ref_moves": 300, "max_moves": 3, "rows": [
        {"perception": "oracle", "batch": 1, "steps_per_s": 5e2, "trials_per_s_ref": 0.03, "compile_s": 1, "run_s": 1},
        {"perception": "oracle", "batch": 8, "steps_per_s": 2e3, "trials_per_s_ref": 0.13, "compile_s": 1, "run_s": 1},
        {"perception": "cnn", "batch": 8, "steps_per_s": 1e3, "trials_per_s_ref": 0.06, "compile_s": 1, "run_s": 1}]}
    cbase = {"benchmark": "c_mujoco_baseline", "info": {"device": "cpu"},
             "c_mujoco": {"trials_per_s": 0.5, "workers": 2}}
    cbase_cnn = {"benchmark": "c_mujoco_baseline", "perception": "cnn", "info": {"device": "cpu"},
                 "c_mujoco": {"trials_per_s": 0.002, "workers": 2}}
    pool = {"benchmark": "pool_throughput", "info": {"device": "cpu"}, "width": 8, "speedup": 2.0,
            "pool": {"trials_per_s": 0.26, "utilisation": 0.9}}
    paths = []
    for name, d in (("step", step), ("closed", closed), ("cbase_cnn", cbase_cnn), ("cbase", cbase), ("pool", pool)):
        (tmp_path / f"{name}.json").write_text(json.dumps(d))
        paths.append(str(tmp_path / f"{name}.json"))
    combined = tmp_path / "all.json"
    assert plot_results.main(paths + ["--combined", str(combined), "--png-dir", str(tmp_path / "png")]) == 0
    pngs = sorted(p.name for p in (tmp_path / "png").glob("*.png"))
    assert pngs and len(pngs) <= 4, pngs
    all_ = json.loads(combined.read_text())
    assert set(all_["benchmarks"]) == {"step_throughput", "closed_loop", "c_mujoco_baseline",
                                       "c_mujoco_baseline:cbase", "pool_throughput"}
    assert all_["derived"]["oracle_vs_c"]["speedup"] == pytest.approx(0.13 / 0.5), \
        "the oracle baseline, whatever the order"
    cnn = all_["derived"]["cnn_vs_c"]
    assert cnn["speedup"] == pytest.approx(0.06 / 0.002) and cnn["target_met"], "judged against C MuJoCo + CNN"
    assert cnn["speedup_vs_c_oracle"] == pytest.approx(0.06 / 0.5)
    assert all_["derived"]["oracle_pool_vs_c"]["speedup"] == pytest.approx(0.26 / 0.5)
    assert all_["derived"]["oracle_ceiling_fraction"]["best"] == pytest.approx(5e2 / 1e3)


@pytest.mark.parametrize("perception", ["oracle", "cnn"])
def test_c_mujoco_baseline_quick_smoke(tmp_path, perception):
    """The C MuJoCo side of the baseline script end to end (worker processes included), without MJX."""
    out = tmp_path / "c.json"
    env = dict(os.environ, MJX_PUSH_CACHE_DIR="off", JAX_PLATFORMS="cpu")
    r = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "c_mujoco_baseline.py"), "--quick", "--no-mjx",
                        "--perception", perception, "--out", str(out)],
                       cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-3000:]
    d = json.loads(out.read_text())
    assert d["c_mujoco"]["trials_per_s"] > 0 and d["c_mujoco"]["summary"]["trials"] == 2
    assert d["perception"] == perception
    assert "C MuJoCo" in r.stdout
    if perception == "cnn":  # every move's frame went through the CNN: it takes most of the core time
        assert d["c_mujoco"]["perceive_ms_per_frame"] > 0 and d["c_mujoco"]["perceive_fraction_of_core_time"] > 0.5


def test_pool_throughput_rejects_bad_sizes():
    env = dict(os.environ, MJX_PUSH_CACHE_DIR="off", JAX_PLATFORMS="cpu")
    r = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "pool_throughput.py"), "--width", "0"], cwd=ROOT,
                       env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "--width: must be >= 1, got 0" in r.stderr
    r = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "pool_throughput.py"), "--distinct", "0"], cwd=ROOT,
                       env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "--distinct: must be >= 1, got 0" in r.stderr


def test_step_throughput_in_the_union_scene(tmp_path):
    """The blue square's rollout in the union scene runs and says which scene each row is."""
    env = dict(os.environ, MJX_PUSH_CACHE_DIR="off", JAX_PLATFORMS="cpu")
    out = tmp_path / "step.json"
    r = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "step_throughput.py"), "--scene", "union",
                        "--sizes", "1", "--moves", "1", "--reps", "0", "--distinct", "1", "--out", str(out)],
                       cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    doc = json.loads(out.read_text())
    assert [(row["scene"], row["batch"]) for row in doc["rows"]] == [("union", 1)]
    assert doc["rows"][0]["steps_per_s"] > 0 and doc["union_scene"]["ngeom"] < doc["scene"]["ngeom"] + 8
    r = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "step_throughput.py"), "--scene", "all"],
                       cwd=ROOT, env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "invalid choice: 'all'" in r.stderr


def test_program_store_benchmark_rejects_bad_slots():
    env = dict(os.environ, MJX_PUSH_CACHE_DIR="off", JAX_PLATFORMS="cpu")
    r = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "program_store.py"), "--slots", "0"], cwd=ROOT,
                       env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "--slots: must be >= 1, got 0" in r.stderr


def test_setup_time_times_a_shard_and_rejects_bad_counts(tmp_path):
    env = dict(os.environ, MJX_PUSH_CACHE_DIR="off", JAX_PLATFORMS="cpu")
    script = str(ROOT / "benchmarks" / "setup_time.py")
    r = subprocess.run([sys.executable, script, "--shards", "0"], cwd=ROOT, env=env, capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 2 and "--shards: must be >= 1, got 0" in r.stderr
    out = tmp_path / "t.json"
    r = subprocess.run([sys.executable, script, "--experiment", "exp3", "--object", "mug", "--shards", "1", "--out",
                        str(out)], cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    d = json.loads(out.read_text())
    assert d["object"] == "mug" and d["shards"][0]["trials"] == 10 and d["shards"][0]["ms_per_trial"] > 0


def test_tip_creep_splits_each_move_and_elliptic_creeps_less():
    """tip_creep.py: the contact phases add up, and the pyramidal cone's soft friction creeps more than the
    elliptic's."""
    import tip_creep

    pyr = tip_creep.probe("pyramidal", moves=(20, 30))
    ell = tip_creep.probe("elliptic", moves=(20, 30))
    for r in (pyr, ell):
        assert len(r["rows"]) == 10
        for row in r["rows"]:
            parts = row["lateral_tap_mm"] + row["lateral_settle_mm"] + row["lateral_back_mm"]
            assert parts == pytest.approx(row["lateral_contact_mm"], abs=1e-9)
            assert row["creep_mm"] == pytest.approx(row["lateral_contact_mm"] - row["rolling_mm"], abs=1e-9)
    assert pyr["mean_abs"]["creep_mm"] > 2 * ell["mean_abs"]["creep_mm"]


def test_gain_sweep_variants_override_the_paper_gains():
    import gain_sweep

    name, g = gain_sweep.parse_variant("alpha_half:kp.3=0.45,ki.3=0.05,align_kd=0")
    want = control.Gains.paper().to_dict()
    want["kp"][3], want["ki"][3], want["align_kd"] = 0.45, 0.05, 0.0
    got = g.to_dict()
    assert name == "alpha_half" and got.keys() == want.keys()
    for k in want:
        np.testing.assert_allclose(got[k], want[k], rtol=1e-6, err_msg=k)
    assert gain_sweep.parse_variant("paper:")[1].to_dict() == control.Gains.paper().to_dict()
    for bad, msg in (("x:kp=1", "kp is a 6-vector"), ("x:kp.6=1", "kp is a 6-vector"), ("x:tau=1", "unknown gain"),
                     ("x:align_kp.1=1", "is a scalar"), ("x:align_kp=fast", "is not a number"), (":kp.0=1", "NAME")):
        with pytest.raises(SystemExit, match=msg):
            gain_sweep.parse_variant(bad)


def test_gain_sweep_grid_crosses_values_and_maps_the_mean(tmp_path):
    import gain_sweep

    grid = gain_sweep.parse_grid(["align_kp=0.1,0.3", "kp.3=0.5,0.9,1.2"])
    texts = gain_sweep.grid_variants(grid)
    assert len(texts) == 6 and texts[0] == "align_kp=0.1,kp.3=0.5:align_kp=0.1,kp.3=0.5"
    assert gain_sweep.grid_variants({}) == []  # no --grid: only the --variant list
    name, g = gain_sweep.parse_variant(texts[-1])
    np.testing.assert_allclose([g.align_kp, g.kp[3]], [0.3, 1.2], rtol=1e-6)
    for bad, msg in (("align_kp", "FIELD=V1"), ("=0.1", "FIELD=V1")):
        with pytest.raises(SystemExit, match=msg):
            gain_sweep.parse_grid([bad])
    with pytest.raises(SystemExit, match="given twice"):
        gain_sweep.parse_grid(["align_kp=0.1", "align_kp=0.2"])
    rows = [{"variant": "align_kp=0.1,kp.3=0.5", "surface": "planar", "reached": 3, "y_targ_mean_mm": 2.0},
            {"variant": "align_kp=0.1,kp.3=0.5", "surface": "planar", "reached": 1, "y_targ_mean_mm": 6.0},
            {"variant": "align_kp=0.3,kp.3=1.2", "surface": "planar", "reached": 0, "y_targ_mean_mm": None}]
    table = gain_sweep.grid_table(rows, grid, "planar")
    assert table.shape == (2, 3)
    assert table[0, 0] == pytest.approx(3.0)  # weighted by reached trials: (3 * 2 + 1 * 6) / 4
    assert np.isnan(table[1, 2]) and np.isnan(table[0, 1])
    (png,) = gain_sweep.plot_grid(rows, grid, tmp_path)
    assert png.name == "gain_grid_planar.png" and png.stat().st_size > 1000


def test_gain_sweep_half_spans_bend_only_the_curved_surfaces():
    import gain_sweep

    from mjx_push import experiments
    from mjx_push.placement import Placement
    from mjx_push.scenes import surfaces

    specs = [randomize.TrialSpec(k, experiments.STARTS_W["start1"], experiments.TARGET_W, Placement("corner"))
             for k in ("planar", "convex", "concave")]
    assert gain_sweep.with_half_span(specs, None) == specs
    got = gain_sweep.with_half_span(specs, 370.0)
    assert got[0] == specs[0]
    want = [surfaces.SurfaceSpec(kind=k, half_span_mm=370.0) for k in ("convex", "concave")]
    assert [g.surface for g in got[1:]] == want
    assert [g.start_w for g in got] == [s.start_w for s in specs]
    with pytest.raises(SystemExit, match="--half-spans: .*half_span_mm"):
        gain_sweep.main(["--out", "/nonexistent/x", "--variant", "paper:", "--half-spans", "40"])


def test_gain_sweep_best_writes_the_lowest_mean_variant_that_reached_every_trial(tmp_path):
    import gain_sweep

    def g(kp):
        return control.Gains.paper().replace(align_kp=jnp.float32(kp)).to_dict()

    rows = [
        # pooled: a 3.0 mm (8/8), b 2.0 mm but one trial short, c 2.5 mm (8/8); planar rows must not count
        {"variant": "a", "gains": g(0.1), "object": "x", "surface": "convex", "trials": 4, "reached": 4,
         "y_targ_mean_mm": 2.0, "y_targ_sd_mm": 1.0},
        {"variant": "a", "gains": g(0.1), "object": "y", "surface": "convex", "trials": 4, "reached": 4,
         "y_targ_mean_mm": 4.0, "y_targ_sd_mm": 1.0},
        {"variant": "b", "gains": g(0.2), "object": "x", "surface": "convex", "trials": 8, "reached": 7,
         "y_targ_mean_mm": 2.0, "y_targ_sd_mm": 1.0},
        {"variant": "c", "gains": g(0.3), "object": "x", "surface": "convex", "trials": 8, "reached": 8,
         "y_targ_mean_mm": 2.5, "y_targ_sd_mm": 1.0},
        {"variant": "a", "gains": g(0.1), "object": "x", "surface": "planar", "trials": 8, "reached": 8,
         "y_targ_mean_mm": 0.5, "y_targ_sd_mm": 0.1},
    ]
    path = tmp_path / "best.json"
    assert gain_sweep.write_best(rows, "convex", path) == "c"
    assert float(control.load_gains(path).align_kp) == pytest.approx(0.3)
    assert gain_sweep.write_best(rows, "planar", tmp_path / "p.json") == "a"
    with pytest.raises(SystemExit, match="no rows on the concave"):
        gain_sweep.write_best(rows, "concave", tmp_path / "x.json")
    with pytest.raises(SystemExit, match="--best: only with --merge"):
        gain_sweep.main(["--out", str(tmp_path), "--variant", "paper:", "--best", "convex"])
    sweep = tmp_path / "sweep.json"
    sweep.write_text(json.dumps({"rows": rows}))
    assert gain_sweep.main(["--merge", str(sweep), "--out", str(tmp_path / "m"), "--best", "convex"]) == 0
    assert float(control.load_gains(tmp_path / "m" / "best_convex.json").align_kp) == pytest.approx(0.3)


def test_sheet_calibration_pools_like_the_raw_trials_and_finds_the_crossing(tmp_path):
    import sheet_calibration as sc

    from mjx_push import paper

    rng = np.random.default_rng(1)
    # the paper variant's convex mean falls linearly from 9 mm (half-span 300) to 3 mm (400); concave from 7 to 3
    slope = {"convex": (9.0, 3.0), "concave": (7.0, 3.0)}
    rows, raw = [], {}
    for surface, (m0, m1) in slope.items():
        for L in (300.0, 350.0, 400.0):
            mean = m0 + (m1 - m0) * (L - 300.0) / 100.0
            for obj in ("blue_square", "circle"):
                y = rng.normal(mean, 0.05, 40 if obj == "circle" else 20)
                raw.setdefault((surface, L), []).extend(y)
                rows.append({"variant": f"paper@{L:g}", "surface": surface, "half_span_mm": L, "object": obj,
                             "reached": len(y), "trials": len(y) + 1, "y_targ_mean_mm": float(y.mean()),
                             "y_targ_sd_mm": float(y.std(ddof=1))})
    rows.append({"variant": "paper", "surface": "planar", "half_span_mm": None, "object": "circle", "reached": 3,
                 "trials": 3, "y_targ_mean_mm": 1.0, "y_targ_sd_mm": 0.5})
    tab = sc.table(rows)
    assert set(tab) == {"paper"} and set(tab["paper"]) == {"convex", "concave"}
    for (surface, L), y in raw.items():
        p = tab["paper"][surface][L]
        assert p["reached"] == len(y) and p["trials"] == len(y) + 2
        assert p["mean_mm"] == pytest.approx(np.mean(y), rel=1e-12)
        assert p["sd_mm"] == pytest.approx(np.std(y, ddof=1), rel=1e-9)
    assert sc.crossing([300.0, 350.0, 400.0], [9.0, 6.0, 3.0], 5.54) == pytest.approx(300 + (9 - 5.54) / 0.06)
    assert sc.crossing([300.0, 400.0], [9.0, 8.0], 5.54) is None
    path = tmp_path / "sweep.json"
    path.write_text(json.dumps({"rows": rows}))
    assert sc.main([str(path), "--out", str(tmp_path / "cal")]) == 0
    out = json.loads((tmp_path / "cal" / "calibration.json").read_text())
    want = {s: 300 + (m0 - paper.RESULTS_MM[f"exp2_{s}"][0]) / ((m0 - m1) / 100.0) for s, (m0, m1) in slope.items()}
    for s in slope:
        assert out["crossing_half_span_mm"][s] == pytest.approx(want[s], abs=1.5)  # noise of 0.05 mm a trial
    assert min(want.values()) - 1 <= out["joint"]["half_span_mm"] <= max(want.values()) + 1
    assert (tmp_path / "cal" / "sheet_calibration.png").stat().st_size > 1000
    with pytest.raises(SystemExit, match="--reference"):
        sc.main([str(path), "--out", str(tmp_path / "cal2"), "--reference", "tuned"])


def test_gain_sweep_variant_table_pools_objects_like_the_raw_trials(tmp_path):
    import gain_sweep

    rng = np.random.default_rng(0)
    raw = {("a", "blue_square"): rng.gamma(2.0, 2.0, 7), ("a", "circle"): rng.gamma(2.0, 1.0, 3),
           ("b", "blue_square"): rng.gamma(2.0, 1.0, 5), ("b", "circle"): np.array([])}
    rows = [{"variant": v, "object": o, "surface": "convex", "trials": 8, "reached": len(y),
             "y_targ_mean_mm": float(y.mean()) if len(y) else None,
             "y_targ_sd_mm": float(y.std(ddof=1)) if len(y) else None}
            for (v, o), y in raw.items()]
    table = gain_sweep.variant_table(rows)["convex"]
    pooled = np.concatenate([raw["a", "blue_square"], raw["a", "circle"]])
    assert table["a"]["reached"] == 10 and table["a"]["trials"] == 16
    assert table["a"]["y_targ_mean_mm"] == pytest.approx(pooled.mean(), rel=1e-12)
    assert table["a"]["y_targ_sd_mm"] == pytest.approx(pooled.std(ddof=1), rel=1e-9)
    assert table["b"]["reached"] == 5 and table["b"]["y_targ_mean_mm"] == pytest.approx(raw["b", "blue_square"].mean())
    png = gain_sweep.plot_variants(rows, tmp_path)
    assert png.name == "gain_variants.png" and png.stat().st_size > 1000


def test_gain_sweep_schedule_variants():
    import gain_sweep

    from mjx_push import schedule

    name, sg = gain_sweep.parse_variant("nz:approach_radius=0,near.align_kp=0.05,near.kp.3=0.5,blend_radius=40")
    assert name == "nz" and isinstance(sg, schedule.ScheduledGains)
    far, near = sg.far.to_dict(), sg.near.to_dict()
    assert far["approach_radius"] == near["approach_radius"] == 0.0  # plain keys set both sets
    np.testing.assert_allclose([near["align_kp"], far["align_kp"]], [0.05, 0.2], rtol=1e-6)
    np.testing.assert_allclose([near["kp"][3], far["kp"][3]], [0.5, 0.9], rtol=1e-6)
    np.testing.assert_allclose([float(sg.blend_radius), float(sg.blend_width)], [40.0, 10.0])
    for bad, msg in (("x:near.tau=1", "unknown gain"), ("x:blend_width=0", "blend_width_mm"),
                     ("x:blend_radius=far", "is not a number"), ("x:near.kp=1", "kp is a 6-vector")):
        with pytest.raises(SystemExit, match=msg):
            gain_sweep.parse_variant(bad)


def test_gain_sweep_scale_keys_multiply_trial_inputs(tmp_path):
    import gain_sweep

    name, g, sc = gain_sweep.parse_full("soft:scale.tip_friction=0.4,align_kp=0.1,scale.mass_scale=2")
    assert name == "soft" and sc == {"tip_friction": 0.4, "mass_scale": 2.0}
    np.testing.assert_allclose(g.align_kp, 0.1, rtol=1e-6)
    assert gain_sweep.parse_full("paper:")[2] == {}
    # a grid over a scale key names its variants by value and parses back
    (text,) = gain_sweep.grid_variants(gain_sweep.parse_grid(["scale.tip_friction=0.5"]))
    assert gain_sweep.parse_full(text)[2] == {"tip_friction": 0.5}

    class P:  # stands in for TrialParams: a frozen dataclass with .replace
        def __init__(self, **kw):
            self.__dict__.update(kw)

        def replace(self, **kw):
            return P(**{**self.__dict__, **kw})

    p = gain_sweep.scaled(P(tip_friction=np.array([1.0, 0.8]), mass_scale=np.array([1.0, 1.1])), sc)
    np.testing.assert_allclose(p.tip_friction, [0.4, 0.32])
    np.testing.assert_allclose(p.mass_scale, [2.0, 2.2])
    rows = [{"variant": "scale.tip_friction=0.5", "object": o, "surface": "planar", "reached": n, "y_targ_mean_mm": y}
            for o, n, y in (("a", 3, 2.0), ("b", 1, 6.0))]
    rows.append({"variant": "scale.tip_friction=1", "object": "a", "surface": "planar", "reached": 0,
                 "y_targ_mean_mm": None})
    line = gain_sweep.grid_table_1d(rows, "scale.tip_friction", ["0.5", "1"])
    assert line[0] == pytest.approx(3.0) and np.isnan(line[1])  # weighted by reached trials
    (png,) = gain_sweep.plot_line(rows, {"scale.tip_friction": ["0.5", "1"]}, tmp_path)
    assert png.name == "gain_line_planar.png" and png.stat().st_size > 1000
    for bad, msg in (("x:scale.gravity=2", "not a scalable trial input"),
                     ("x:scale.tip_friction=rough", "not a number"), ("x:scale.tip_friction=0", "must be > 0")):
        with pytest.raises(SystemExit, match=msg):
            gain_sweep.parse_full(bad)


def test_cnn_perceiver_matches_the_mjx_trials_perception(blue_scene):
    """The C baseline's CNN (one image, JAX CPU) sees what ``perception.cnn_factory`` sees for the same pose and key."""
    import np_cnn

    from mjx_push import geometry, perception
    from mjx_push.tactile import pipeline

    prisms = np_push.prism_arrays(blue_scene.prisms)
    cp = np_cnn.CNNPerceiver(prisms)
    graphdef, state, meta = pipeline.load_default()
    perceive = perception.cnn_factory(pipeline.make_estimator(graphdef, meta))(state, None, blue_scene.prisms)
    T_BO = np.asarray(geometry.pose_to_matrix(jnp.array([0.0, 0.0, 0.0, 0.0, 0.0, 30.0])), np.float64)
    # the tip 2.5 mm into the object's -y face (the blue square's half width 40 mm), pointing at it
    T_BS = np.asarray(geometry.pose_to_matrix(jnp.array([0.0, -57.5, 20.0, -90.0, 0.0, 0.0])), np.float64)
    T_BS = T_BO @ T_BS
    key = np.asarray(jax.random.PRNGKey(3), np.uint32)
    got = cp(T_BS, T_BO, key, 7)
    want = np.asarray(jax.jit(perceive)(jnp.zeros(6), jnp.asarray(T_BS, jnp.float32), jnp.asarray(T_BO, jnp.float32),
                                        jax.random.fold_in(key, 7)), np.float64)
    np.testing.assert_allclose(got, want, atol=1e-3)
    assert 1.0 < got[2] < 4.5, f"a contact of ~2.5 mm reads as one: {got}"
    assert cp.frames == 1 and cp.seconds > 0


def test_a_failed_cnn_warm_up_breaks_the_barrier(blue_scene, tmp_path, monkeypatch):
    """A worker whose CNN cannot be built raises and breaks the barrier, so the others raise instead of waiting."""
    import threading

    import np_cnn

    from mjx_push import frames

    monkeypatch.setattr(np_cnn, "configure_cpu", lambda: None)  # keep this process's XLA_FLAGS

    barrier = threading.Barrier(2)
    np_push.worker_init(blue_scene.mj_model, dataclasses.asdict(blue_scene.static),
                        dataclasses.asdict(trial.TrialConfig()), np.asarray(frames.work_frame_matrix()),
                        np_push.prism_arrays(blue_scene.prisms), cnn=True, cnn_checkpoint=str(tmp_path / "none"),
                        barrier=barrier)
    job = ({"key": np.zeros(2, np.uint32)}, None)
    with pytest.raises(FileNotFoundError, match="config.json"):
        np_push.worker_warm(job)
    assert barrier.broken


def test_c_mujoco_baseline_refuses_a_missing_checkpoint(tmp_path):
    r = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "c_mujoco_baseline.py"), "--quick", "--no-mjx",
                        "--perception", "cnn", "--cnn-checkpoint", str(tmp_path / "nope")],
                       cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "--cnn-checkpoint" in r.stderr and "config.json" in r.stderr


def test_surface_span_refuses_a_span_below_the_rise(capsys):
    """A span not above the 45 mm rise is refused by name."""
    import surface_span

    with pytest.raises(SystemExit):
        surface_span.main(["--out", "unused", "--spans", "40"])
    assert "--spans" in capsys.readouterr().err


def test_setup_time_plan_saves_and_compares_the_drawn_trials(tmp_path):
    env = dict(os.environ, MJX_PUSH_CACHE_DIR="off", JAX_PLATFORMS="cpu")
    script = str(ROOT / "benchmarks" / "setup_time.py")
    ref, out = tmp_path / "ref.npz", tmp_path / "t.json"
    r = subprocess.run([sys.executable, script, "--plan", "--experiments", "exp3", "--workers", "1", "--save",
                        str(ref)], cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    r = subprocess.run([sys.executable, script, "--plan", "--experiments", "exp3", "--workers", "1", "--compare",
                        str(ref), "--out", str(out)], cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    d = json.loads(out.read_text())
    assert d["runs"][0]["trials"] == 50 and d["runs"][0]["set_up_s"] > 0
    assert set(d["max_abs_diff"].values()) == {0.0} and ".object_qpos" in d["max_abs_diff"]
