"""Sample efficiency (``tuning.efficiency``, ``benchmarks/sample_efficiency.py``): trial accounting, the ranking
``estimator: auto`` reads, and the script at its tiny size on MJX."""

import copy
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from mjx_push.tuning import efficiency, evidence, settings, spec
from mjx_push.tuning.toy import ToyProblem

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import sample_efficiency  # noqa: E402

ES = settings.EstimatorSpec(name="pathwise", sigma=0.1, pairs=2)
OPT = settings.OptimizerSpec(learning_rate=0.1, schedule="constant")


def test_curves_count_the_trials_each_method_simulates():
    pr = ToyProblem(d=3, wobble=0.1)
    pw = efficiency.run_estimator(pr, "pathwise", ES, OPT, batch=4, budget=60, log=lambda m: None)
    assert pw["trials_per_step"] == 4 * 3 and pw["steps"] == 5  # forward mode: a row per trial and coordinate
    assert pw["trials"] == [0, 12, 24, 36, 48, 60]  # before each step's gains, and after the last
    sm = efficiency.run_estimator(pr, "smoothed", ES, OPT, batch=4, budget=60, log=lambda m: None)
    assert sm["trials_per_step"] == 4 * 2 * 2 and sm["trials"][-1] == 3 * 16
    rev = efficiency.run_estimator(
        pr, "pathwise", ES.model_copy(update={"mode": "reverse"}), OPT, batch=4, budget=8, log=lambda m: None
    )
    assert rev["trials"] == [0, 4, 8]  # reverse mode: one backward pass a trial
    rs = efficiency.run_random_search(pr, batch=4, budget=60, radius=0.5, per_round=4, log=lambda m: None)
    assert rs["candidates"] == 15 and rs["trials"] == [16, 32, 48, 60]
    # the best candidate's training loss never rises (its held-out score is redone only when it changes)
    assert all(b <= a + 1e-9 for a, b in zip(rs["train_loss"], rs["train_loss"][1:], strict=False))


def test_rank_names_the_fewest_trials_to_the_random_search_figure():
    curve = lambda trials, loss: {"trials": trials, "heldout_loss": loss}  # noqa: E731
    methods = {
        "random_search": curve([10, 20, 40], [5.0, 4.0, 3.0]),
        "pathwise": curve([0, 8, 16], [6.0, 2.9, 2.5]),
        "smoothed": curve([0, 16, 32], [6.0, 3.5, 3.0]),
        "smoothed_pathwise": curve([0, 8, 16], [6.0, 5.0, 4.0]),
    }
    r = efficiency.rank(methods)
    assert r["target_loss"] == 3.0 and r["trials_to_target"] == {
        "pathwise": 8,
        "smoothed_pathwise": None,
        "smoothed": 32,
    }
    assert r["ranking"] == ["pathwise", "smoothed", "smoothed_pathwise"] and r["winner"] == "pathwise"
    assert r["speedup_vs_random_search"]["pathwise"] == pytest.approx(40 / 8)
    methods["random_search"] = curve([10, 40], [5.0, 1.0])
    assert efficiency.rank(methods)["winner"] == "random_search"


def test_gradients_beat_random_search_on_a_smooth_problem():
    """On the analytic quadratic the exact gradient reaches the random search's figure with fewer trials."""
    pr = ToyProblem(d=3, wobble=0.0)
    out = {
        "random_search": efficiency.run_random_search(pr, 8, 480, 1.0, 8, log=lambda m: None),
        "pathwise": efficiency.run_estimator(
            pr, "pathwise", ES, OPT.model_copy(update={"learning_rate": 0.3}), 8, 480, log=lambda m: None
        ),
    }
    r = efficiency.rank(out)
    assert r["winner"] == "pathwise" and r["trials_to_target"]["pathwise"] < 480, r


def test_the_script_at_tiny_size_writes_evidence_auto_reads(tmp_path):
    out = tmp_path / "se.json"
    # pathwise's accounting is checked on the analytic problem above; here one plain program is compiled
    sample_efficiency.main(
        ["--tiny", "--methods", "smoothed", "random", "--out", str(out), "--png", str(tmp_path / "se.png")]
    )
    d = json.loads(out.read_text())
    assert set(d["methods"]) == {"smoothed", "random_search"}
    for name, c in d["methods"].items():
        assert len(c["trials"]) == len(c["heldout_loss"]) >= 2 and np.all(np.isfinite(c["heldout_loss"])), name
        assert c["trials"][-1] <= d["budget_trials"]
    assert d["ranking"] == ["smoothed"] and d["winner"] in ("smoothed", "random_search")
    assert d["target_loss"] == d["methods"]["random_search"]["heldout_loss"][-1]
    assert (tmp_path / "se.png").stat().st_size > 10_000
    again = sample_efficiency.main(["--tiny", "--methods", "smoothed", "random", "--out", str(out), "--resume"])
    assert again["methods"] == d["methods"]  # measured before: nothing reruns
    with pytest.raises(SystemExit, match=r"--resume: .*se.json was measured with other settings: \['seed'\]"):
        sample_efficiency.main(["--tiny", "--methods", "random", "--seed", "1", "--out", str(out), "--resume"])
    ranking, summary = evidence.read_ranking(out)
    assert ranking == d["ranking"] and summary["device"] == d["device"]
    base = {"train": {"starts": ["start1"]}, "heldout": {"starts": ["start2"]}, "free": {"align_kp": True}}
    s = spec.parse_spec({**copy.deepcopy(base), "estimator": {"evidence": "se.json"}}, base_dir=tmp_path)
    assert evidence.candidate_order(s.estimator)[0] == ["smoothed", "pathwise", "smoothed_pathwise"]


def test_bad_evidence_files_name_the_file(tmp_path):
    f = tmp_path / "e.json"
    f.write_text('{"ranking": ["newton"]}')
    with pytest.raises(
        spec.SpecError,
        match=r"estimator.evidence: sample-efficiency results file .*e.json: "
        r"ranking: \['newton'\] not among",
    ):
        spec.parse_spec(
            {
                "train": {},
                "heldout": {"starts": ["start2"]},
                "free": {"align_kp": True},
                "estimator": {"evidence": str(f)},
            }
        )
    f.write_text("{")
    with pytest.raises(Exception, match=r"e.json: not JSON"):
        evidence.read_ranking(f)
    shipped, _ = evidence.read_ranking(settings.DEFAULT_EVIDENCE)
    assert set(shipped) <= set(settings.AUTO_CANDIDATES) and shipped


def test_an_order_no_benchmark_wrote_is_not_called_measured(tmp_path):
    f = tmp_path / "order.json"
    f.write_text('{"ranking": ["smoothed"], "note": "hand order"}')
    order, where = evidence.candidate_order(settings.EstimatorSpec(evidence=str(f)))
    assert order == ["smoothed", "pathwise", "smoothed_pathwise"] and where.startswith("not measured: ")
    f.write_text('{"ranking": ["pathwise"], "command": "python benchmarks/sample_efficiency.py", "device": "cpu"}')
    order, where = evidence.candidate_order(settings.EstimatorSpec(evidence=str(f)))
    assert order[0] == "pathwise" and where.startswith("measured: ") and "cpu" in where
