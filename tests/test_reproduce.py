"""``mjx-push reproduce``: option validation, the report's numbers on synthetic trials, and one tiny real run.

The tiny run uses the blue square with conftest's trial configuration and 4-trial batches
(``--max-moves 80 --chunk 4 --compile-workers 0``), so in a whole-suite session it reuses the
batch function test_trial.py compiled.
"""

import json

import numpy as np
import pytest
from conftest import SMALL_BATCH, SMALL_MAX_MOVES

from mjx_push import experiments, paper, randomize, trial
from mjx_push.placement import Placement
from mjx_push.reproduce import cli as rcli
from mjx_push.reproduce import config as rconfig
from mjx_push.reproduce import explain, stats, tables, units, write
from mjx_push.reproduce import plan as rplan
from mjx_push.reproduce import run as rrun
from mjx_push.reproduce import simulate as rsim
from mjx_push.scenes import catalog

R, MM, LC, LS, DV = trial.REACHED, trial.MAX_MOVES, trial.LOST_CONTACT, trial.LEFT_SURFACE, trial.DIVERGED


# --- options --------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--trials", "0"], "trials: must be in [1, 100000], got 0"),
        (["--max-moves", "-5"], "max_moves: must be in [1, 100000]"),
        (["--seed", "-1"], "seed: must be in [0,"),
        (["--experiment", "2", "--objects", "mug"], "objects: none of the chosen objects is in Experiment 2"),
        (["--objects", "teapot"], "objects: ['teapot'] not allowed; allowed: prisms"),
        (["--map-grid", "3x"], "map_grid: expected N or NxM"),
        (["--map-grid", "0"], "map_grid: each side must be in [1, 201]"),
        (["--map-surface", "wavy"], "map_surface: 'wavy' is not one of ['planar', 'convex', 'concave']"),
        (["--surfaces", "convex", "wavy"], "exp2_surfaces[1]: 'wavy' is not one of ['planar', 'convex', 'concave']"),
        (["--offsets", "50"], "exp1_offsets: expected one or more numbers in [-35, 35]"),
        (["--chunk", "0"], "chunk: must be in [1,"),
        (["--compile-workers", "-1"], "compile_workers: must be in [0, 64]"),
        (["--pool-slots", "-1"], "pool_slots: must be in [0, 1000000], got -1"),
        (["--pool-slots", "2", "--chunk", "4"], "chunk: sets fixed batches and cannot go with pool_slots=2"),
        (["--time-limit", "0"], "time_limit_s: must be > 0"),
        (["--archive", "out.zip"], "archive: must end in .tar.gz or .tgz"),
        (["--notes", "/nonexistent/notes.md"], "notes: file not found"),
        (["--report-only"], "report_only: no saved results in"),
        (["--gains", "/nonexistent/g.json"], "gains: all: gains file not found: /nonexistent/g.json"),
        (
            ["--gains", "wavy=/nonexistent/g.json"],
            "gains: key 'wavy' is not one of ['all', 'planar', 'convex', 'concave']",
        ),
        (["--experiment", "4"], "argument --experiment: invalid choice: '4'"),
        (["--perception", "camera"], "argument --perception: invalid choice: 'camera'"),
        (["--timestep-ms", "50"], "timestep: must be between 0.5 and 20 ms, got 50 ms"),
        (["--solver-iterations", "0", "6"], "--physics.iterations: must be in [1, 1000], got 0"),
        (["--solver-iterations", "6", "2000"], "--physics.ls_iterations: must be in [1, 1000], got 2000"),
        (["--physics", "cone=square"], "--physics.cone: 'square' is not one of ['elliptic', 'pyramidal']"),
        (["--physics", "bogus=1"], "--physics: unknown key(s) ['bogus']"),
    ],
)
def test_invalid_options_name_the_field(tmp_path, capsys, argv, message):
    with pytest.raises(SystemExit) as e:
        rcli.main(["--out", str(tmp_path / "out"), *argv])
    assert e.value.code == 2
    assert message in capsys.readouterr().err


def test_out_is_required(capsys):
    with pytest.raises(SystemExit):
        rcli.main(["--quick"])
    assert "--out" in capsys.readouterr().err


