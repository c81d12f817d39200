"""Tuning specs, the theta -> gains parametrisation, gain scheduling and gains files (no MJX compile)."""

import copy
import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import yaml

from mjx_push import control, scenario, schedule
from mjx_push.tuning import params, spec, tuner

EXAMPLES = Path(spec.__file__).parent / "examples"

BASE = {
    "name": "t",
    "train": {
        "objects": ["blue_square"],
        "surfaces": ["planar", "convex"],
        "starts": ["start1"],
        "contact_offset_mm": [-10, 10],
        "trials": 1,
    },
    "heldout": {"objects": ["blue_square"], "surfaces": ["planar"], "starts": ["start2"], "trials": 1},
    "free": {"kp": ["z", "alpha"], "align_kd": True},
}


def _with(path: str, value):
    d = copy.deepcopy(BASE)
    *head, last = path.split(".")
    node = d
    for k in head:
        node = node.setdefault(k, {})
    node[last] = value
    return d


def test_defaults_and_resolution():
    s = spec.parse_spec(copy.deepcopy(BASE))
    assert s.precision == "float32" and s.estimator.name == "auto" and s.optimizer.name == "adam"
    assert s.physics.cone == "elliptic" and s.max_moves == 250 and s.schedule is None
    assert len(s.train_cells()) == 4 and len(s.heldout_cells()) == 1
    assert s.train_surfaces() == ("planar", "convex")
    p = params.Parametrization.from_spec(s)
    assert p.names() == ["kp.z", "kp.alpha", "align_kd"] and p.d == 3


@pytest.mark.parametrize(
    "d, match",
    [
        ({**BASE, "bogus": 1}, r"spec: unknown key\(s\) \['bogus'\]; allowed"),
        (_with("estimator", {"name": "adjoint"}), r"estimator.name: 'adjoint' is not one of \['auto', 'pathwise'"),
        (_with("optimizer", {"learning_rate": -1}), r"optimizer.learning_rate: must be in \(0, 10\], got -1"),
        (_with("optimizer", {"schedule": "step"}), r"optimizer.schedule: 'step' is not one of \['constant'"),
        (_with("check", {"min_cos": 0.5}), r"check: unknown key\(s\) \['min_cos'\]; allowed"),
        (_with("train.surfaces", ["planar", "wavy"]), r"train.surfaces\[1\]: 'wavy' is not one of \['planar'"),
        (_with("train.starts", ["start9"]), r"train.starts\[0\]: 'start9' is not one of \['start1'"),
        (
            _with("train.starts", ["start1", [0, 600, 0, 0, 0, 0]]),
            r"train.starts\[1\]: work \(y, z\) = \(600, 0\) mm is off the foam",
        ),
        (
            _with("heldout.target", [0, 200, 700, 0, 0, 0]),
            r"heldout.target: work \(y, z\) = \(200, 700\) mm is off the foam",
        ),
        (_with("train.objects", ["teapot"]), r"train.objects\[0\]: object: unknown built-in 'teapot'"),
        (_with("free", {"kp": ["z", "twist"]}), r"free.kp.channels\[1\]: 'twist' is not one of \['x', 'y', 'z'"),
        (_with("free", {"kd": ["z"]}), r"free.kd: kd.z starts at 0; a log gain must start > 0"),
        (_with("free", {"align_kp": {"transform": "bounded"}}), r"free.align_kp.bounds: required for transform"),
        (_with("free", {"align_kp": {"transform": "cubic"}}), r"free.align_kp.transform: 'cubic' is not one of"),
        (_with("free", {"stop_radius": True}), r"free.stop_radius: stop_radius defines reaching"),
        (_with("free", {"align_kp": {"bounds": [1, 2]}}), r"free.align_kp: align_kp starts at 0.2, outside its bounds"),
        (_with("free", {}), r"free: at least one gain must be free"),
        (
            _with("estimator", {"name": "pathwise", "mode": "sideways"}),
            r"estimator.mode: 'sideways' is not one of \['forward', 'reverse'\]",
        ),
        (
            _with("estimator", {"name": "smoothed_pathwise", "smoothing_mm": 0}),
            r"estimator.smoothing_mm: must be in \(0, 100\]",
        ),
        (_with("precision", "float16"), r"precision: 'float16' is not one of \['float32', 'float64'\]"),
        (
            _with("heldout", {"surfaces": ["planar"], "starts": ["start1"], "contact_offset_mm": [10]}),
            r"heldout: must be disjoint from train, but these cells are in both: "
            r"blue_square/planar/start1/face offset 10",
        ),
        (_with("heldout.seed", 0), r"heldout.seed: 0 is also a train group's seed"),
        (
            {**_with("per_surface", True), "heldout": {"surfaces": ["concave"], "starts": ["start2"]}},
            r"heldout.surfaces: 'concave' has no training trials",
        ),
        # gain overrides are gains: control.check_gains_mapping refuses removed fields and negative clips
        (_with("schedule", {"near": {"align_int_keep": 5.0}}), r"schedule.near.align_int_keep: this field was removed"),
        (_with("schedule", {"far": {"int_clip": [-1, 5, 5, 25, 25, 25]}}), r"schedule.far.int_clip: every channel"),
        (_with("schedule", {"near": {"stop_radius": 0}}), r"schedule.near.stop_radius: must be > 0"),
        (_with("schedule", {"near": {"kpp": 1}}), r"schedule.near: unknown gain field 'kpp'"),
        (
            _with("free", {"int_clip": {"channels": ["x"], "transform": "identity", "init": -1}}),
            r"free \(the start gains\).int_clip: every channel must be >= 0",
        ),
        (_with("estimator", {"prefer": ["smoothed", "smoothed"]}), r"estimator.prefer: each estimator at most once"),
        (_with("estimator", {"evidence": "missing.json"}), r"estimator.evidence: .*not found: missing.json"),
        (_with("report", {"perception": ["cnn"]}), r"report.perception: \[oracle\] or \[oracle, cnn\]"),
        (_with("select", "best"), r"select: 'best' is not one of \['last', 'best_heldout'\]"),
    ],
)
def test_bad_specs_name_the_field(d, match):
    with pytest.raises(spec.SpecError, match=match):
        spec.parse_spec(d)


