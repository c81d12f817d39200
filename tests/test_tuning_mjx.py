"""Tuning on the real MJX closed loop: a tiny batch (2 trials x 8 moves), one compiled forward-mode function.

Every test here uses the same trial configuration and ``fast_compile`` with
``primal_via_jvp``, so the session compiles the trial once (the cache in
``tuning.programs.compiled_fns``), shared with the CLI run.
"""

import copy
import json

import numpy as np
import pytest
import yaml

from mjx_push import cli, control, scenario
from mjx_push.tuning import estimators, spec, tuner
from mjx_push.tuning.mjx_problem import MJXProblem

TARGET = [0, 30, 400, 0, 0, 0]  # nearly straight ahead: the alignment PID does not saturate in 8 moves
TINY = {
    "name": "tiny",
    "seed": 1,
    "max_moves": 8,
    "train": {"surfaces": ["planar"], "starts": ["start1"], "contact_offset_mm": [-10, 10], "target": TARGET},
    "heldout": {"surfaces": ["planar"], "starts": ["start1"], "contact_offset_mm": [0, 5], "target": TARGET},
    "free": {"align_kp": True, "align_kd": True},
    "estimator": {"name": "auto", "sigma": 0.1, "pairs": 1, "prefer": ["pathwise", "smoothed"]},
    "check": {"settings": 2, "trials": 1, "pairs": 2},
    "optimizer": {"learning_rate": 0.1, "schedule": "constant"},
    "batch_size": 2,
    "steps": 2,
    "chunk": 4,
    "fast_compile": True,
    "primal_via_jvp": True,
    "physics": {"cone": "pyramidal"},  # the physics these tests were first written for
}


class Kill(Exception):
    pass


def test_pathwise_matches_central_fd_through_mjx_when_the_servo_is_off(tmp_path):
    """With the tactile servo off the sensor path is kinematic in the alignment gains: a smooth objective.

    The loss still runs through the whole MJX trial (contacts, pushes, the loss's soft
    minimum over moves), so this checks the plumbing gains -> trial -> loss -> tangents.
    """
    d = control.Gains.paper().to_dict()
    d.update(kp=[0] * 6, ki=[0] * 6)
    control.save_gains(control.Gains.from_dict(d), tmp_path / "servo_off.json")
    pr = MJXProblem(
        spec.parse_spec({**copy.deepcopy(TINY), "base_gains": str(tmp_path / "servo_off.json")}), log=lambda m: None
    )
    rows = pr.check_rows(2)
    assert rows.n == 2
    theta = np.zeros(pr.param.d)
    pw = estimators.estimate(pr, "pathwise", theta, rows)
    fd = estimators.estimate(pr, "fd", theta, rows, sigma=0.01, primal_via_jvp=True)
    assert pw.n_bad == 0 and np.all(np.abs(pw.grad) > 0), pw.grad
    assert estimators.cosine(pw.grad, fd.grad) > 0.999, (pw.grad, fd.grad)
    assert estimators.rel_error(pw.grad, fd.grad) < 0.05, (pw.grad, fd.grad)


def test_both_cones_have_derivatives():
    """Derivatives trace through mjx_adapter, finite on the default elliptic cone too (test_tuning_gradients.py)."""
    d = copy.deepcopy(TINY)
    d.pop("physics")
    pr = MJXProblem(spec.parse_spec(d), log=lambda m: None)
    assert pr.spec.physics.cone == "elliptic" and pr.has_jvp and pr.has_vjp
    assert MJXProblem(spec.parse_spec(copy.deepcopy(TINY)), log=lambda m: None).has_jvp


def test_tuning_job_killed_mid_step_resumes_through_the_cli(tmp_path):
    """Check, steps, a kill mid-step, ``mjx-push tune --resume``, the report and loadable gains files."""
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(TINY))
    out = tmp_path / "out"

    def fault(phase, step):
        if phase == "evaluated" and step == 1:
            raise Kill

    with pytest.raises(Kill):
        tuner.tune(spec.load_spec(path), out, progress=False, echo=False, fault=fault)
    assert cli.main(["tune", str(path), "--out", str(out), "--resume", "--no-progress", "--quiet"]) == 0
    log = (out / "log.txt").read_text()
    assert "resumed from the checkpoint of step 1" in log and "check: loaded from check.json" in log

    chk = json.loads((out / "check.json").read_text())
    assert chk["chosen"] in ("pathwise", "smoothed") and len(chk["settings"]) == 2
    for e in chk["settings"]:
        for name in ("pathwise", "smoothed"):
            assert np.isfinite(e[name]["cosine"]) and np.isfinite(e[name]["rel_error"]) and e[name]["n_bad"] == 0
    final = json.loads((out / "final.json").read_text())
    hist = json.loads((out / "history.json").read_text())
    assert final["steps_done"] == 2 and len(hist["train_value"]) == 2 and np.all(np.isfinite(hist["heldout_value"]))
    assert len(final["heldout"]["paper"]["loss"]) == 2 and final["table"][-1]["surface"] == "all"
    report = (out / "report.md").read_text()
    assert "## Estimator check" in report and "paper gains vs tuned" in report
    assert (out / "curves.png").stat().st_size > 5000

    g = control.load_gains(out / "tuned_gains.json")
    assert float(g.align_kp) == pytest.approx(final["values"]["all"]["align_kp"], rel=1e-5)
    sc = scenario.parse_scenario({"object": "blue_square", "gains": "out/tuned_gains.json"}, base_dir=tmp_path)
    assert control.load_gains(sc.gains).align_kd == g.align_kd


