"""The tuning loop on the analytic problem: it descends, checkpoints every step, and resumes after a kill."""

import json
import re

import numpy as np
import pytest

from mjx_push.tuning import problem, spec, tuner
from mjx_push.tuning.toy import ToyProblem

D = {
    "name": "toy",
    "seed": 3,
    "train": {"starts": ["start1"]},
    "heldout": {"starts": ["start2"]},
    "free": {"align_kp": True},
    "estimator": {"name": "auto", "sigma": 0.1, "pairs": 4, "prefer": ["pathwise", "smoothed"]},
    "check": {"settings": 2, "trials": 8, "pairs": 8},
    "optimizer": {"learning_rate": 0.1, "schedule": "cosine"},
    "batch_size": 8,
    "steps": 6,
}


class Kill(Exception):
    pass


def _spec(**kw):
    return spec.parse_spec({**D, **kw}, source="test")


def _run(out, sp, **kw):
    return tuner.tune(sp, out, problem=ToyProblem(d=3, wobble=0.1), progress=False, echo=False, **kw)


@pytest.mark.parametrize("estimator, mode", [("smoothed", "forward"), ("pathwise", "forward"), ("pathwise", "reverse")])
def test_tuner_descends_and_writes_outputs(tmp_path, estimator, mode):
    final = _run(tmp_path, _spec(estimator={"name": estimator, "sigma": 0.1, "pairs": 4, "mode": mode}))
    hist = json.loads((tmp_path / "history.json").read_text())
    assert final["steps_done"] == 6 and final["estimator"] == estimator
    assert hist["heldout_value"][-1] < hist["heldout_value"][0]
    allrow = final["table"][-1]
    assert allrow["loss_diff_mean"] < 0 and allrow["loss_diff_ci95_t"][1] < 0
    for f in ("report.md", "curves.png", "check.json", "final.json", "tuned_gains.json", "log.txt"):
        assert (tmp_path / f).stat().st_size > 0, f
    assert "## Estimator check" in (tmp_path / "report.md").read_text()


@pytest.mark.parametrize("phase, at", [("evaluated", 2), ("saved", 3)])
def test_killed_job_resumes_from_its_last_checkpoint(tmp_path, phase, at):
    sp = _spec(estimator={"name": "smoothed", "sigma": 0.1, "pairs": 4})
    ref = _run(tmp_path / "ref", sp)

    def fault(ph, step):
        if ph == phase and step == at:
            raise Kill

    with pytest.raises(Kill):
        _run(tmp_path / "job", sp, fault=fault)
    with pytest.raises(FileExistsError, match="--resume"):
        _run(tmp_path / "job", sp)
    done = at + (1 if phase == "saved" else 0)  # steps whose checkpoint was committed
    resumed = _run(tmp_path / "job", sp, resume=True)
    log = (tmp_path / "job" / "log.txt").read_text()
    assert f"resumed from the checkpoint of step {done}" in log
    assert "check: loaded from check.json" in log
    np.testing.assert_array_equal(resumed["theta"], ref["theta"])
    h1 = json.loads((tmp_path / "job" / "history.json").read_text())
    h0 = json.loads((tmp_path / "ref" / "history.json").read_text())
    assert h1["train_value"] == h0["train_value"] and h1["heldout_value"] == h0["heldout_value"]
    kept = sorted(p.name for p in (tmp_path / "job" / "checkpoints").iterdir() if p.name.isdigit())
    assert kept == ["5", "6"]


def test_resume_refuses_a_different_spec(tmp_path):
    _run(tmp_path, _spec(steps=2))
    with pytest.raises(tuner.TuneError, match=r"spec differs .* \['batch_size'\]"):
        _run(tmp_path, _spec(steps=2, batch_size=4), resume=True)


def test_time_budget_stops_training_early(tmp_path):
    pr = ToyProblem(d=3, eval_delay_s=0.3)
    sp = _spec(steps=50, time_budget_s=4.0, check={"enabled": False})
    final = tuner.tune(sp, tmp_path, problem=pr, progress=False, echo=False)
    assert final["stopped_by_time_budget"] and 1 <= final["steps_done"] < 50
    assert final["wall_s"] < 8.0