def test_schedule_parses_with_its_blend_coordinates():
    d = {**copy.deepcopy(BASE), "schedule": {"blend_radius_mm": 50}}
    p = params.Parametrization.from_spec(spec.parse_spec(d))
    assert p.scheduled and p.names()[-2:] == ["blend_radius_mm", "blend_width_mm"]


def test_example_specs_parse():
    for f in sorted(EXAMPLES.glob("*.yaml")):
        s = spec.load_spec(f)
        # a zero-step spec evaluates its base_gains on the held-out trials, so it needs no check
        assert (s.steps >= 1 or not s.check.enabled) and params.Parametrization.from_spec(s).d >= 1, f
        assert s.base_gains == "paper" or Path(s.base_gains).is_file(), f


def test_fresh_convex_heldout_draws_are_used_by_no_other_example():
    """cpu_convex_zone70_heldout_new.yaml's claim: its held-out draws are no other example's (train or held out)."""
    fresh = spec.load_spec(EXAMPLES / "cpu_convex_zone70_heldout_new.yaml")
    mine = {g.seed for g in fresh.heldout}
    assert mine
    for f in sorted(EXAMPLES.glob("*.yaml")):
        if f.name == "cpu_convex_zone70_heldout_new.yaml":
            continue
        s = spec.load_spec(f)
        assert mine.isdisjoint({g.seed for g in s.heldout + s.train}), f


def test_example_gains_files_load_and_differ_from_the_paper():
    files = sorted((EXAMPLES / "gains").glob("*.yaml"))
    assert files
    paper = control.Gains.paper().to_dict()
    for f in files:
        g = control.load_gains(f).to_dict()
        assert g != paper, f


