"""``mjx-push check`` and the one validation layer: hostile input files give one line each, never a traceback or a
hang, and whatever validates can be set up (the run's own checks never fire on it)."""

import math
import os
import subprocess
import sys
import types

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mjx_push import check, contact, control, randomize, validation
from mjx_push.scenario import ScenarioError, parse_scenario

BASE = "object: blue_square\ntrials: 1\n"
LAUGHS = (
    "".join(
        f"{a}: &{a} [{', '.join([f'*{p}'] * 9 if p else ['x'] * 9)}]\n"
        for p, a in zip([None, *"abcdefgh"], "abcdefghi", strict=True)
    )
    + "object: *i\n"
)
#: Each file and the words its error line must have (the field and what is wrong).
CASES = {
    "laughs.yaml": (LAUGHS, "expands to more than"),
    "mixed_keys.yaml": ("1: 2\nzz: 3\n", "key 1 is not a string"),
    "deep.yaml": ("object: " + "[" * 500 + "]" * 500 + "\n", "nested deeper than"),
    "big_seed.yaml": (BASE + "seed: " + "9" * 5000 + "\n", "digits"),
    "huge_sheet.yaml": (BASE + "sheet: {length_mm: 1e308}\n", "sheet.length_mm: must be in"),
    "inf_height.yaml": ("object: {radius_mm: 30, height_mm: .inf, mass_kg: 0.1, friction: 0.5}\n", "not a finite"),
    "quoted.yaml": (BASE + "max_moves: '5'\n", "max_moves: expected an integer"),
    "pentagram.yaml": (
        "object: {vertices_mm: [[0, 100], [59, -81], [-95, 31], [95, 31], [-59, -81]], height_mm: 50, "
        "mass_kg: 0.1, friction: 0.5}\n",
        "object.vertices_mm: the outline crosses itself",
    ),
    "sliver.yaml": (
        "object: {vertices_mm: [[0, 0], [100, 0], [100, 0.2]], height_mm: 50, mass_kg: 0.1, friction: 0.5}\n",
        "object.vertices_mm: area",
    ),
    "nan_offset.yaml": (BASE + "contact_offset_mm: .nan\n", "not a finite"),
    "flat.yaml": ("object: {radius_mm: 30, height_mm: 1.0e-12, mass_kg: 0.1, friction: 0.5}\n", "object.height_mm"),
    "iterations.yaml": (BASE + "physics: {iterations: 2147483648}\n", "physics.iterations: must be in [1, 1000]"),
    "seed64.yaml": (BASE + "seed: 18446744073709551616\n", "seed: must be in [0, 4294967295]"),
    "same_place.yaml": (
        BASE + "start: [0, 200, 400, 0, 0, 0]\ntarget: [0, 200, 400, 0, 0, 0]\n",
        "target: 0.0 mm from the start",
    ),
    "off_face.yaml": (BASE + "contact_offset_mm: 60\n", "contact_offset_mm[0]"),
    "schedule_null.yaml": (
        "near: null\nfar: null\nblend_radius_mm: 60\nblend_width_mm: 10\n",
        "gains.near: expected a mapping",
    ),
    "gains_1e39.yaml": (
        "kp: [0, 0, 0.9, 0.9, 0.9, 0]\nki: [0, 0, 0.1, 0.1, 0.1, 0]\nkd: [0, 0, 0, 0, 0, 0]\n"
        "int_clip: [5, 5, 5, 25, 25, 25]\nalign_kp: 1e39\nalign_ki: 0\nalign_kd: 0.5\n"
        "align_clip: 5\n",
        "gains.align_kp: must be within float32's range",
    ),
    "long_path.yaml": (BASE + "gains: " + "a" * 20000 + "\n", "gains: at most 4096 characters"),
    "bad_yaml.yaml": ("object: [1, 2\n", "not valid YAML"),
}


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("hostile")
    for name, (text, _) in CASES.items():
        (d / name).write_text(text)
    (d / "binary.yaml").write_bytes(bytes(range(256)) * 8)
    (d / "a_folder").mkdir()
    (d / "ok.yaml").write_text(BASE)
    return d


def test_each_hostile_file_is_one_error_line_naming_the_field(files):
    for name, (_, words) in CASES.items():
        with pytest.raises(validation.InputError) as e:
            check.check_file(files / name)
        assert words in str(e.value), (name, str(e.value))
        assert len(str(e.value)) < 600 and "\n" not in str(e.value), name  # bounded, one line


