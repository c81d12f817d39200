"""Scenario files fail before any simulation, with errors that name the field."""

from pathlib import Path

import pytest
import yaml

from mjx_push.scenario import ScenarioError, load_scenario, parse_scenario
from mjx_push.scenes import objects

EXAMPLES = Path(__file__).resolve().parents[1] / "scenes" / "examples"


def test_examples_parse():
    files = sorted(EXAMPLES.glob("*.yaml"))
    assert len(files) >= 4
    for f in files:
        sc = load_scenario(f)
        assert sc.n_trials == len(sc.cells()) > 0


def test_exp1_grid_is_210_trials():
    sc = load_scenario(EXAMPLES / "exp1_blue_square.yaml")
    assert sc.n_trials == 7 * 3 * 10


@pytest.mark.parametrize(
    "patch, match",
    [
        ({"colour": "red"}, r"scenario: unknown key\(s\) \['colour'\]"),
        ({"surface": "wavy"}, r"surface: 'wavy' is not one of \['planar', 'convex', 'concave'\]"),
        ({"object": "teapot"}, r"object: unknown built-in 'teapot'"),
        ({"start": [0, 0, 0]}, r"start: too few items"),
        ({"target": [0, 0, 0, 0, 0, "x"]}, r"target\[5\]: expected a number"),
        (
            {"target": [0, 900, 400, 0, 0, 0]},
            r"target: work \(y, z\) = \(900, 400\) mm is off the foam surface, which spans y in \[-300, 500\]",
        ),
        ({"start": [0, 0, -250, 0, 0, 0]}, r"start: work \(y, z\) = \(0, -250\) mm is off the foam surface"),
        ({"placement": "edge"}, r"placement: 'edge' is not one of"),
        ({"perception": "lidar"}, r"perception: 'lidar' is not one of \['oracle', 'cnn'\]"),
        ({"trials": 0}, r"trials: must be in \[1,"),
        ({"trials": 2.5}, r"trials: expected an integer"),
        ({"contact_offset_mm": []}, r"contact_offset_mm: must not be empty"),
        ({"gains": "no/such/gains.yaml"}, r"gains: gains file not found"),
        ({"randomization": {"mass_sd": 1}}, r"randomization: unknown key\(s\) \['mass_sd'\]"),
        ({"randomization": {"mass_rel_sd": -1}}, r"randomization.mass_rel_sd: must be in \[0, 0.5\]"),
        ({"randomization": {"tip_friction_scale": 0}}, r"randomization.tip_friction_scale: must be in \(0, 10\]"),
        ({"physics": {"timestep_s": 1.0}}, r"physics.timestep_s: must be in"),
        ({"physics": {"iterations": 0}}, r"physics.iterations: must be in \[1,"),
        (
            {"object": {"vertices_mm": [[0, 0], [1, 0], [0, 1]], "height_mm": 50, "mass_kg": 0.1}},
            r"object.friction: required",
        ),
        (
            {
                "object": {
                    "vertices_mm": [[0, 0], [40, 0], [0, 40]],
                    "height_mm": 50,
                    "mass_kg": 0.1,
                    "friction": 0.5,
                    "density": 3,
                }
            },
            r"object: unknown key\(s\) \['density'\]",
        ),
        (
            {
                "object": {
                    "vertices_mm": [[0, 0], [40, 0], [0, 40], [40, 40]],
                    "height_mm": 50,
                    "mass_kg": 0.1,
                    "friction": 0.5,
                }
            },
            r"object.vertices_mm: the outline crosses itself",
        ),
        (
            {
                "object": {
                    "vertices_mm": [[0, 100], [59, -81], [-95, 31], [95, 31], [-59, -81]],
                    "height_mm": 50,
                    "mass_kg": 0.1,
                    "friction": 0.5,
                }
            },
            r"object.vertices_mm: the outline crosses itself",
        ),
        (
            {"object": {"vertices_mm": [[0, 0], [40, 0], [0, 40]], "height_mm": 50, "mass_kg": -1, "friction": 0.5}},
            r"object.mass_kg: must be a finite number > 0",
        ),
        (
            {
                "object": {
                    "vertices_mm": [[0, 0], [40, 0], [0, 40]],
                    "radius_mm": 30,
                    "height_mm": 50,
                    "mass_kg": 0.1,
                    "friction": 0.5,
                }
            },
            r"object: .*exactly one of vertices_mm .*radius_mm",
        ),
        (
            {"object": {"radius_mm": -3, "height_mm": 50, "mass_kg": 0.1, "friction": 0.5}},
            r"object.radius_mm: must be a finite number > 0",
        ),
        ({"object": "circle", "physics": {"support": "mesh"}}, r"physics.support: 'mesh' cannot carry 'circle'"),
        ({"object": {"radius_mm": "big", "height_mm": 50, "mass_kg": 0.1, "friction": 0.5}}, r"object.radius_mm"),
    ],
)
def test_bad_values_name_the_field(patch, match):
    d = {"object": "blue_square", **patch}
    with pytest.raises(ScenarioError, match=match):
        parse_scenario(d)


def test_missing_object_and_bad_yaml(tmp_path):
    with pytest.raises(ScenarioError, match="object: required"):
        parse_scenario({"surface": "planar"})
    p = tmp_path / "bad.yaml"
    p.write_text("object: [unclosed\n")
    with pytest.raises(ScenarioError, match="not valid YAML"):
        load_scenario(p)
    with pytest.raises(ScenarioError, match="scenario file not found"):
        load_scenario(tmp_path / "missing.yaml")


def test_gains_file_relative_to_scenario(tmp_path):
    from mjx_push import control

    control.save_gains(control.Gains.paper(), tmp_path / "g.json")
    (tmp_path / "s.yaml").write_text(yaml.safe_dump({"object": "red_square", "gains": "g.json"}))
    sc = load_scenario(tmp_path / "s.yaml")
    assert Path(sc.gains) == tmp_path / "g.json"


def test_custom_cylinder_object():
    sc = parse_scenario({"object": {"name": "can", "radius_mm": 33, "height_mm": 120, "mass_kg": 0.2, "friction": 0.4}})
    (part,) = sc.object.parts
    assert isinstance(part, objects.Cylinder) and part.radius_mm == 33.0 and part.z_max_mm == 120.0


def test_custom_prism_object():
    sc = parse_scenario(
        {
            "object": {
                "name": "wedge",
                "vertices_mm": [[-30, -20], [30, -20], [0, 40]],
                "height_mm": 50,
                "mass_kg": 0.15,
                "friction": 0.5,
            }
        }
    )
    assert sc.object.name == "wedge"
    assert len(sc.object.parts) == 1