def test_transforms_start_at_base_and_respect_bounds():
    d = _with(
        "free",
        {
            "kp": {"channels": ["z"], "transform": "log", "bounds": [0.5, 1.5]},
            "ki": {"channels": ["alpha"], "transform": "softplus"},
            "align_kp": {"transform": "bounded", "bounds": [0.0, 1.0]},
            "kd": {"channels": ["beta"], "transform": "identity", "scale": 0.2, "bounds": [0.0, 2.0]},
        },
    )
    p = params.Parametrization.from_spec(spec.parse_spec(d))
    paper = control.Gains.paper()
    g0 = p.gains_for_set(np.zeros(p.d), 0)
    for f in control.VECTOR_FIELDS + control.SCALAR_FIELDS:
        np.testing.assert_allclose(np.asarray(getattr(g0, f)), np.asarray(getattr(paper, f)), rtol=1e-6, atol=1e-7)
    big = np.asarray(p.project(jnp.full(p.d, 50.0)))
    vals = p.values(big)[0]
    assert vals[0] == pytest.approx(1.5, rel=1e-5)  # log, clipped by the projection
    assert vals[1] > 1.0  # softplus: unbounded above, positive
    assert 0.99 < vals[2] <= 1.0  # bounded: the sigmoid saturates inside
    assert vals[3] == pytest.approx(2.0, rel=1e-5)  # identity, clipped
    small = p.values(np.asarray(p.project(jnp.full(p.d, -50.0))))[0]
    assert small[0] == pytest.approx(0.5, rel=1e-5) and 0 < small[1] < 1e-6 and 0 <= small[2] < 0.01
    assert small[3] == pytest.approx(0.0, abs=1e-6)
    # Differentiable: a tangent in theta moves the gains.
    fn = p.gains_fn()
    _, t = jax.jvp(lambda th: fn(p.arrays(), th, 0), (jnp.zeros(p.d),), (jnp.ones(p.d),))
    assert float(t.kp[2]) == pytest.approx(0.9, rel=1e-5)  # d(g0 e^t)/dt = g0


def test_per_surface_blocks():
    p = params.Parametrization.from_spec(spec.parse_spec(_with("per_surface", True)))
    assert p.sets == ("planar", "convex") and p.d == 6
    th = np.zeros(6)
    th[3] = 0.5  # convex kp.z
    assert float(p.gains_for_set(th, 0).kp[2]) == pytest.approx(0.9)
    assert float(p.gains_for_set(th, 1).kp[2]) == pytest.approx(0.9 * np.exp(0.5), rel=1e-5)
    np.testing.assert_array_equal(p.affects([1, 0]), [[0, 0, 0, 1, 1, 1], [1, 1, 1, 0, 0, 0]])


def test_scheduled_step_blends_and_reduces_to_control_step():
    paper = control.Gains.paper()
    far = paper.replace(align_kp=jnp.array(0.4))
    T_BS = jnp.eye(4)
    T_BT = jnp.eye(4).at[:3, 3].set(jnp.array([0.0, 100.0, 200.0]))
    contact = jnp.array([0, 0, 2.5, 3.0, -2.0, 0])

    @jax.jit
    def run(sg_same, sg):
        s0 = control.init_state()
        _, ref = control.step(paper, s0, T_BS, contact, T_BT)
        _, same = schedule.scheduled_step(sg_same, s0, T_BS, contact, T_BT)
        return (
            ref.matrix,
            same.matrix,
            schedule.blend_weight(sg, control.target_offset(T_BS, T_BT)[0]),
            schedule.blended_gains(sg, 60.0).align_kp,
            schedule.blended_gains(sg, 0.0).align_kp,
        )

    sg = schedule.ScheduledGains(paper, far, jnp.array(60.0), jnp.array(5.0))
    ref, same, lam, mid, near = run(schedule.ScheduledGains.constant(paper), sg)
    np.testing.assert_allclose(np.asarray(ref), np.asarray(same), rtol=1e-6, atol=1e-6)
    assert float(lam) > 0.999  # ~224 mm from the target: the far set
    assert float(mid) == pytest.approx(0.3) and float(near) == pytest.approx(0.2, abs=1e-4)
    assert float(sg.stop_radius) == 20.0


