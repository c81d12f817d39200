"""Gain schedule files run wherever gains files do: `mjx-push run`, `mjx-push reproduce`, the deploy and replay."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml
from conftest import SMALL_BATCH, SMALL_MAX_MOVES

from mjx_push import control, experiments, schedule
from mjx_push.reproduce import cli as rcli
from mjx_push.reproduce import config as rconfig
from mjx_push.reproduce import plan as rplan
from mjx_push.reproduce import write

#: The controller step is float32 and deterministic: the same gains through either step agree to the last bit but
#: for the blend's ``lam * 0`` (exactly 0), so the tolerance is float32 rounding of a few composed transforms.
STEP_RTOL = 1e-6
STEP_ATOL_MM = 1e-4

PAPER = control.Gains.paper()


def late_alignment(kp=0.6) -> schedule.ScheduledGains:
    """The concave schedule's shape (docs/tuning.md): a stronger alignment below ~130 mm, the zone kept."""
    near = PAPER.replace(align_kp=PAPER.align_kp * 0 + kp)
    return schedule.ScheduledGains(near, PAPER, np.float32(130.0), np.float32(15.0))


def test_load_controller_reads_both_file_kinds(tmp_path):
    control.save_gains(PAPER, tmp_path / "g.json")
    schedule.save_scheduled_gains(late_alignment(), tmp_path / "s.json", meta={"note": "x"})
    assert isinstance(schedule.load_controller(tmp_path / "g.json"), control.Gains)
    sg = schedule.load_controller(tmp_path / "s.json")
    assert schedule.is_scheduled(sg) and float(sg.near.align_kp) == pytest.approx(0.6)
    assert float(sg.blend_radius) == 130.0 and float(sg.stop_radius) == float(PAPER.stop_radius)
    assert schedule.is_scheduled(schedule.controller_from_dict(sg.to_dict()))
    assert not schedule.is_scheduled(schedule.controller_from_dict(PAPER.to_dict()))
    (tmp_path / "bad.json").write_text(json.dumps({"schedule": {"near": PAPER.to_dict()}}))
    with pytest.raises(ValueError, match=r"bad.json: gains.schedule.far: required"):
        schedule.load_controller(tmp_path / "bad.json")


def test_exp3_zeroes_the_beta_servo_in_both_sets():
    g = experiments.gains_for("exp3", late_alignment())
    for part in (g.near, g.far):
        np.testing.assert_array_equal(np.asarray(part.kp)[4], 0.0)
        np.testing.assert_array_equal(np.asarray(part.ki)[4], 0.0)
    assert float(g.near.align_kp) == pytest.approx(0.6), "only the beta servo changes"


def _config(tmp_path, *argv):
    return rcli.config_from_args(rcli.build_parser().parse_args(["--out", str(tmp_path / "r"), *argv]))


def test_reproduce_runs_a_tune_folder_schedule_per_surface(tmp_path):
    tuned = tmp_path / "tune_out"
    tuned.mkdir()
    schedule.save_scheduled_gains(late_alignment(0.47), tuned / "tuned_schedule_concave.json")
    cfg = _config(tmp_path, "--experiment", "2", "--objects", "blue_square", "--trials", "1", "--gains", str(tuned))
    assert dict(cfg.gains) == {"concave": tuned / "tuned_schedule_concave.json"} and cfg.scheduled
    (plan,) = rplan.plan_units(cfg)
    (task,) = rplan.setup_tasks(plan, cfg.seed, cfg)
    p = rplan.draw_task(task)
    assert schedule.is_scheduled(p.gains), "one program for the object: every surface runs as a schedule"
    surfaces = [s.surface for s in plan.batch.specs]
    want_near = [0.47 if s == "concave" else float(PAPER.align_kp) for s in surfaces]
    np.testing.assert_allclose(p.gains.near.align_kp, want_near, rtol=1e-6)
    np.testing.assert_allclose(p.gains.far.align_kp, float(PAPER.align_kp), rtol=1e-6)
    control.save_gains(PAPER, tuned / "tuned_gains_concave.json")
    with pytest.raises(rconfig.ReproduceError, match="has both tuned_gains_concave.json and tuned_schedule_concave"):
        _config(tmp_path, "--gains", str(tuned))
    plain = _config(tmp_path, "--gains", str(tuned / "tuned_gains_concave.json"))
    assert not plain.scheduled and not schedule.is_scheduled(plain.gains_for("exp2", "concave"))


