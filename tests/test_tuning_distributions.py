"""Tuning specs that draw trials from distributions: starts and targets anywhere on the foam, offset and angle
ranges, generated convex prisms; held-out and report sets new in start, target and object (no MJX compile)."""

import copy
import math

import jax
import numpy as np
import pytest

from mjx_push import control, frames, paper, scenario
from mjx_push.scenes import objects as scene_objects
from mjx_push.scenes import surfaces as scene_surfaces
from mjx_push.tuning import generated, groups, spec

GROUP = {
    "surfaces": ["planar", "convex", "concave"],
    "start_region": {"margin_mm": 100, "bearing_deg": [-90, 90]},
    "target_region": {"margin_mm": 80, "distance_mm": [150, 400]},
    "contact_offset_range_mm": [-12, 12],
    "contact_angle_range_deg": [-10, 10],
}
SPEC = {
    "name": "general",
    "seed": 4,
    "train": {**GROUP, "sample": 60, "objects": ["blue_square", "hexagon"], "generated": {"count": 4}},
    "heldout": {**GROUP, "sample": 30, "generated": {"count": 3}},
    "report_heldout": {**GROUP, "sample": 24, "generated": {"count": 3}},
    "free": {"align_kp": True},
    "check": {"enabled": False},
}
#: The disjointness margin a new set keeps (mm, work (y, z)).
SEP_MM = 10.0


@pytest.fixture(scope="module")
def general():
    return spec.parse_spec(copy.deepcopy(SPEC))


def _yz(cells, which):
    return np.array([(getattr(c, which)[1], getattr(c, which)[2]) for c in cells])


def _min_dist(a, b):
    return np.min(np.hypot(a[:, None, 0] - b[None, :, 0], a[:, None, 1] - b[None, :, 1]), 1)


def test_sampled_starts_and_targets_lie_on_the_foam_apart_by_the_range(general):
    ext = scene_surfaces.surface_extent()
    for part, margin_s, margin_t in (("train", 100, 80), ("heldout", 100, 80), ("report_heldout", 100, 80)):
        cells = general.cells(part)
        assert len(cells) == {"train": 60, "heldout": 30, "report_heldout": 24}[part]
        for c in cells:
            assert scenario.off_foam(c.start, "start") is None and scenario.off_foam(c.target, "target") is None
            assert bool(ext.contains(c.start[1], c.start[2], margin_s)), c.start
            assert bool(ext.contains(c.target[1], c.target[2], margin_t)), c.target
            # the push distance in the base frame's pushing plane, as scenario files measure it
            d = np.asarray(frames.work_point_to_base_np(c.target[:3])) - frames.work_point_to_base_np(c.start[:3])
            assert 150.0 - 0.2 <= float(np.linalg.norm(d[:2])) <= 400.0 + 0.2, c.label()
            assert -12 <= c.placement.offset_mm <= 12 and -10 <= c.placement.angle_deg <= 10


def test_sampled_headings_give_the_drawn_bearing_as_the_controller_measures_it(general):
    """The start heading is set from a drawn target bearing: control.step's own bearing must lie in the range."""
    cells = general.cells("train")[:12]
    step = jax.jit(
        lambda T, Tt: (
            control.step(
                control.Gains.paper(), control.init_state(), T, np.asarray(paper.REFERENCE_CONTACT, np.float32), Tt
            )[1].bearing
        )
    )
    bearings = [
        float(
            step(
                frames.work_pose_to_base_matrix(np.asarray(c.start, np.float32)),
                frames.work_pose_to_base_matrix(np.asarray(c.target, np.float32)),
            )
        )
        for c in cells
    ]
    assert all(-90.5 <= b <= 90.5 for b in bearings), bearings
    assert max(bearings) - min(bearings) > 45  # drawn, not fixed


