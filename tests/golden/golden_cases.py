"""The golden trials: what they are and how the current code runs them (the one place to update the call)."""

from __future__ import annotations

import numpy as np

from mjx_push import control, engine, experiments, randomize, trial
from mjx_push.placement import Placement
from mjx_push.scenario import Randomization
from mjx_push.scenes import catalog

MAX_MOVES = 60
#: Near targets, so that most golden trials reach theirs inside MAX_MOVES.
_T = (0.0, 40.0, 160.0, 0.0, 0.0, 0.0)
_S = experiments.STARTS_W

#: name -> (object, [(surface, start, placement mode, offset, angle)], seed)
CASES = {
    "blue_square_planar": (
        "blue_square",
        [("planar", "start1", "face", o, a) for o, a in ((-20.0, 0.0), (0.0, 20.0), (15.0, -20.0))],
        3,
    ),
    "hexagon_convex": (
        "hexagon",
        [("convex", "start2", "corner", 0.0, 0.0), ("concave", "start3", "corner", 5.0, 0.0)],
        7,
    ),
    "mustard_bottle_planar": ("mustard_bottle", [("planar", "start2", "yaw", 0.0, 40.0)], 11),
}


def specs_of(name: str):
    obj, rows, seed = CASES[name]
    specs = [randomize.TrialSpec(s, _S[st], _T, Placement(m, o, a)) for s, st, m, o, a in rows]
    return obj, specs, seed


def run_case(name: str, layout: str = "batch") -> dict:
    """The case's per-trial status, moves, y_targ and final work-frame sensor and object poses (float32 bits)."""
    obj, specs, seed = specs_of(name)
    scene = engine.build_scene(catalog.get_object(obj))
    params = randomize.draw_params(scene, specs, control.Gains.paper(), Randomization(), seed)
    cfg = trial.TrialConfig(max_moves=MAX_MOVES)
    res = engine.run_trials(scene, params, cfg, engine.RunOptions(layout=layout, progress=False)).results
    return {k: np.asarray(res[k]) for k in ("status", "moves", "y_targ_mm", "distance_mm", "T_sensor_w", "T_object_w")}
