"""The engine: every trial of every command, the tuner and the benchmarks runs through it.

    from mjx_push import engine, randomize
    scene = engine.build_scene("blue_square")
    params = randomize.draw_params(scene, specs, gains, randomization, seed)
    out = engine.run_trials(scene, params, cfg, engine.RunOptions(perception="oracle"))
    out.results["status"], out.records["distance_mm"], out.stats

It owns the choice of fixed batches or a refilling pool and their width for the device (:mod:`.layout`), the
compiled programs and their caches (:mod:`.programs`, :mod:`.store`, :mod:`.cache`), sharding over local
devices (:mod:`.sharding`) and the CNN in the loop. The names below load on first use, so that importing
:mod:`.cache` (which must run before JAX compiles anything) does not import JAX.
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    "RunOptions": "options",
    "Results": "run",
    "Program": "run",
    "prepare": "run",
    "run_trials": "run",
    "choose_layout": "run",
    "Scene": "scene",
    "UnionScene": "scene",
    "build_scene": "scene",
    "build_union_scene": "scene",
    "with_variant": "scene",
}


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(importlib.import_module(f"{__name__}.{_EXPORTS[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = sorted(_EXPORTS)
