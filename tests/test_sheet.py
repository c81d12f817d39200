"""The bent foam sheet as a user setting: ``sheet:`` in scenario files and tuning specs, ``--sheet-length`` /
``--sheet-rise`` in ``mjx-push reproduce``; no MJX compile.

The reference for a sheet's geometry is the circular arc written out here from the sagitta formula
(R = (L^2 + s^2) / 2 s over the half-length L), not ``scenes.surfaces``' own code.
"""

import copy
import dataclasses
import math

import numpy as np
import pytest
from conftest import no_randomization

from mjx_push import control, randomize
from mjx_push.placement import Placement
from mjx_push.reproduce import cli as rcli
from mjx_push.reproduce import config as rconfig
from mjx_push.reproduce import explain, stats, units
from mjx_push.reproduce import plan as rplan
from mjx_push.reproduce import run as rrun
from mjx_push.scenario import ScenarioError, Sheet, parse_scenario
from mjx_push.scenes import surfaces
from mjx_push.tuning import spec as tune_spec

#: Tolerance of a start height against the analytic arc (mm): float32 poses of ~1 m.
HEIGHT_TOL_MM = 1e-3


def arc_height_mm(kind: str, z_w: float, length_mm: float, rise_mm: float) -> float:
    """Height above the planar level of a sheet of ``length_mm`` bent to ``rise_mm``, centred on the work area."""
    half = length_mm / 2
    r = (half**2 + rise_mm**2) / (2 * rise_mm)
    d = min(max(z_w - surfaces.WORK_AREA_CENTRE_YZ_MM[1], -half), half)
    convex = math.sqrt(r * r - d * d) - (r - rise_mm)
    return convex if kind == "convex" else rise_mm - convex


def test_default_sheet_is_the_builtin_surfaces():
    assert Sheet().surfaces() == surfaces.BUILTIN_SURFACES
    assert Sheet().length_mm == 2 * surfaces.DEFAULT_HALF_SPAN_MM and Sheet().is_default


@pytest.mark.parametrize("kind", ["convex", "concave"])
@pytest.mark.parametrize("length, rise", [(500.0, 45.0), (900.0, 30.0)])
def test_bent_surfaces_follow_the_arc(kind, length, rise):
    s = surfaces.bent_surfaces(length, rise)[kind]
    for z in (-150.0, 0.0, 137.0, 200.0, 400.0, 590.0):
        assert float(surfaces.height_mm(s, 50.0, z)) == pytest.approx(arc_height_mm(kind, z, length, rise), abs=1e-9)
    assert float(surfaces.height_mm(surfaces.bent_surfaces(length, rise)["planar"], 0.0, 300.0)) == 0.0


@pytest.mark.parametrize(
    "length, rise, match",
    [
        (700, 0, r"rise_mm: must be in \(0, 45\]"),
        (700, 46, r"rise_mm: must be in \(0, 45\]"),
        (80, 45, r"sheet_length_mm: must exceed twice rise_mm \(90 mm\)"),
        (200, 45, r"sheet_length_mm: a 200 mm sheet rising 45 mm ends 48\.5 deg steep.*at least 217 mm"),
    ],
)
def test_bent_surfaces_reject_bad_sheets(length, rise, match):
    with pytest.raises(ValueError, match=match):
        surfaces.bent_surfaces(length, rise)


@pytest.mark.parametrize(
    "sheet, match",
    [
        ({"length_mm": 200}, r"sheet.length_mm: a 200 mm sheet rising 45 mm ends"),
        ({"rise_mm": 60}, r"sheet.rise_mm: must be in \(0, 45\]"),
        ({"length_mm": -1}, r"sheet.length_mm: must be in \(0, 10000\]"),
        ({"length_mm": "long"}, r"sheet.length_mm: expected a number"),
        ({"width_mm": 300}, r"sheet: unknown key\(s\) \['width_mm'\]; allowed: \['length_mm', 'rise_mm'\]"),
        ([800], r"sheet: expected a mapping"),
    ],
)
def test_scenario_sheet_errors_name_the_field(sheet, match):
    with pytest.raises(ScenarioError, match=match):
        parse_scenario({"object": "blue_square", "surface": "convex", "sheet": sheet})