def test_config_errors_without_the_cli(tmp_path):
    with pytest.raises(rconfig.ReproduceError, match=r"perception: 'camera' is not one of \['oracle', 'cnn'\]"):
        rconfig.make_config(out=tmp_path, perception="camera")
    with pytest.raises(rconfig.ReproduceError, match=r"experiments\[0\]: 'exp4' is not one of"):
        rconfig.make_config(out=tmp_path, experiments=("exp4",))
    (tmp_path / "file").write_text("x")
    with pytest.raises(rconfig.ReproduceError, match="out: .* is not a folder"):
        rconfig.make_config(out=tmp_path / "file")


def _config(tmp_path, *argv):
    return rcli.config_from_args(rcli.build_parser().parse_args(["--out", str(tmp_path), *argv]))


def test_quick_and_full_plans(tmp_path):
    quick = rplan.plan_units(_config(tmp_path, "--quick"))
    sizes = {(u.experiment, u.object): len(u) for u in quick}
    assert sizes == {
        ("exp1", "blue_square"): 21,
        ("exp2", "blue_square"): 9,
        ("exp3", "rubiks_cube"): 3,
        ("map", "blue_square"): 25,
    }
    assert list(rplan.group_by_object(quick)) == ["blue_square", "rubiks_cube"], "two compiled programs"
    full = rplan.plan_units(_config(tmp_path))
    n = {e: sum(len(u) for u in full if u.experiment == e) for e in experiments.EXPERIMENTS}
    assert n == {"exp1": 210, "exp2": 450, "exp3": 50, "map": 41 * 41}
    cfg = _config(tmp_path, "--quick", "--trials", "2", "--experiment", "3", "--objects", "mug", "blue_square")
    assert cfg.exp3_objects == ("mug",) and cfg.exp2_objects == ("blue_square",)
    assert [len(u) for u in rplan.plan_units(cfg)] == [2], "--trials overrides quick's 3 orientations"
    cfg = _config(tmp_path, "--trials", "2", "--experiment", "2", "--objects", "red_square", "--surfaces", "convex")
    (unit,) = rplan.plan_units(cfg)
    assert len(unit) == 6 and {c["surface"] for c in unit.batch.cells} == {"convex"}, "3 starts x 2 trials, convex only"


def test_seeds_per_shard_do_not_depend_on_anything_else():
    a = rplan.shard_seed(0, "exp1", "blue_square", 0)
    assert a == rplan.shard_seed(0, "exp1", "blue_square", 0)
    others = [
        (1, "exp1", "blue_square", 0),
        (0, "exp2", "blue_square", 0),
        (0, "exp1", "red_square", 0),
        (0, "exp1", "blue_square", 1),
    ]
    assert len({a, *(rplan.shard_seed(*o) for o in others)}) == 5
    plan = rplan.plan_units(rconfig.make_config(out="x", experiments=("map",), map_grid=(10, 10)))[0]
    tasks = rplan.setup_tasks(plan, seed=3)
    assert [len(t[1]) for t in tasks] == [64, 36]
    assert tasks[0][3].offset_jitter_mm == 0 and tasks[0][3].angle_jitter_deg == 0, "the map's grid is exact"


def test_exp3_orientations_do_not_depend_on_the_objects_run_with_it():
    full = {b.object: [c["yaw_deg"] for c in b.cells] for b in experiments.exp3(trials=4, seed=5)}
    for name in ("mug", "rubiks_cube"):
        (one,) = experiments.exp3(trials=4, seed=5, objects=(name,))
        assert [c["yaw_deg"] for c in one.cells] == full[name], f"{name} alone must get the full run's yaws"
    assert len({tuple(v) for v in full.values()}) == len(full), "each object its own orientations"


