"""The Python API: a scenario built in code runs like the same scenario read from a file."""

import numpy as np
import pytest

import mjx_push
from mjx_push import control, trial
from mjx_push.scenario import ScenarioError, parse_scenario

HEXAGON = {
    "name": "hex",
    "vertices_mm": [[30, 0], [15, 26], [-15, 26], [-30, 0], [-15, -26], [15, -26]],
    "height_mm": 50,
    "mass_kg": 0.15,
    "friction": 0.5,
}


def test_a_scenario_in_code_runs_as_its_file_does():
    fields = dict(
        object=HEXAGON,
        surface="concave",
        start=[0, 50, 50, 20, 0, 0],
        target=[0, 100, 250, 0, 0, 0],
        contact_offset_mm=[-5, 5],
        trials=1,
        seed=2,
        max_moves=6,
    )
    sc = mjx_push.make_scenario(**fields)
    assert sc == parse_scenario(fields) and sc.n_trials == 2 and sc.object.name == "hex"
    out = mjx_push.run(sc)
    assert out.n == 2 and out.records["distance_mm"].shape == (2, 6)
    assert all(s in trial.STATUS_NAMES for s in out.status_names)
    assert np.all(np.isfinite(out.results["T_object_w"]))
    again = mjx_push.run(sc, gains=control.Gains.paper())  # the scenario's own gains are the paper's
    np.testing.assert_array_equal(again.results["T_object_w"], out.results["T_object_w"])


def test_load_knows_the_examples_and_changes_fields():
    assert {"quick_push", "exp1_blue_square"} <= set(mjx_push.scenarios())
    sc = mjx_push.load("quick_push", trials=1, seed=5)
    assert sc.trials == 1 and sc.seed == 5 and sc.n_trials == 3
    with pytest.raises(ScenarioError, match="not a built-in scenario"):
        mjx_push.load("nope")


@pytest.mark.parametrize(
    "fields, words",
    [
        ({"object": "blue_square", "trials": 0}, "trials"),
        ({"object": "blue_square", "surface": "wavy"}, "surface"),
        ({"object": "blue_square", "target": [0, 0, 10, 0, 0, 0]}, "target: 10.0 mm from the start"),
        ({"object": "teapot"}, "object: unknown built-in"),
    ],
)
def test_make_scenario_names_the_bad_field(fields, words):
    with pytest.raises(ScenarioError, match=words):
        mjx_push.make_scenario(**fields)