def test_tuned_gains_files_load(tmp_path):
    """The tuner's gains files load with control.load_gains and as a scenario's ``gains: path``."""
    s = spec.parse_spec(_with("per_surface", True))
    p = params.Parametrization.from_spec(s)
    th = np.linspace(-0.3, 0.3, p.d)
    files = tuner.write_gains_files(p, th, tmp_path, s, 3)
    assert files == ["tuned_gains_planar.json", "tuned_gains_convex.json"]
    g = control.load_gains(tmp_path / files[1])
    assert float(g.kp[2]) == pytest.approx(0.9 * np.exp(th[3]), rel=1e-5)
    assert json.loads((tmp_path / files[1]).read_text())["tuning"]["surface"] == "convex"
    sc = scenario.parse_scenario({"object": "blue_square", "surface": "convex", "gains": files[1]}, base_dir=tmp_path)
    assert Path(sc.gains) == tmp_path / files[1]


def test_schedule_file_round_trip(tmp_path):
    sg = schedule.ScheduledGains(
        control.Gains.paper(), control.Gains.paper().replace(align_kp=jnp.array(0.3)), jnp.array(55.0), jnp.array(8.0)
    )
    schedule.save_scheduled_gains(sg, tmp_path / "s.json", {"spec": "x"})
    back = schedule.load_controller(tmp_path / "s.json")
    assert schedule.is_scheduled(back)
    assert float(back.far.align_kp) == pytest.approx(0.3) and float(back.blend_radius) == 55.0
    with pytest.raises(ValueError, match=r"a gain schedule, not one gain set"):
        control.load_gains(tmp_path / "s.json")  # a schedule is not a plain gains file
    with pytest.raises(
        spec.SpecError,
        match=r"base_gains: .*s.json is a gain schedule \(near and far sets\); "
        r"base_gains takes one plain gains file",
    ):
        spec.parse_spec({**_with("free", {"align_kd": True}), "base_gains": str(tmp_path / "s.json")})


def _write(path: Path, d: dict) -> Path:
    path.write_text(yaml.safe_dump(d))
    return path


def test_extends_merges_mappings_and_replaces_lists(tmp_path):
    base = {**copy.deepcopy(BASE), "optimizer": {"learning_rate": 0.2, "clip_norm": 2.0}, "steps": 7}
    _write(tmp_path / "base.yaml", base)
    (tmp_path / "sub").mkdir()
    child = _write(
        tmp_path / "sub" / "child.yaml",
        {
            "extends": "../base.yaml",
            "name": "child",
            "optimizer": {"learning_rate": 0.05},
            "free": {"align_kp": True, "kp": False},
            "heldout": {**BASE["heldout"], "starts": ["start3"]},
        },
    )
    s = spec.load_spec(child)
    assert s.name == "child" and s.steps == 7
    assert s.optimizer.learning_rate == 0.05 and s.optimizer.clip_norm == 2.0  # mapping merged key by key
    assert [name for name, _ in s.heldout[0].starts] == ["start3"]
    names = params.Parametrization.from_spec(s).names()
    # free merged too: align_kp added, kp dropped with false, the base's align_kd kept
    assert any("align_kp" in n for n in names) and any("align_kd" in n for n in names)
    assert not any(n.startswith("kp") for n in names)


