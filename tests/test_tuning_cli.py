"""``mjx-push tune`` on hostile spec files: one error line naming the field (and the allowed values), exit status
2, no traceback and nothing written, before anything is compiled or simulated."""

import pytest

from mjx_push import cli

SAMPLED = (
    "name: hostile\nfree: {align_kp: true}\n"
    "train: {sample: 4, objects: [blue_square], surfaces: [convex]}\n"
    "heldout: {sample: 2, objects: [blue_square], surfaces: [convex]}\n"
)
#: Each file and the words its error line must have (the field and what is allowed).
CASES = {
    "bad_yaml.yaml": ("train: [1, 2\n", "not valid YAML"),
    "not_mapping.yaml": ("- 1\n- 2\n", "expected a mapping"),
    "unknown_key.yaml": (SAMPLED + "stepz: 3\n", "spec: unknown key(s) ['stepz']; allowed: ["),
    "no_free.yaml": ("train: {sample: 4}\nheldout: {sample: 2}\n", "free: required"),
    "estimator.yaml": (SAMPLED + "estimator: {name: adjoint}\n", "estimator.name: 'adjoint' is not one of ['auto'"),
    "surface.yaml": (SAMPLED.replace("[convex]}\nheld", "[wavy]}\nheld"), "train.surfaces[0]: 'wavy' is not one of"),
    "sides.yaml": (
        SAMPLED + "report_heldout: {sample: 2, generated: {count: 2, sides: [2, 8]}}\n",
        "report_heldout.generated.sides: expected [lo, hi] with 3 <= lo",
    ),
    "distance.yaml": (
        SAMPLED.replace("sample: 4,", "sample: 4, target_region: {distance_mm: [-5, 100]},"),
        "train.target_region.distance_mm",
    ),
    "lr.yaml": (SAMPLED + "optimizer: {learning_rate: .nan}\n", "optimizer.learning_rate"),
    "precision.yaml": (SAMPLED + "precision: float16\n", "precision: 'float16' is not one of ['float32', 'float64']"),
    "extends.yaml": ("extends: missing_base.yaml\n", "missing_base.yaml"),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_a_hostile_spec_is_one_line_naming_the_field(tmp_path, capsys, name):
    text, words = CASES[name]
    path = tmp_path / name
    path.write_text(text)
    out = tmp_path / "out"
    assert cli.main(["tune", str(path), "--out", str(out), "--no-progress", "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert err.startswith("mjx-push tune: error: ") and "Traceback" not in err
    assert words in err, err
    assert not out.exists()  # nothing half-written
