"""The Python API: build a scenario in code, run its trials, get arrays and statuses back.

    import mjx_push

    sc = mjx_push.make_scenario(object="hexagon", surface="convex", start=[0, 0, 200, -150, 0, 0],
                                target=[0, 200, 400, 0, 0, 0], contact_offset_mm=[-10, 0, 10], trials=4, seed=1)
    out = mjx_push.run(sc)                     # every trial through the engine
    out.results["status"], out.status_names   # (12,) ints and names
    out.results["y_targ_mm"], out.records["distance_mm"]   # per trial, per trial x move
    out.summary()                              # mean and sd of y_targ over reached trials, success rate

``load(name)`` gives a built-in scenario by name (``scenarios()`` lists them: the files of ``scenes/examples``),
``make_scenario(**fields)`` one of your own with the same fields and checks as a
scenario file, and ``run`` accepts ``gains=`` (a ``control.Gains`` or ``schedule.ScheduledGains``) to try a
controller without writing a gains file.
"""

from __future__ import annotations

from pathlib import Path

from mjx_push import engine, randomize, scenes, validation
from mjx_push.engine.options import RunOptions
from mjx_push.scenario import Scenario, ScenarioError, load_scenario


def _examples_dir() -> Path:
    """The example scenario files (package data of ``mjx_push.scenes``)."""
    return Path(scenes.__file__).resolve().parent / "examples"


def scenarios() -> list[str]:
    """The names :func:`load` knows."""
    return sorted(p.stem for p in _examples_dir().glob("*.yaml"))


def load(name: str, **changes) -> Scenario:
    """A built-in scenario by name (:func:`scenarios`), with any field changed (``trials=2``, ``seed=3``...)."""
    path = _examples_dir() / f"{name}.yaml"
    if not path.is_file():
        raise ScenarioError(f"scenario: {name!r} is not a built-in scenario; known: {scenarios()}")
    sc = load_scenario(path)
    return sc.replace(**changes) if changes else sc


def make_scenario(**fields) -> Scenario:
    """A scenario from keyword fields, checked as a scenario file is (``ScenarioError`` naming the field)."""
    try:
        return Scenario(**fields)
    except validation.ValidationError as e:
        raise ScenarioError(validation.describe(e, model=Scenario, root="scenario")) from None


def run(
    scenario: Scenario, gains=None, options: RunOptions | None = None, trial_overrides: dict | None = None
) -> engine.Results:
    """Every trial of ``scenario`` through the engine.

    ``gains``: a controller to run instead of the scenario's ``gains`` (a ``control.Gains`` or a
    ``schedule.ScheduledGains``); ``options``: the engine's (layout, progress; the perception is the
    scenario's); ``trial_overrides``: ``trial.TrialConfig`` fields (e.g. ``lost_contact_moves``).
    """
    scene = engine.build_scene(scenario.object, scenario.physics)
    controller = scenario.controller() if gains is None else gains
    params = randomize.draw_params(scene, scenario.trial_specs(), controller, scenario.randomization, scenario.seed)
    cfg = scenario.trial_config(**(trial_overrides or {}))
    opts = (options or RunOptions(progress=False)).replace(perception=scenario.perception, desc=scenario.name)
    return engine.run_trials(scene, params, cfg, opts)