def test_scheduled_gains_run_through_the_trial():
    """A schedule with near = far = paper scores like the paper's gains; its blend radius has a finite tangent."""
    sp = spec.parse_spec({**copy.deepcopy(TINY), "schedule": {"blend_radius_mm": 300, "blend_width_mm": 20}})
    pr = MJXProblem(sp, log=lambda m: None)
    assert pr.param.names()[-2:] == ["blend_radius_mm", "blend_width_mm"]
    rows = pr.rows(np.r_[pr.train_ids, pr.heldout_ids])
    plain = MJXProblem(spec.parse_spec(copy.deepcopy(TINY)), log=lambda m: None)
    np.testing.assert_allclose(
        pr.evaluate_gains(control.Gains.paper(), rows).loss,
        plain.evaluate_gains(control.Gains.paper(), rows).loss,
        rtol=1e-5,
    )
    tan = np.zeros((rows.n, pr.param.d))
    tan[:, pr.param.names().index("blend_radius_mm")] = 1.0
    ev, dcomps = pr.evaluate_jvp(np.zeros((rows.n, pr.param.d)), tan, rows)
    assert np.all(np.isfinite(ev.loss)) and np.all(np.isfinite(dcomps))


def test_pooled_plain_objective_matches_the_batch():
    """``pool_slots``: the held-out objective through a refilling pool gives the batch's outcomes and loss."""
    base = MJXProblem(spec.parse_spec(copy.deepcopy(TINY)), log=lambda m: None)
    d = copy.deepcopy(TINY)
    d.update(primal_via_jvp=False, pool_slots=2)
    pooled = MJXProblem(spec.parse_spec(d), log=lambda m: None)
    rows = pooled.rows(pooled.heldout_ids)
    gains = control.Gains.paper()
    a, b = base.evaluate_gains(gains, rows), pooled.evaluate_gains(gains, rows)
    np.testing.assert_array_equal(b.metrics["status"], a.metrics["status"])
    np.testing.assert_array_equal(b.metrics["moves"], a.metrics["moves"])
    # 8 moves of contact physics: the two programs round differently in the last bits (see tests/test_pool.py)
    np.testing.assert_allclose(b.loss, a.loss, rtol=0.05, atol=0.05)


@pytest.mark.parametrize(
    "extra, message",
    [
        ({"pool_slots": 2}, "pool_slots: plain objectives go either through the pool or through the jvp function"),
        ({"pool_slots": 5, "primal_via_jvp": False}, "pool_slots: at most chunk (4) slots"),
        ({"pool_slots": -1, "primal_via_jvp": False}, "pool_slots: must be in [0, 1000000], got -1"),
    ],
)
def test_pool_slots_spec_errors(extra, message):
    with pytest.raises(spec.SpecError, match=message.replace("(", r"\(").replace(")", r"\)").replace("[", r"\[")):
        spec.parse_spec({**copy.deepcopy(TINY), **extra})


def test_generated_objects_run_in_one_union_program_like_their_own_scenes():
    """A sampled spec with generated prisms runs every object in one union scene (one program), where the
    built-in's trials score as in its own scene (the program the tests above compiled)."""
    group = {
        "sample": 2,
        "objects": ["blue_square"],
        "generated": {"count": 1},
        "surfaces": ["planar"],
        "start_region": {"margin_mm": 150, "bearing_deg": [-10, 10]},
        "target_region": {"margin_mm": 150, "distance_mm": [150, 200]},
        "contact_offset_range_mm": [-5, 5],
        "contact_angle_range_deg": [-5, 5],
    }
    d = {**copy.deepcopy(TINY), "train": group, "heldout": {**group, "objects": None}}
    union = MJXProblem(spec.parse_spec(d), log=lambda m: None)
    own = MJXProblem(spec.parse_spec({**d, "one_program": False}), log=lambda m: None)
    assert union.union and len(union.scenes) == 1 and not own.union and len(own.scenes) == 3
    assert [c.object.name for c in union.cells] == [c.object.name for c in own.cells]
    assert {c.object.name for c in union.cells} == {"blue_square", "train0_gen0", "heldout0_gen0"}
    everything = union.rows(np.arange(len(union.cells)))
    ev = union.evaluate_gains(control.Gains.paper(), everything)
    assert np.all(np.isfinite(ev.loss)) and np.all(ev.metrics["moves"] >= 1)
    rows = union.rows([i for i, c in enumerate(union.cells) if c.object.name == "blue_square"])
    a, b = ev.take(rows.trial), own.evaluate_gains(control.Gains.paper(), rows)
    np.testing.assert_array_equal(a.metrics["status"], b.metrics["status"])
    np.testing.assert_array_equal(a.metrics["moves"], b.metrics["moves"])
    # the union's parked slots and padded hulls change MJX's order of sums (tests/test_union.py): not bit for bit
    np.testing.assert_allclose(a.loss, b.loss, rtol=0.05, atol=0.05)
    info = union.cell_info(everything.trial)
    assert {i["object_group"] for i in info} == {"blue_square", "generated"}