def test_gains_files_per_surface_reach_each_trial(tmp_path):
    from mjx_push import control

    planar = control.Gains.paper().replace(align_kp=control.Gains.paper().align_kp * 0 + 0.1)
    control.save_gains(planar, tmp_path / "planar.json")
    control.save_gains(planar.replace(align_kp=planar.align_kp * 0 + 0.3), tmp_path / "all.json")
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({**planar.to_dict(), "align_clip": -1.0}))
    with pytest.raises(
        rconfig.ReproduceError, match="gains: convex: gains file .*bad.json: gains.align_clip: must be >= 0"
    ):
        _config(tmp_path, "--gains", f"convex={bad}")
    with pytest.raises(rconfig.ReproduceError, match="gains: 'planar' given twice"):
        _config(tmp_path, "--gains", f"planar={bad}", f"planar={bad}")
    cfg = _config(
        tmp_path,
        "--experiment",
        "2",
        "3",
        "--objects",
        "blue_square",
        "mug",
        "--trials",
        "1",
        "--gains",
        str(tmp_path / "all.json"),
        f"planar={tmp_path / 'planar.json'}",
    )
    exp2, exp3 = rplan.plan_units(cfg)
    (task,) = rplan.setup_tasks(exp2, cfg.seed, cfg)
    p = rplan.draw_task(task)
    want = {"planar": 0.1, "convex": 0.3, "concave": 0.3}
    np.testing.assert_allclose(p.gains.align_kp, [want[s.surface] for s in exp2.batch.specs], rtol=1e-6)
    np.testing.assert_allclose(p.gains.kp[:, 4], 0.9, err_msg="Experiment 2 keeps the beta servo")
    (task3,) = rplan.setup_tasks(exp3, cfg.seed, cfg)
    p3 = rplan.draw_task(task3)
    np.testing.assert_allclose(p3.gains.align_kp, 0.1, rtol=1e-6, err_msg="Experiment 3 is planar")
    np.testing.assert_allclose(p3.gains.kp[:, 4], 0.0, err_msg="Experiment 3 zeroes the beta servo on any gains")
    tuned = tmp_path / "tune_out"
    tuned.mkdir()
    with pytest.raises(
        rconfig.ReproduceError, match="has no tuned_gains.json, tuned_schedule.json or their _<surface> forms"
    ):
        _config(tmp_path, "--gains", str(tuned))
    control.save_gains(planar, tuned / "tuned_gains_planar.json")
    control.save_gains(planar.replace(align_kp=planar.align_kp * 0 + 0.3), tuned / "tuned_gains_convex.json")
    from_folder = _config(tmp_path, "--gains", str(tuned))
    assert dict(from_folder.gains) == {
        "planar": tuned / "tuned_gains_planar.json",
        "convex": tuned / "tuned_gains_convex.json",
    }
    assert float(from_folder.gains_for("exp2", "concave").align_kp) == pytest.approx(0.2), "no file: Table 1's"
    with pytest.raises(rconfig.ReproduceError, match="is a folder; a folder gives every surface"):
        _config(tmp_path, "--gains", f"planar={tuned}")
    default = rplan.draw_task(rplan.setup_tasks(exp2, cfg.seed)[0])
    np.testing.assert_allclose(default.gains.align_kp, control.Gains.paper().align_kp, rtol=1e-6)
    np.testing.assert_array_equal(default.object_qpos, p.object_qpos, err_msg="gains change nothing else")


def test_report_says_whose_gains_ran():
    import types

    paper1, paper3 = (experiments.gains_for(e).to_dict() for e in ("exp1", "exp3"))
    unit = lambda e, g: types.SimpleNamespace(
        meta={
            "experiment": e,
            "object": "blue_square",  # noqa: E731
            "perception": "oracle",
            "gains": g,
        }
    )
    assert (
        "Table 1's (`Gains.paper()`) for every trial"
        in write.gains_note([unit("exp1", paper1), unit("exp3", paper3)])[0]
    )
    assert write.gains_note([types.SimpleNamespace(meta={"experiment": "exp1"})]) == [], "no metadata: no claim"
    tuned = {**paper1, "align_kp": 0.1}
    lines = write.gains_note([unit("exp1", paper1), unit("exp2", {"planar": tuned, "convex": paper1})])
    assert lines[0].startswith("> **Gains other than Table 1's**") and len(lines) == 3
    assert "blue_square, planar: align_kp=0.1 (Table 1: 0.2)" in lines[1]


def test_exp3_zeroes_the_beta_servo_gains():
    g = experiments.gains_for("exp3")
    np.testing.assert_allclose(g.kp, [0, 0, 0.9, 0.9, 0, 0])
    np.testing.assert_allclose(g.ki, [0, 0, 0.1, 0.1, 0, 0])
    np.testing.assert_allclose(experiments.gains_for("exp1").kp, [0, 0, 0.9, 0.9, 0.9, 0])