def test_heldout_table_rows_over_the_same_trials_agree_and_intervals_match_numpy():
    from mjx_push import trial
    from mjx_push.tuning import stats

    rng = np.random.default_rng(1)
    n = 12
    cells = [{"surface": "convex", "object": ("blue_square", "circle")[i % 2]} for i in range(n)]

    def ev(loss, reached):
        st = np.where(reached, trial.REACHED, trial.MAX_MOVES)
        return problem.Eval(
            np.zeros((n, 5)), loss, {"status": st, "y_targ_mm": rng.gamma(2.0, 2.0, n), "moves": np.full(n, 90)}
        )

    paper = ev(rng.normal(10.0, 2.0, n), np.ones(n, bool))
    tuned = ev(paper.loss - 1.0 + rng.normal(0.0, 0.5, n), np.arange(n) != 3)
    rows = stats.heldout_table(cells, paper, tuned, seed=5)
    assert [(r["surface"], r["object"]) for r in rows] == [
        ("convex", "blue_square"),
        ("convex", "circle"),
        ("convex", "all"),
        ("all", "all"),
    ]
    surface_all, overall = rows[2], rows[3]
    assert surface_all["loss_diff_ci95_bootstrap"] == overall["loss_diff_ci95_bootstrap"]
    assert surface_all["success_diff_ci95_bootstrap"] == overall["success_diff_ci95_bootstrap"]
    dl = tuned.loss - paper.loss
    assert overall["loss_diff_mean"] == pytest.approx(dl.mean())
    half = 2.200985 * dl.std(ddof=1) / np.sqrt(n)  # Student t, 11 degrees of freedom, 97.5 %
    np.testing.assert_allclose(overall["loss_diff_ci95_t"], [dl.mean() - half, dl.mean() + half], rtol=1e-4)
    assert overall["success_diff"] == pytest.approx(-1 / n)
    lo, hi = overall["loss_diff_ci95_bootstrap"]
    assert lo < dl.mean() < hi


def test_zero_steps_only_evaluates_the_base_gains(tmp_path):
    final = _run(tmp_path, _spec(steps=0, check={"enabled": False}))
    assert final["steps_done"] == 0
    allrow = final["table"][-1]
    assert allrow["loss_diff_mean"] == 0.0  # base_gains is the paper's: both sides are the same trials and gains
    report = (tmp_path / "report.md").read_text()
    assert "No training steps" in report and "`paper`" in report and "No estimator check" in report


class _NaNFirstTrial(ToyProblem):
    """Every step's first trial has NaN forward-mode derivatives, as a diverged trial can."""

    def evaluate_jvp(self, theta_rows, tangent_rows, rows, smoothing=None):
        ev, d = super().evaluate_jvp(theta_rows, tangent_rows, rows, smoothing)
        d[rows.trial == rows.trial[0]] = np.nan
        return ev, d


def test_non_finite_derivatives_never_reach_the_optimiser(tmp_path):
    sp = _spec(estimator={"name": "pathwise"}, check={"enabled": False}, steps=3)
    tuner.tune(sp, tmp_path, problem=_NaNFirstTrial(d=3, wobble=0.1), progress=False, echo=False)
    log = (tmp_path / "log.txt").read_text()
    assert log.count("1 non-finite row(s) masked") == 3, log
    hist = json.loads((tmp_path / "history.json").read_text())
    assert np.all(np.isfinite(np.asarray(hist["theta"], float))) and np.all(np.isfinite(hist["grad_norm"]))


def test_report_has_learning_curves_histogram_report_set_and_physics(tmp_path):
    """The job's report: curves against steps and trials, the y_targ histogram, the report set's own table."""
    sp = _spec(estimator={"name": "pathwise"}, check={"settings": 2, "trials": 8, "pairs": 8})
    pr = ToyProblem(d=3, wobble=0.1, n_report=12)
    final = tuner.tune(sp, tmp_path, problem=pr, progress=False, echo=False)
    for f in ("curves.png", "y_targ_hist.png"):
        assert (tmp_path / f).stat().st_size > 10_000, f
    assert set(final["tables"]) == {"heldout", "report_heldout"}
    assert final["tables"]["report_heldout"]["oracle"][-1]["paper"]["n"] == 12
    assert final["physics"] == sp.physics.to_dict() and final["physics"]["cone"] == "elliptic"
    hist = json.loads((tmp_path / "history.json").read_text())
    assert hist["train_trials"] == [8 * 3] * 6  # forward-mode pathwise: one row per trial and coordinate
    assert final["trials_simulated"]["train"] == 6 * 8 * 3
    assert final["trials_simulated"]["final"] == 2 * (16 + 12)
    report = (tmp_path / "report.md").read_text()
    assert "![learning curves](curves.png)" in report and "![y_targ histogram](y_targ_hist.png)" in report
    assert "Report set, which no step or selection saw" in report and "planar: mean y_targ <= 1 mm" in report