@pytest.mark.parametrize("kind", ["convex", "concave"])
def test_scenario_sheet_sets_the_start_height_and_heightfield(blue_scene, kind):
    start = [0.0, 0.0, 0.0, 0, 0, 0]
    sc = parse_scenario(
        {
            "object": "blue_square",
            "surface": kind,
            "start": start,
            "sheet": {"length_mm": 900},
            "contact_offset_mm": 0,
            "trials": 1,
        }
    )
    assert sc.sheet == Sheet(length_mm=900.0) and sc.surface_spec.half_span_mm == 450.0
    default = parse_scenario({"object": "blue_square", "surface": kind, "start": start, "trials": 1})
    rand = no_randomization()
    p = randomize.draw_params(blue_scene, sc.trial_specs(), control.Gains.paper(), rand, 0)
    p0 = randomize.draw_params(blue_scene, default.trial_specs(), control.Gains.paper(), rand, 0)
    for params, length in ((p, 900.0), (p0, Sheet().length_mm)):
        T_w = randomize.start_matrix(start, "planar")  # the same start on the flat sheet
        rise = np.asarray(params.T_start[0])[:3, 3] - T_w[:3, 3]
        assert np.linalg.norm(rise) == pytest.approx(arc_height_mm(kind, 0.0, length, 45.0), abs=HEIGHT_TOL_MM)
    np.testing.assert_allclose(p.hfield_data[0], surfaces.hfield_data(surfaces.bent_surfaces(900.0)[kind]), atol=1e-7)
    assert not np.allclose(p.hfield_data[0], p0.hfield_data[0]), "another sheet is another heightfield"


def test_draw_params_maps_kind_names_through_surfaces(blue_scene):
    spec = randomize.TrialSpec(
        "convex", (0.0, 0.0, 100.0, 0, 0, 0), (0, 200, 400, 0, 0, 0), Placement("face", 0.0, 0.0)
    )
    rand = no_randomization()
    bent = surfaces.bent_surfaces(1000.0, 40.0)
    by_name = randomize.draw_params(blue_scene, [spec], control.Gains.paper(), rand, 0, surfaces=bent)
    by_spec = randomize.draw_params(
        blue_scene, [dataclasses.replace(spec, surface=bent["convex"])], control.Gains.paper(), rand, 0
    )
    np.testing.assert_array_equal(by_name.T_start, by_spec.T_start)
    np.testing.assert_array_equal(by_name.object_qpos, by_spec.object_qpos)


TUNE = {
    "name": "t",
    "train": {"objects": ["blue_square"], "surfaces": ["convex"], "starts": ["start1"], "trials": 1},
    "heldout": {"objects": ["blue_square"], "surfaces": ["convex"], "starts": ["start2"], "trials": 1},
    "free": {"align_kd": True},
}


def test_tuning_spec_sheet():
    assert tune_spec.parse_spec(copy.deepcopy(TUNE)).sheet == Sheet()
    s = tune_spec.parse_spec({**copy.deepcopy(TUNE), "sheet": {"length_mm": 800, "rise_mm": 40}})
    assert s.sheet == Sheet(length_mm=800.0, rise_mm=40.0)
    with pytest.raises(tune_spec.SpecError, match=r"sheet.rise_mm: must be in \(0, 45\]"):
        tune_spec.parse_spec({**copy.deepcopy(TUNE), "sheet": {"rise_mm": 50}})
    with pytest.raises(tune_spec.SpecError, match=r"sheet: unknown key\(s\) \['span'\]"):
        tune_spec.parse_spec({**copy.deepcopy(TUNE), "sheet": {"span": 50}})