# --- numbers on synthetic trials ------------------------------------------------------------------------------


def test_success_thresholds_on_synthetic_trials():
    status = np.array([R, MM, MM, LC, LS, DV, MM, MM])
    dist = np.array([15.0, 35.0, 45.0, 10.0, 5.0, np.nan, 60.0, 40.0])
    rates = stats.success_rates(status, dist)
    # 20 mm: the reached trial; 40 mm: + 35 and exactly 40 (inclusive); 50 mm: + 45. Failed pushes never count,
    # however close the tip ended.
    assert rates == {20.0: 1 / 8, 40.0: 3 / 8, 50.0: 4 / 8}
    np.testing.assert_array_equal(stats.success_mask(status, dist, 20.0), status == R)
    assert np.isnan(stats.success_rates(np.array([], int), np.array([]))[20.0])


def _columns(status, y, dist, **extra):
    n = len(status)
    t = {
        "status": np.asarray(status),
        "y_targ_mm": np.asarray(y, float),
        "distance_end_mm": np.asarray(dist, float),
        "moves": np.arange(n) + 100,
        "toppled": np.zeros(n, bool),
        "min_distance_mm": np.asarray(dist, float),
        "mean_depth_mm": np.full(n, 2.5),
        "alpha_flip_frac": np.full(n, 0.25),
    }
    t.update(extra)
    return t


def test_summary_averages_reached_trials_only():
    s = stats.summarize(_columns([R, R, MM, LC], [1.0, 3.0, 99.0, 99.0], [10, 12, 30, 5]))
    assert s["trials"] == 4 and s["reached"] == 2
    assert s["y_targ_mean_mm"] == pytest.approx(2.0) and s["y_targ_sd_mm"] == pytest.approx(np.sqrt(2.0))
    assert s["moves_mean"] == pytest.approx(100.5)
    assert (s["n_reached"], s["n_max_moves"], s["n_lost_contact"], s["n_diverged"]) == (2, 1, 1, 0)
    assert s["success_20mm"] == 0.5 and s["success_40mm"] == 0.75
    one = stats.summarize(_columns([R, MM], [4.0, 1.0], [10, 80]))
    assert one["y_targ_mean_mm"] == 4.0 and one["y_targ_sd_mm"] is None
    none = stats.summarize(_columns([MM], [1.0], [80]))
    assert none["y_targ_mean_mm"] is None and none["moves_mean"] is None


def test_trial_diagnostics_from_records():
    n, m = 2, 6
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, :3, :3] = [[0, 0, 1], [0, 1, 0], [-1, 0, 0]]  # object z = work x (upright)
    T[1, :3, 2] = [np.cos(np.deg2rad(70)), 0, np.sin(np.deg2rad(70))]  # up axis tilted 70 deg from vertical
    T[:, 1:3, 3] = [[200, 400], [100, 400]]
    active = np.array([[1, 1, 1, 1, 0, 0], [1, 1, 1, 1, 1, 1]], bool)
    dist = np.array([[100, 50, 30, 19, 0, 0], [100, 90, 80, 70, 60, 55.0]])
    contact = np.zeros((n, m, 3))
    contact[0, :, 0] = [2, 2, 0, 2, -1, -1]  # one observation out of contact among 4 active
    contact[0, :, 1] = [5, -5, 5, 0.5, 9, -9]  # alpha: flips 5 -> -5 -> 5, then below 1 deg; inactive ignored
    contact[1, :, 1] = 3.0
    y = np.arange(n * m, dtype=float).reshape(n, m)
    d = stats.trial_diagnostics(
        {
            "status": np.array([R, MM]),
            "T_object_w": T,
            "y_targ_mm": np.array([10.0, 100.0]),
            "distance_mm": np.array([20.0, 55.0]),
        },
        {
            "active": active,
            "distance_mm": dist,
            "contact_true": contact,
            "y_targ_mm": y,
            "contact_perceived": contact + [0.1, -0.5, 0.0],
        },
    )
    np.testing.assert_allclose(d["min_distance_mm"], [19, 55])
    np.testing.assert_allclose(d["mean_depth_mm"], [1.5, 0.0])
    np.testing.assert_allclose(d["out_of_contact_frac"], [0.25, 1.0])
    np.testing.assert_allclose(d["alpha_flip_frac"], [2 / 3, 0.0])
    np.testing.assert_allclose(d["zone_entry_y_targ_mm"], [y[0, 1], y[1, 5]]), "first move inside 60 mm"
    np.testing.assert_allclose(d["zone_entry_bearing_deg"], np.rad2deg(np.arcsin([1 / 50, 11 / 55])))
    np.testing.assert_allclose(d["final_bearing_deg"], [30.0, 90.0]), "asin(y_targ / distance), clipped"
    np.testing.assert_allclose(d["final_tilt_deg"], [0, 70], atol=1e-6)
    np.testing.assert_array_equal(d["toppled"], [False, True])
    np.testing.assert_allclose(d["object_target_mm"], [0, 100])
    np.testing.assert_allclose([d[k][0] for k in stats.PERCEPTION_ERRORS], [0.1, 0.5, 0.0], atol=1e-12)