def test_each_step_prints_a_progress_line_with_loss_gradient_norm_and_trials_per_second(tmp_path, capsys):
    sp = _spec(estimator={"name": "smoothed", "sigma": 0.1, "pairs": 4}, check={"enabled": False}, steps=3)
    tuner.tune(sp, tmp_path, problem=ToyProblem(d=3, wobble=0.1), progress=False, echo=True)
    lines = [ln for ln in capsys.readouterr().out.splitlines() if "] step " in ln]
    hist = json.loads((tmp_path / "history.json").read_text())
    assert len(lines) == 3
    pat = re.compile(
        r"step (\d)/3: loss (\S+) \(smoothed\), held-out (\S+) \(\d+ % reached\), \|g\| (\S+), "
        r"(\d+) trials in (\S+) s \((\S+) trials/s\)"
    )
    for k, ln in enumerate(lines):
        m = pat.search(ln)
        assert m, ln
        assert int(m[1]) == k + 1 and float(m[2]) == pytest.approx(hist["train_value"][k], abs=5e-4)
        assert float(m[4]) == pytest.approx(hist["grad_norm"][k], rel=1e-2)
        assert int(m[5]) == 8 * 2 * 4 + 16  # 4 antithetic pairs of 8 trials, and the 16 held-out trials
        assert float(m[7]) == pytest.approx(hist["trials_per_s"][k], rel=0.05)


def test_select_best_heldout_keeps_the_step_with_the_lowest_heldout_loss(tmp_path):
    sp = _spec(
        estimator={"name": "pathwise"},
        check={"enabled": False},
        select="best_heldout",
        optimizer={"learning_rate": 0.5, "schedule": "constant", "clip_norm": None, "name": "sgd"},
    )
    final = tuner.tune(sp, tmp_path, problem=ToyProblem(d=3, wobble=0.1), progress=False, echo=False)
    hist = json.loads((tmp_path / "history.json").read_text())
    hv = np.asarray(hist["heldout_value"], float)
    assert final["selected_step"] == int(np.nanargmin(hv)) and 0 < final["selected_step"] < 6  # it overshoots
    np.testing.assert_allclose(final["theta"], hist["theta"][final["selected_step"]])
    assert final["table"][-1]["tuned"]["loss_mean"] == pytest.approx(float(np.nanmin(hv)), rel=1e-6)


def test_the_cli_prints_bad_input_and_os_errors_as_one_line(tmp_path, capsys):
    from mjx_push.tuning import cli

    bad = tmp_path / "bad.yaml"
    bad.write_text(
        "train: {}\nheldout: {starts: [start2]}\nfree: {align_kp: true}\nschedule: {near: {align_int_keep: 5.0}}\n"
    )
    assert cli.main([str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "schedule.near.align_int_keep: this field was removed" in err[0]
    good = tmp_path / "good.yaml"
    good.write_text("train: {}\nheldout: {starts: [start2]}\nfree: {align_kp: true}\n")
    (tmp_path / "afile").write_text("x")
    assert cli.main([str(good), "--out", str(tmp_path / "afile" / "out"), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("mjx-push tune: error:") and "afile" in err[0]
    assert cli.main([str(tmp_path / "missing.yaml"), "--out", str(tmp_path / "o")]) == 2
    assert "spec file not found" in capsys.readouterr().err


def test_a_named_estimator_that_fails_its_check_stops_unless_the_spec_allows_a_fallback(tmp_path):
    """Jumps the pathwise derivative cannot see (a stand-in for contact events): its check fails."""
    jumpy = dict(d=3, wobble=0.1, jump=2.0, steps=4.0)
    sp = _spec(estimator={"name": "pathwise"}, steps=2)
    with pytest.raises(tuner.TuneError) as e:
        tuner.tune(sp, tmp_path / "a", problem=ToyProblem(**jumpy), progress=False, echo=False)
    msg = str(e.value)
    assert msg.startswith("estimator pathwise: fails its check (cosine >= check.min_cosine 0.9") and "\n" not in msg
    assert "setting 0: cos" in msg and "setting 1: cos" in msg and "check.fallback: true" in msg
    chk = json.loads((tmp_path / "a" / "check.json").read_text())  # the figures are kept, no training began
    assert chk["refused"] == msg and not chk["pathwise_passes"] and not (tmp_path / "a" / "history.json").exists()
    sp = _spec(estimator={"name": "pathwise"}, check={**D["check"], "fallback": True}, steps=2)
    final = tuner.tune(sp, tmp_path / "b", problem=ToyProblem(**jumpy), progress=False, echo=False)
    chk = json.loads((tmp_path / "b" / "check.json").read_text())
    assert chk["chosen"] == "smoothed" and chk["refused"] is None and "check.fallback" in chk["reason"]
    assert final["estimator"] == "smoothed"