def test_tuning_problem_draws_on_the_spec_sheet():
    from mjx_push.tuning import mjx_problem

    s = tune_spec.parse_spec({**copy.deepcopy(TUNE), "sheet": {"length_mm": 800}})
    pr = mjx_problem.MJXProblem(s, log=lambda m: None)
    want = surfaces.hfield_data(surfaces.bent_surfaces(800.0)["convex"])
    hf = np.concatenate([np.asarray(p.hfield_data) for p in pr.pool if p is not None])
    np.testing.assert_allclose(hf, np.broadcast_to(want, hf.shape), atol=1e-7)


def _repro_cfg(tmp_path, *argv):
    return rcli.config_from_args(
        rcli.build_parser().parse_args(
            [
                "--out",
                str(tmp_path / "out"),
                "--quick",
                "--experiment",
                "2",
                "--objects",
                "blue_square",
                "--surfaces",
                "convex",
                "--trials",
                "1",
                *argv,
            ]
        )
    )


def test_reproduce_sheet_options(tmp_path, capsys):
    cfg = _repro_cfg(tmp_path, "--sheet-length", "800", "--sheet-rise", "40")
    assert cfg.sheet == Sheet(length_mm=800.0, rise_mm=40.0)
    (plan,) = rplan.plan_units(cfg)
    (task,) = rplan.setup_tasks(plan, cfg.seed, cfg)
    p = rplan.draw_task(task)
    want = surfaces.hfield_data(surfaces.bent_surfaces(800.0, 40.0)["convex"])
    np.testing.assert_allclose(np.asarray(p.hfield_data), np.broadcast_to(want, p.hfield_data.shape), atol=1e-7)
    cols = rplan.trial_columns(plan, "oracle", cfg.sheet)
    assert set(cols["sheet_length_mm"]) == {800.0} and set(cols["sheet_rise_mm"]) == {40.0}
    with pytest.raises(SystemExit) as e:
        rcli.main(["--out", str(tmp_path / "o2"), "--sheet-length", "80"])
    assert e.value.code == 2
    assert "sheet.length_mm: must exceed twice rise_mm" in capsys.readouterr().err


def test_reproduce_refuses_to_mix_sheets_in_one_folder(tmp_path):
    cfg = _repro_cfg(tmp_path, "--sheet-length", "800")
    (plan,) = rplan.plan_units(cfg)
    cols = rplan.trial_columns(plan, "oracle", cfg.sheet)
    cols.update(status=np.zeros(len(plan), np.int64), y_targ_mm=np.ones(len(plan)))
    meta = {
        "experiment": plan.experiment,
        "object": plan.object,
        "perception": "oracle",
        "sheet": cfg.sheet.model_dump(),
    }
    cfg.raw_dir.mkdir(parents=True)
    units.save_unit(cfg.raw_dir / "u.npz", units.Unit(meta, cols, {}))
    rrun.check_sheet(cfg)  # the same sheet: fine
    with pytest.raises(
        rconfig.ReproduceError,
        match=r"sheet: .* holds results on a sheet of 800 mm rising 45 mm "
        r".*asks for 700 mm rising 45 mm; pass --fresh",
    ):
        rrun.check_sheet(_repro_cfg(tmp_path))
    t = stats.concat_trials(units.load_units(cfg.raw_dir))
    assert explain.surface_of(t, t["surface"] == "convex", "convex") == surfaces.bent_surfaces(800.0)["convex"]
    note = explain.surface_note(t, "convex")
    assert note.startswith("The surface is a 800 mm sheet") and "set by --sheet-length" in note
    _, details = explain.explain(stats.summarize(t), t, 300, "exp2 convex")
    r, d = (400.0**2 + 45.0**2) / 90.0, 400.0 - surfaces.WORK_AREA_CENTRE_YZ_MM[1]  # the arc under the target z 400
    slope = math.degrees(math.atan(d / math.sqrt(r * r - d * d)))
    want = f"Surface: a 800 mm sheet (length set by --sheet-length) bent to a 45 mm rise, {slope:.1f} deg steep"
    assert any(d.startswith(want) for d in details), details