def test_heldout_and_report_sets_are_new_in_start_target_and_object(general):
    train, ho, rep = (general.cells(p) for p in ("train", "heldout", "report_heldout"))
    for new, older in ((ho, [train]), (rep, [train, ho])):
        for old in older:
            assert _min_dist(_yz(new, "start"), _yz(old, "start")).min() >= SEP_MM
            assert _min_dist(_yz(new, "target"), _yz(old, "target")).min() >= SEP_MM
            assert not {c.object.name for c in new} & {c.object.name for c in old}
            assert not {generated.fingerprint(c.object) for c in new} & {generated.fingerprint(c.object) for c in old}
    assert {c.object.name for c in ho} == {"heldout0_gen0", "heldout0_gen1", "heldout0_gen2"}


def test_objects_and_surfaces_are_balanced_and_the_draws_seeded(general):
    cells = general.cells("train")
    pairs = {}
    for c in cells:
        pairs[(c.object.name, c.surface)] = pairs.get((c.object.name, c.surface), 0) + 1
    assert len(pairs) == 6 * 3 and set(pairs.values()) == {60 // 18, 60 // 18 + 1}
    again = spec.parse_spec(copy.deepcopy(SPEC))
    assert [c.key for c in again.cells("heldout")] == [c.key for c in general.cells("heldout")]
    other = spec.parse_spec({**copy.deepcopy(SPEC), "seed": 5})
    assert _yz(other.cells("train"), "start").tolist() != _yz(cells, "start").tolist()
    assert general.union_scene() and not spec.parse_spec({**copy.deepcopy(SPEC), "one_program": False}).union_scene()


def test_generated_prisms_are_valid_plausible_and_seeded():
    g = generated.GeneratedObjects(count=30, sides=(3, 8))
    objs = generated.generate(g, 7, "t0")
    assert [o.name for o in objs] == [f"t0_gen{k}" for k in range(30)]
    for o in objs:
        (part,) = o.parts
        v = np.asarray(part.vertices_mm)
        assert 3 <= len(v) <= 8
        scene_objects.Prism(part.vertices_mm, 0.0, part.z_max_mm)  # convex, counter-clockwise: it validates
        edges = np.linalg.norm(np.roll(v, -1, 0) - v, axis=1)
        assert edges.min() >= generated.MIN_EDGE_MM - 1e-6
        assert np.max(np.linalg.norm(v, axis=1)) <= 60.0 + 1e-6  # within the circumradius range
        assert np.allclose(scene_objects.polygon_centroid_mm(v), 0.0, atol=1e-2)  # recentred on its area centroid
        assert 40.0 <= part.z_max_mm <= 60.0 and 0.4 <= o.friction <= 0.6
        rho = o.mass_kg / (part.area_mm2 * part.z_max_mm * 1e-6)  # g/cm^3
        assert 0.3 - 1e-3 <= rho <= 0.7 + 1e-3
    assert len({generated.fingerprint(o) for o in objs}) == 30
    assert [generated.fingerprint(o) for o in generated.generate(g, 7, "t0")] == [
        generated.fingerprint(o) for o in objs
    ]
    assert not {generated.fingerprint(o) for o in generated.generate(g, 8, "t0")} & {
        generated.fingerprint(o) for o in objs
    }


def _with(part, **kw):
    d = copy.deepcopy(SPEC)
    d[part] = {**d[part], **kw}
    return d


@pytest.mark.parametrize(
    "d, match",
    [
        (
            _with("heldout", objects=["blue_square"]),
            r"heldout.objects: 'blue_square' is also a training object; a set of new trials",
        ),
        (_with("heldout", start_region=None, starts=[[0, 0, 200, -150, 0, 0]]), None),  # starts drawn from a list
        (_with("train", trials=3), r"train.trials: a sampled group draws `sample` trials"),
        (_with("train", starts=["start1"]), r"train.start_region: give start_region or starts, not both"),
        (
            {**copy.deepcopy(SPEC), "train": {"start_region": {}, "objects": ["blue_square"]}},
            r"train.start_region: only a sampled group draws from distributions; add sample: N",
        ),
        (
            _with("train", target_region={"distance_mm": [10, 300]}),
            r"train.target_region.distance_mm: expected \[lo, hi\] with 40 <= lo",
        ),
        (
            _with("train", start_region={"bearing_deg": [-200, 0]}),
            r"train.start_region.bearing_deg: expected \[lo, hi\]",
        ),
        (_with("train", generated={"count": 2, "sides": [2, 5]}), r"train.generated.sides: expected \[lo, hi\] with 3"),
        (_with("train", generated={"count": 2, "colour": 3}), r"train.generated: unknown key\(s\) \['colour'\]"),
        (
            _with("train", contact_offset_range_mm=[-90, 90]),
            r"train: blue_square cannot be placed at the extremes of its offsets \[-90, 90\] mm",
        ),
        (_with("report_heldout", target_region=None, target=[0, 200, 400, 0, 0, 0]), None),
        (
            {**copy.deepcopy(SPEC), "heldout_new_in": ["start", "colour"]},
            r"heldout_new_in\[1\]: 'colour' is not one of",
        ),
    ],
)
def test_bad_distribution_specs_name_the_field(d, match):
    if match is None:
        spec.parse_spec(d)  # valid
        return
    with pytest.raises(spec.SpecError, match=match):
        spec.parse_spec(d)


def test_a_new_set_near_a_training_start_or_target_is_refused():
    train = spec.parse_spec(copy.deepcopy(SPEC)).cells("train")
    s0 = train[0].start
    d = _with("heldout", start_region=None, starts=[[0, s0[1] + 3, s0[2] - 2, 0, 0, 0]])
    with pytest.raises(
        spec.SpecError,
        match=r"heldout.start: \[0, .*\] is 3.6 mm from a training start; a set of "
        r"new trials keeps heldout_separation_mm \(10 mm\)",
    ):
        spec.parse_spec(d)
    fixed = [0, 200, 400, 0, 0, 0]
    d = copy.deepcopy(SPEC)
    d["train"] = {**d["train"], "target_region": None, "target": fixed}
    d["heldout"] = {**d["heldout"], "target_region": None, "target": fixed}
    with pytest.raises(
        spec.SpecError,
        match=r"heldout.target: \[0, 200, 400, 0, 0, 0\] is 0.0 mm from a training "
        r"target",
    ):
        spec.parse_spec(d)
    d["heldout_new_in"] = ["start", "object"]  # targets may be shared when the spec says so
    assert spec.parse_spec(d).cells("heldout")[0].target == tuple(float(x) for x in fixed)


def test_grid_groups_keep_their_cells_and_seeds():
    """A grid group (no sample:) is the scenario files' grid, drawn as before; its generated-free defaults hold."""
    d = {
        "train": {"starts": ["start1", "start3"], "contact_offset_mm": [-10, 10], "trials": 2},
        "heldout": {"starts": ["start2"]},
        "free": {"align_kd": True},
    }
    s = spec.parse_spec(d)
    cells = s.train_cells()
    assert len(cells) == 8 and {c.object.name for c in cells} == {"blue_square"}
    assert [c.start_name for c in cells[::2]] == ["start1", "start1", "start3", "start3"]
    assert s.train[0].seed == 0 and s.heldout[0].seed == 500 and not s.union_scene()
    assert groups.ScenarioGroup.model_validate({"seed": 1}).objects_for("x")[0].name == "blue_square"


def test_sampled_draws_respect_the_surface_extent_at_a_tight_margin():
    """A margin of 350 mm leaves a 100 mm band in y (the foam spans 800 mm): every start lies in it."""
    d = copy.deepcopy(SPEC)
    d["train"] = {
        **d["train"],
        "start_region": {"margin_mm": 350, "bearing_deg": [0, 0]},
        "target_region": {"margin_mm": 80, "distance_mm": [150, 600]},
    }
    s = spec.parse_spec(d)
    ys = _yz(s.cells("train"), "start")[:, 0]
    ext = scene_surfaces.surface_extent()
    assert np.all(ys >= ext.y_range_w_mm[0] + 350) and np.all(ys <= ext.y_range_w_mm[1] - 350)
    assert math.isclose(float(np.ptp(ys)), 100.0, abs_tol=40.0)
