"""The refilling trial pool (``mjx_push.engine.pool``) against the fixed batch (``trial.run_trial`` vmapped).

The reference is the batch: the same trials must end with the same status
after the same number of moves, see the same perception noise at every move
(which pins each slot to the right trial's parameters and move index), and
start from the same settled state. Contact physics is chaotic in the last float
bits (the batch alone differs by ~0.05 mm between chunk sizes within three
moves), so positions are compared with a tolerance.
"""

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from conftest import run_batch

#: Perceived - true contact pose is the oracle's noise draw: equal up to float32 rounding of the sum.
NOISE_ATOL = 1e-3
#: Object position after the first move: batch-width rounding, amplified by one move's contacts (mm).
FIRST_MOVE_ATOL_MM = 0.5
MAX_MOVES = 6


@pytest.fixture(scope="module")
def runs(blue_scene):
    from mjx_push import control, experiments, randomize, trial
    from mjx_push.engine import pool
    from mjx_push.placement import Placement
    from mjx_push.scenario import Randomization

    start = experiments.STARTS_W["start1"]
    # Trials 1 and 3 have their target at the start: they reach it on the first move, so their slots refill early.
    targets = [experiments.TARGET_W, start, experiments.TARGET_W, start, experiments.TARGET_W]
    specs = [
        randomize.TrialSpec("planar", start, tuple(t), Placement("face", o, a))
        for t, (o, a) in zip(targets, [(0, 0), (10, 0), (-20, 20), (0, -20), (30, -20)], strict=True)
    ]
    params = randomize.draw_params(blue_scene, specs, control.Gains.paper(), Randomization(), 3)
    cfg = dataclasses.replace(trial.TrialConfig(), max_moves=MAX_MOVES)
    res_b, rec_b = run_batch(blue_scene, params, cfg)
    p = pool.Pool(blue_scene.static, cfg, slots=2, chunk_moves=4)
    res_p, rec_p, stats = pool.run(p, blue_scene.mjx_model, blue_scene.prisms, params, progress=False)
    # the same program with three chunks queued ahead of the host's reads (the default is two)
    res_3, _, stats_3 = pool.run(p, blue_scene.mjx_model, blue_scene.prisms, params, progress=False, ahead=3)
    for k in res_p:
        np.testing.assert_array_equal(res_3[k], res_p[k], err_msg=k)
    assert stats_3["iterations"] == stats["iterations"] and stats_3["trial_moves"] == stats["trial_moves"]
    with pytest.raises(ValueError, match="ahead must be an integer >= 1"):
        pool.run(p, blue_scene.mjx_model, blue_scene.prisms, params, progress=False, ahead=0)
    return res_b, rec_b, res_p, rec_p, stats


def test_same_outcomes_as_the_batch(runs):
    from mjx_push import trial

    res_b, _, res_p, _, _ = runs
    np.testing.assert_array_equal(res_p["status"], res_b["status"])
    np.testing.assert_array_equal(res_p["moves"], res_b["moves"])
    # the test exercises refills: two trials end on their first move, the rest run out of moves
    assert list(res_b["moves"]) == [MAX_MOVES, 1, MAX_MOVES, 1, MAX_MOVES]
    assert res_b["status"][1] == trial.REACHED


def test_records_of_each_trial(runs):
    _, rec_b, _, rec_p, _ = runs
    act = rec_b["active"]
    np.testing.assert_array_equal(rec_p["active"], act)
    noise_b = rec_b["contact_perceived"] - rec_b["contact_true"]
    noise_p = rec_p["contact_perceived"] - rec_p["contact_true"]
    np.testing.assert_allclose(noise_p[act], noise_b[act], atol=NOISE_ATOL)
    assert np.abs(noise_b[act]).max() > 10 * NOISE_ATOL  # the noise is there to tell trials apart
    np.testing.assert_allclose(rec_p["object_pos_w"][:, 0], rec_b["object_pos_w"][:, 0], atol=FIRST_MOVE_ATOL_MM)
    # moves after a trial ended are zero and inactive
    assert not rec_p["active"][1, 1:].any() and np.all(rec_p["distance_mm"][1, 1:] == 0)


def test_results_and_stats(runs):
    res_b, _, res_p, _, stats = runs
    np.testing.assert_allclose(res_p["T_object_w"][:, :3, 3], res_b["T_object_w"][:, :3, 3], atol=2.0)
    assert stats["trial_moves"] == int(res_b["moves"].sum()) == 3 * MAX_MOVES + 2
    assert stats["slot_moves"] == stats["iterations"] * 2
    assert stats["iterations"] >= stats["trial_moves"] / 2
    assert 0 < stats["utilisation"] <= 1
    # a time for each chunk the host read (chunks of 4 moves; the one queued past the end is not read)
    assert len(stats["chunk_s"]) == -(-stats["iterations"] // 4) and min(stats["chunk_s"]) >= 0
    # the batch would play 5 x 6 slot-moves at width 5 (or 3 chunks x 6 moves at width 2)
    assert stats["iterations"] < 3 * MAX_MOVES


def test_bad_input(blue_scene, small_cfg):
    from mjx_push.engine import pool

    with pytest.raises(ValueError, match="Pool.slots"):
        pool.Pool(blue_scene.static, small_cfg, slots=0)
    with pytest.raises(ValueError, match="Pool.chunk_moves"):
        pool.Pool(blue_scene.static, small_cfg, slots=2, chunk_moves=0)


def test_cli_run_rejects_bad_schedules(tmp_path, capsys):
    from mjx_push import cli

    scenario = Path(__file__).resolve().parents[1] / "scenes" / "examples" / "quick_push.yaml"
    base = ["run", str(scenario), "--out", str(tmp_path / "out"), "--no-progress"]
    assert cli.main([*base, "--pool-slots", "-1"]) == 2
    assert "--pool-slots: must be an integer >= 0" in capsys.readouterr().err
    assert cli.main([*base, "--pool-slots", "2", "--chunk", "4"]) == 2
    assert "--chunk: sets fixed batches and cannot go with --pool-slots 2" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