def _synthetic_unit(plan, seed, moves=24, perception="oracle"):
    """Finished trials with made-up outcomes and straight-ish paths towards the target."""
    rng = np.random.default_rng(seed)
    n = len(plan)
    status = np.array([R, MM, LC, R, LS, R, R][:n] * (n // 7 + 1))[:n]
    act = np.zeros((n, moves), bool)
    used = rng.integers(5, moves, n)
    for i in range(n):
        act[i, : used[i]] = True
    frac = np.linspace(0, 1, moves)[None, :, None]
    sensor = frac * np.array([0, 200, 400.0]) + rng.normal(0, 3, (n, moves, 3))
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, :3, :3] = [[0, 0, 1], [0, 1, 0], [-1, 0, 0]]
    T[:, 1:3, 3] = [190, 430]
    res = {
        "status": status,
        "y_targ_mm": rng.uniform(0, 10, n),
        "moves": used,
        "T_object_w": T,
        "T_sensor_w": T,
        "distance_mm": np.where(status == R, 15.0, 45.0),
    }
    contact = rng.normal(2, 1, (n, moves, 3))
    rec = {
        "active": act,
        "sensor_pos_w": sensor,
        "object_pos_w": sensor + [0, 0, 45.0],
        "contact_perceived": contact + rng.normal(0, 0.3, contact.shape),
        "object_heading_deg": rng.normal(0, 10, (n, moves)),
        "contact_true": contact,
        "distance_mm": np.linalg.norm(sensor[..., 1:] - [200, 400.0], axis=-1),
        "y_targ_mm": rng.uniform(0, 9, (n, moves)),
        "sensor_quat_w": np.tile([1.0, 0, 0, 0], (n, moves, 1)),
        "object_quat_w": np.tile([1.0, 0, 0, 0], (n, moves, 1)),
    }
    meta = {
        "experiment": plan.experiment,
        "object": plan.object,
        "perception": perception,
        "seed": 0,
        "trials_per_cell": 1,
        "max_moves": moves,
        "quick": True,
        "device": "synthetic",
        "wall_s": {"setup": 1.0, "compile": 2.0, "run": 3.0},
    }
    cfg = rconfig.make_config(out="unused", perception=perception)
    return rsim.finished_unit(plan, cfg, res, rec, meta)


def _agree(csv_rows, json_rows):
    assert len(csv_rows) == len(json_rows)
    for c, j in zip(csv_rows, json_rows, strict=True):
        assert c.keys() == j.keys()
        for k in c:
            if isinstance(j[k], float):
                assert c[k] == pytest.approx(j[k], rel=1e-12), k
            else:
                assert c[k] == j[k], (k, c[k], j[k])


def test_report_from_synthetic_units(tmp_path):
    cfg = rconfig.make_config(
        out=tmp_path,
        trials=1,
        exp2_objects=("blue_square", "circle"),
        exp3_objects=("mug", "rubiks_cube"),
        exp3_trials=2,
        map_grid=(4, 3),
    )
    raw = tmp_path / "raw"
    raw.mkdir()
    for i, plan in enumerate(rplan.plan_units(cfg)):
        u = _synthetic_unit(plan, i)
        units.save_unit(raw / f"{u.key}.npz", u)
    (tmp_path / "notes.md").write_text("The lead's reading of these numbers.")
    assert rcli.main(["--out", str(tmp_path), "--report-only", "--no-progress"]) == 0
    doc = json.loads((tmp_path / "results.json").read_text())
    for f in ("fig9_exp1_oracle.png", "fig10_exp2_oracle.png", "fig11_exp3_oracle.png", "map_oracle.png"):
        assert (tmp_path / f).stat().st_size > 20_000, f
    _agree(tables.read_csv(tmp_path / "cells.csv"), doc["cells"])
    _agree(tables.read_csv(tmp_path / "aggregates.csv"), doc["aggregates"])
    _agree(tables.read_csv(tmp_path / "trials.csv"), doc["trials"])
    assert len(doc["trials"]) == 21 + 18 + 4 + 12
    cells = {
        (c["experiment"], c["object"], c["surface"], c["start"], c["offset_mm"], c["angle_deg"]): c
        for c in doc["cells"]
    }
    assert len([k for k in cells if k[0] == "exp2"]) == 18 and len([k for k in cells if k[0] == "map"]) == 12
    exp1 = next(a for a in doc["aggregates"] if a["experiment"] == "exp1")
    assert (exp1["paper_y_targ_mean_mm"], exp1["paper_y_targ_sd_mm"]) == paper.RESULTS_MM["exp1"]
    trials1 = [t for t in doc["trials"] if t["experiment"] == "exp1"]
    assert exp1["reached"] == sum(t["status"] == "reached" for t in trials1)
    assert all((t["y_targ_mm"] is None) == (t["status"] != "reached") for t in doc["trials"])
    md = (tmp_path / "report.md").read_text()
    n_mm = sum(t["status"] == "max_moves" for t in trials1)
    assert f"Of the {n_mm} max_moves trials" in md, "the gap text is generated from the counts"
    assert "curved" in md.lower() and "**mug**" in md and "The lead's reading of these numbers." in md
    for f in doc["figures"].values():
        assert f"]({f})" in md


def test_figures_drawn_in_other_processes_are_the_same_files(tmp_path, monkeypatch):
    """A large run draws its figures in processes started during the trials: the same bytes as drawn here."""
    cfg = rconfig.make_config(
        out=tmp_path, trials=1, exp2_objects=("circle",), exp3_objects=("mug",), exp3_trials=1, map_grid=(2, 2)
    )
    units = [_synthetic_unit(plan, i) for i, plan in enumerate(rplan.plan_units(cfg))]
    here = write.write_report(tmp_path / "here", units, generated="t")
    monkeypatch.setattr(rrun, "FIGURE_PROCESSES", 2)
    monkeypatch.setattr(rrun, "FIGURE_PROCESSES_MIN_TRIALS", 1)
    monkeypatch.setattr(rrun, "FIGURE_PROCESSES_MIN_CPUS", 1)
    procs = rrun.figure_processes(1)
    assert procs is not None
    try:
        there = write.write_report(tmp_path / "there", units, generated="t", figure_executor=procs)
    finally:
        procs.shutdown(wait=True)
    assert here["figures"] == there["figures"] and len(here["figures"]) == 4
    for f in list(here["figures"].values()) + ["report.md", "results.json", "trials.csv"]:
        assert (tmp_path / "here" / f).read_bytes() == (tmp_path / "there" / f).read_bytes(), f


# --- one tiny real run ----------------------------------------------------------------------------------------


def test_tiny_run_writes_report_json_csv_and_figures(tmp_path):
    """Experiment 1 at one cell (2 trials) and a 1 x 2 map: one batch of 4 on the blue square."""
    out = tmp_path / "rep"
    argv = [
        "--out",
        str(out),
        "--experiment",
        "1",
        "map",
        "--offsets",
        "0",
        "--angles",
        "0",
        "--trials",
        "2",
        "--map-grid",
        "2x1",
        "--max-moves",
        str(SMALL_MAX_MOVES),
        "--chunk",
        str(SMALL_BATCH),
        "--compile-workers",
        "0",
        "--no-progress",
        "--archive",
        str(tmp_path / "rep.tar.gz"),
    ]
    assert rcli.main(argv) == 0
    for f in (
        "report.md",
        "results.json",
        "cells.csv",
        "aggregates.csv",
        "trials.csv",
        "fig9_exp1_oracle.png",
        "map_oracle.png",
        "raw/oracle_exp1_blue_square.npz",
        "raw/oracle_map_blue_square.npz",
    ):
        assert (out / f).is_file(), f
    doc = json.loads((out / "results.json").read_text())
    assert [t["experiment"] for t in doc["trials"]] == ["exp1", "exp1", "map", "map"]
    assert all(t["status"] in trial.STATUS_NAMES[1:] for t in doc["trials"])
    assert all(t["moves"] <= SMALL_MAX_MOVES for t in doc["trials"])
    assert [t["offset_mm"] for t in doc["trials"]] == [0.0, 0.0, -30.0, 30.0]
    _agree(tables.read_csv(out / "cells.csv"), doc["cells"])
    _agree(tables.read_csv(out / "trials.csv"), doc["trials"])
    assert {r["max_moves"] for r in doc["runs"]} == {SMALL_MAX_MOVES}
    assert "Experiment 1" in (out / "report.md").read_text()
    import tarfile

    with tarfile.open(tmp_path / "rep.tar.gz") as tar:
        assert {"report.md", "results.json", "raw/oracle_exp1_blue_square.npz"} <= set(tar.getnames())


def test_pooled_run_matches_the_plan_and_says_so(tmp_path):
    """The same kind of tiny run through a pool of 2 slots: every trial ends, the report names the schedule."""
    out = tmp_path / "rep"
    argv = [
        "--out",
        str(out),
        "--experiment",
        "1",
        "--offsets",
        "0",
        "10",
        "--angles",
        "0",
        "--trials",
        "2",
        "--max-moves",
        "5",
        "--pool-slots",
        "2",
        "--compile-workers",
        "0",
        "--no-progress",
    ]
    assert rcli.main(argv) == 0
    doc = json.loads((out / "results.json").read_text())
    assert [t["offset_mm"] for t in doc["trials"]] == [0.0, 0.0, 10.0, 10.0]
    assert all(t["status"] in trial.STATUS_NAMES[1:] and 1 <= t["moves"] <= 5 for t in doc["trials"])
    unit = units.load_unit(out / "raw" / "oracle_exp1_blue_square.npz")
    eng = unit.meta["engine"]
    assert eng["layout"] == "pool" and eng["width"] == 2 and eng["pool"]["trial_moves"] == sum(unit.trials["moves"])
    act = unit.records["active"]
    assert act.shape == (4, 5) and (act.sum(1) == unit.trials["moves"]).all()
    assert "pool of 2" in (out / "report.md").read_text()


def test_a_stale_stored_program_is_compiled_again_and_rerun(tmp_path, monkeypatch, capsys):
    """Results of a program whose check fails are thrown away: the engine compiles it again and reruns, and the
    unit is saved once, from the rerun."""
    from mjx_push.engine import store

    real = store.load_or_compile
    calls = []

    def stale(name, static, args, lower, use_store=True, backends=None):
        entry = real(name, static, args, lower, use_store=False)
        calls.append(use_store)
        if use_store:  # what the store would hand back: a loaded program whose check then fails
            entry.source, entry.lower, entry.digest, entry.check_seconds = "stored", lower, "not-this-one", 1.5
        return entry

    monkeypatch.setattr(store, "load_or_compile", stale)
    monkeypatch.setattr(store, "store_dir", lambda backends=None: tmp_path / "programs")
    out = tmp_path / "rep"
    argv = [
        "--out",
        str(out),
        "--experiment",
        "1",
        "--offsets",
        "0",
        "10",
        "--angles",
        "0",
        "--trials",
        "2",
        "--max-moves",
        "5",
        "--pool-slots",
        "0",
        "--compile-workers",
        "1",
        "--no-progress",
    ]
    assert rcli.main(argv) == 0
    log = capsys.readouterr().out
    assert calls == [True, False] and log.count("the stored program was stale: compiled again and rerun") == 1
    unit = units.load_unit(out / "raw" / "oracle_exp1_blue_square.npz")
    assert unit.meta["engine"]["rerun_stale_program"] is True and len(unit.trials["moves"]) == 4


def test_trial_columns_name_starts_and_yaws():
    plan = rplan.UnitPlan(
        experiments.Batch(
            "exp3",
            "mug",
            (
                randomize.TrialSpec(
                    "planar", experiments.STARTS_W["start2"], experiments.TARGET_W, Placement("yaw", 0.0, 33.0)
                ),
            ),
            ({"yaw_deg": 33.0},),
        )
    )
    cols = rplan.trial_columns(plan, "cnn")
    assert cols["start"].tolist() == ["start2"] and cols["yaw_deg"].tolist() == [33.0]
    assert cols["angle_deg"].tolist() == [0.0] and cols["perception"].tolist() == ["cnn"]


def test_faceted_round_shapes_are_told_apart_and_compared():
    sides = {
        o: explain.round_sides(catalog.BUILTIN_OBJECTS[o])
        for o in ("circle", "blue_square", "hexagon", "mustard_bottle", "mug", "soft_toy")
    }
    # the circle and the mug's body are smooth cylinders; the soft toy's elliptical body is a 12-gon
    assert sides == {"circle": 0, "blue_square": 0, "hexagon": 0, "mustard_bottle": 0, "mug": 0, "soft_toy": 12}
    t = {
        "object": np.array(["soft_toy", "soft_toy", "blue_square", "blue_square"]),
        "status": np.array([R, MM, R, R]),
        "alpha_flip_frac": np.array([0.5, 0.6, 0.1, 0.0]),
    }
    ((head, details),) = explain.explain_facets(t)
    assert "soft_toy (12-gon)" in head and "zig-zag in 55 % of moves, 50 % reached" in head
    assert "(blue_square): 5 %, 100 % reached" in head and "gain_sweep.py" in details[0]
    assert explain.explain_facets({k: v[2:] for k, v in t.items()}) == [], "no round shape, no line"
    t["alpha_flip_frac"] = np.array([0.06, 0.06, 0.05, 0.07])
    ((head, details),) = explain.explain_facets(t)
    assert "zig-zag no more than the others" in details[0], "no facet story where round shapes do not zig-zag"


def test_gap_line_places_the_error_by_the_targets_offset_not_its_bearing():
    """A straight push inside the zone keeps the offset while the bearing triples: that is 'held', not 'grew'."""
    t = {"status": np.full(4, trial.REACHED), "moves": np.full(4, 100)}
    row = {
        "trials": 4,
        "reached": 4,
        "y_targ_sd_mm": 1.0,
        "mean_depth_mm": None,
        "zone_entry_y_targ_mean_mm": 8.6,
        "zone_entry_bearing_mean_deg": 9.6,
        "final_bearing_mean_deg": 30.6,
    }

    def line(y_final):
        return next(
            s
            for s in explain.explain(dict(row, y_targ_mean_mm=y_final), t, 300, "x")[1]
            if s.startswith("Target off the sensor axis")
        )

    assert "the offset held inside the zone" in line(8.8)
    assert "8.60 mm of it was there before the zone" in line(10.6) and "2.00 mm grew inside it" in line(10.6)
    assert "shrank inside it" in line(5.0)


def test_curved_gap_names_the_calibrated_sheet_and_the_error_by_start(tmp_path):
    """The report states the curved surface's geometry (sheet length, slope at the target) and the
    mean y_targ of each start on it, over the reached trials."""
    from mjx_push.scenes import surfaces

    cfg = rconfig.make_config(out=tmp_path, trials=2, experiments=("exp2",), exp2_objects=("red_square",))
    t = stats.concat_trials([_synthetic_unit(p, i) for i, p in enumerate(rplan.plan_units(cfg))])
    note = explain.surface_note(t, "concave")
    spec = surfaces.surface_spec("concave")
    slope = np.degrees(np.arcsin((experiments.TARGET_W[2] - surfaces.WORK_AREA_CENTRE_YZ_MM[1]) / spec.radius_mm))
    assert f"{2 * spec.half_span_mm:.0f} mm sheet" in note and f"{slope:.1f} deg steep at the target" in note
    for st in experiments.STARTS_W:
        sel = (t["surface"] == "concave") & (t["start"] == st) & (t["status"] == trial.REACHED)
        want = f"{st} {np.mean(t['y_targ_mm'][sel]):.2f} mm" if sel.any() else f"{st} n/a mm"
        assert want in note, (want, note)
    assert "it is calibrated" in note and "it is calibrated" in explain.surface_note(t, "convex")