def test_the_check_command_prints_a_line_per_file_and_exits_2(files):
    names = ["ok.yaml", "binary.yaml", "a_folder", "missing.yaml", *CASES]
    out = subprocess.run(
        [sys.executable, "-m", "mjx_push.check", *[str(files / n) for n in names]],
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "JAX_PLATFORMS": "cpu"},
    )
    assert out.returncode == 2 and "Traceback" not in out.stdout + out.stderr
    lines = out.stdout.strip().splitlines()  # MJX's import-time prints are kept off stdout
    assert len(lines) == len(names) and lines[0] == f"{files / 'ok.yaml'}: ok"
    assert all(": error: " in line for line in lines[1:])
    assert "not UTF-8 text" in lines[1] and "is a folder" in lines[2] and "not found" in lines[3]
    ok = subprocess.run(
        [sys.executable, "-m", "mjx_push.check", str(files / "ok.yaml")],
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "JAX_PLATFORMS": "cpu"},
    )
    assert ok.returncode == 0


def test_the_kind_is_told_from_the_keys(files, tmp_path):
    g = tmp_path / "g.yaml"
    g.write_text("\n".join(f"{k}: {v}" for k, v in control.Gains.paper().to_dict().items()) + "\n")
    assert check.kind_of(g) == "gains" and check.kind_of(files / "ok.yaml") == "scenario"
    (tmp_path / "n.yaml").write_text("colour: red\n")
    with pytest.raises(validation.InputError, match="cannot tell the kind"):
        check.kind_of(tmp_path / "n.yaml")


# --- random hostile scenarios ----------------------------------------------------------------------------------

VALID = {
    "object": "blue_square",
    "surface": "planar",
    "start": [0, 0, 0, 0, 0, 0],
    "target": [0, 200, 400, 0, 0, 0],
    "placement": "face",
    "contact_offset_mm": [-10, 0, 10],
    "contact_angle_deg": [0],
    "trials": 2,
    "seed": 0,
    "max_moves": 50,
    "randomization": {"friction_rel_sd": 0.1, "offset_jitter_mm": 1.0},
    "physics": {"timestep_s": 0.005, "iterations": 10},
    "sheet": {"length_mm": 700, "rise_mm": 45},
}
JUNK = st.one_of(
    st.sampled_from(
        [
            math.nan,
            math.inf,
            -math.inf,
            1e308,
            -1e308,
            2**64,
            -1,
            0,
            True,
            None,
            "1.5",
            [],
            {},
            [1, 2, 3],
            "x" * 5000,
            [[[[[1]]]]],
            3.4e39,
            1e-300,
        ]
    ),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(2**70), 2**70),
    st.text(max_size=20),
)
PATHS = [(k,) for k in VALID] + [
    ("start", 2),
    ("target", 1),
    ("contact_offset_mm", 0),
    ("randomization", "friction_rel_sd"),
    ("randomization", "offset_jitter_mm"),
    ("physics", "timestep_s"),
    ("physics", "iterations"),
    ("sheet", "length_mm"),
    ("sheet", "rise_mm"),
]


def _finite_leaves(x) -> bool:
    if isinstance(x, float):
        return math.isfinite(x) and abs(x) <= validation.FLOAT32_MAX
    if isinstance(x, (list, tuple)):
        return all(_finite_leaves(v) for v in x)
    if isinstance(x, dict):
        return all(_finite_leaves(v) for v in x.values())
    return True


@settings(max_examples=150, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(path=st.sampled_from(PATHS), junk=JUNK)
def test_a_scenario_is_refused_with_a_field_or_it_sets_up(path, junk):
    d = {k: (dict(v) if isinstance(v, dict) else list(v) if isinstance(v, list) else v) for k, v in VALID.items()}
    node = d
    for p in path[:-1]:
        node = node[p]
    node[path[-1]] = junk
    try:
        sc = parse_scenario(d)
    except ScenarioError as e:
        assert str(e) and "\n" not in str(e)
        return
    dumped = sc.model_dump(exclude={"object"})
    assert _finite_leaves(dumped)
    scene = types.SimpleNamespace(object=sc.object, prisms=contact.prism_set(sc.object.parts))
    p = randomize.draw_params(scene, sc.trial_specs(), sc.controller(), sc.randomization, sc.seed)
    assert np.all(np.isfinite(np.asarray(p.object_qpos)))