def test_extends_keeps_base_gains_relative_to_the_file_that_names_it(tmp_path):
    (tmp_path / "a").mkdir()
    control.save_gains(control.Gains.paper().replace(align_kp=jnp.array(0.33)), tmp_path / "a" / "g.json")
    _write(tmp_path / "a" / "base.yaml", {**copy.deepcopy(BASE), "base_gains": "g.json"})
    child = _write(tmp_path / "child.yaml", {"extends": "a/base.yaml", "name": "c"})
    s = spec.load_spec(child)
    assert Path(s.base_gains) == tmp_path / "a" / "g.json"


def test_extends_resolves_base_gains_from_a_relative_spec_path(tmp_path, monkeypatch):
    """A spec named by a relative path, whose base's base sets a relative base_gains (the examples' layout)."""
    (tmp_path / "ex" / "gains").mkdir(parents=True)
    control.save_gains(control.Gains.paper().replace(align_kp=jnp.array(0.33)), tmp_path / "ex" / "gains" / "g.json")
    _write(tmp_path / "ex" / "base.yaml", {**copy.deepcopy(BASE), "base_gains": "gains/g.json"})
    _write(tmp_path / "ex" / "mid.yaml", {"extends": "base.yaml", "name": "m"})
    _write(tmp_path / "ex" / "top.yaml", {"extends": "mid.yaml", "name": "t"})
    monkeypatch.chdir(tmp_path)
    for name in ("mid", "top"):
        s = spec.load_spec(Path("ex") / f"{name}.yaml")
        assert Path(s.base_gains).resolve() == (tmp_path / "ex" / "gains" / "g.json").resolve(), name
        assert float(s.load_base_gains().align_kp) == pytest.approx(0.33)


def test_top_level_surfaces_replace_every_group(tmp_path):
    s = spec.parse_spec({**copy.deepcopy(BASE), "surfaces": ["concave"]})
    assert {x for g in (*s.train, *s.heldout) for x in g.surfaces} == {"concave"}
    with pytest.raises(spec.SpecError, match=r"surfaces\[0\]: 'bumpy' is not one of \['planar', 'convex', 'concave'\]"):
        spec.parse_spec({**copy.deepcopy(BASE), "surfaces": ["bumpy"]})


@pytest.mark.parametrize(
    "files, match",
    [
        ({"a.yaml": {"extends": "b.yaml"}, "b.yaml": {"extends": "a.yaml"}}, r"extends: a cycle"),
        ({"a.yaml": {"extends": "missing.yaml"}}, r"a.yaml: extends: spec file not found: .*missing.yaml"),
        ({"a.yaml": {"extends": 3}}, r"extends: expected the path of a spec file, got 3"),
    ],
)
def test_bad_extends_name_the_file(tmp_path, files, match):
    for name, d in files.items():
        _write(tmp_path / name, d)
    with pytest.raises(spec.SpecError, match=match):
        spec.load_spec(tmp_path / "a.yaml")
    with pytest.raises(spec.SpecError, match=r"extends: only a spec file"):
        spec.parse_spec({**copy.deepcopy(BASE), "extends": "a.yaml"})


def test_the_alignment_band_can_be_freed():
    """align_int_band, the kept extension, is free-able like Table 1's gains (bounded: it is an angle)."""
    d = _with("free", {"align_int_band": {"transform": "bounded", "bounds": [1.0, 180.0], "init": 15.0}})
    p = params.Parametrization.from_spec(spec.parse_spec(d))
    assert p.d == 1
    g0 = p.gains_for_set(np.asarray(p.theta0()), 0)
    assert float(g0.align_int_band) == pytest.approx(15.0, abs=1e-3)
    big = p.gains_for_set(np.asarray(p.project(jnp.full(p.d, 50.0))), 0)
    assert 179.0 < float(big.align_int_band) <= 180.0  # bounded: never past every move


def test_a_spec_naming_a_removed_extension_is_refused():
    with pytest.raises(spec.SpecError, match=r"free.hold_kp: .*removed"):
        spec.parse_spec(_with("free", {"hold_kp": {"transform": "identity", "scale": 0.1}}))