def test_report_names_a_schedules_changes():
    import types

    unit = types.SimpleNamespace(
        meta={
            "experiment": "exp2",
            "object": "circle",
            "perception": "oracle",
            "gains": {
                "concave": late_alignment(0.47).to_dict(),
                "planar": schedule.ScheduledGains.constant(PAPER).to_dict(),
            },
        }
    )
    lines = write.gains_note([unit])
    assert len(lines) == 3, lines  # the header, the concave line, the blank line: the constant schedule is Table 1's
    assert "circle, concave: schedule (blend at 130 mm, width 15 mm); near.align_kp=0.47 (Table 1: 0.2)" in lines[1]


def test_deploy_step_blends_the_gains_at_the_distance():
    """The robot's controller step with a schedule equals ``control.step`` with the hand-blended gains."""
    from mjx_push import geometry
    from mjx_push.hardware import push_control

    sg = late_alignment(0.6)
    T_target = np.asarray(geometry.pose_to_matrix(np.array([0, 0, 400, 0, 0, 0], np.float32)), np.float64)
    for z_mm in (100.0, 130.0, 300.0):  # the sensor z_mm before the target, 15 deg off its axis
        T_sensor = np.asarray(geometry.pose_to_matrix(np.array([0, 0, 400 - z_mm, 15, 0, 0], np.float32)), np.float64)
        lam = 1.0 / (1.0 + np.exp(-(z_mm - 130.0) / 15.0))
        want = PAPER.replace(align_kp=np.float32(0.6 + lam * (float(PAPER.align_kp) - 0.6)))
        contact = np.asarray(PAPER.reference_contact)[2:5] + np.array([0.5, 2.0, -1.0])
        _, out, T_cmd = push_control.controller_step(sg, control.init_state(), T_sensor, contact, T_target)
        _, ref, T_ref = push_control.controller_step(want, control.init_state(), T_sensor, contact, T_target)
        np.testing.assert_allclose(T_cmd, T_ref, rtol=STEP_RTOL, atol=STEP_ATOL_MM)
        assert float(out.align) == pytest.approx(float(ref.align), rel=1e-5)
    _, far_out, _ = push_control.controller_step(PAPER, control.init_state(), T_sensor, contact, T_target)
    _, near_out, _ = push_control.controller_step(sg, control.init_state(), T_sensor, contact, T_target)
    assert abs(float(near_out.align) - float(far_out.align)) < 0.05, "300 mm away the schedule runs the far set"
    push_control.warm_up_controller(sg)


def test_cli_run_with_a_schedule_file(tmp_path):
    """`mjx-push run` with ``gains: schedule.json``: near = far = G runs exactly like G's gains file, not like
    the paper's gains."""
    from mjx_push import cli

    g = PAPER.replace(align_kp=PAPER.align_kp * 0 + 0.4, align_kd=PAPER.align_kd * 0 + 0.2)
    control.save_gains(g, tmp_path / "g.json")
    schedule.save_scheduled_gains(schedule.ScheduledGains.constant(g, 200.0, 10.0), tmp_path / "s.json")
    out = {}
    for name, gains in (("schedule", "s.json"), ("plain", "g.json"), ("paper", "paper")):
        # the shared small trial (conftest): the plain program is the one tests/test_trial.py compiles
        sc = {
            "name": name,
            "object": "blue_square",
            "seed": 2,
            "trials": 1,
            "max_moves": SMALL_MAX_MOVES,
            "target": [0, 0, 200, 0, 0, 0],
            "contact_offset_mm": [-20, -5, 5, 20][:SMALL_BATCH],
            "gains": gains,
        }
        (tmp_path / f"{name}.yaml").write_text(yaml.safe_dump(sc))
        assert (
            cli.main(
                [
                    "run",
                    str(tmp_path / f"{name}.yaml"),
                    "--out",
                    str(tmp_path / name),
                    "--no-progress",
                    "--chunk",
                    str(SMALL_BATCH),
                ]
            )
            == 0
        )
        out[name] = np.load(tmp_path / name / "trajectories.npz")["move_sensor_pos_w"]
    np.testing.assert_allclose(out["schedule"], out["plain"], rtol=STEP_RTOL, atol=STEP_ATOL_MM)
    assert np.abs(out["plain"] - out["paper"]).max() > 0.1, "the alignment gains must move the sensor"
