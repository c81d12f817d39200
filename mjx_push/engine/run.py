"""Running trials: :func:`prepare` compiles a scene's program for a layout, :meth:`Program.run` runs trials
through it, and :func:`run_trials` does both. Every command and benchmark runs its trials here.

A program compiled ahead of time goes through the program store (:mod:`mjx_push.engine.store`) on an
accelerator: a warm run loads it instead of tracing it. A loaded program is checked against a fresh trace in
the background; results of one that fails the check are thrown away, and the program is compiled again and the
trials rerun, so a stale store never changes a result.
"""

from __future__ import annotations

import dataclasses
import time

import jax
import numpy as np

from mjx_push import results as results_mod
from mjx_push import trial
from mjx_push.engine import batch, layout, programs, store
from mjx_push.engine import pool as pool_mod
from mjx_push.engine.options import RunOptions


@dataclasses.dataclass
class Results:
    """What a run gives: per-trial ``results`` (``trial.TrialResult`` fields), per-move ``records``
    (``trial.MoveRecord`` fields, ``(trials, max_moves, ...)``; empty without ``keep_records``) and ``stats``
    (the layout, where the program came from, seconds to compile and run, and a pool's statistics)."""

    results: dict
    records: dict
    stats: dict

    @property
    def n(self) -> int:
        return int(len(self.results["status"]))

    @property
    def status_names(self) -> list[str]:
        return [trial.STATUS_NAMES[int(s)] for s in self.results["status"]]

    def summary(self) -> dict:
        """Mean and sd of y_targ over reached trials, success rate and counts by status."""
        return results_mod.summarize(self.results)


def _shapes(params, rows: int):
    """``params``' leaves as shapes of ``rows`` trials (what a program compiles for)."""
    return jax.tree.map(lambda x: jax.ShapeDtypeStruct((rows,) + tuple(np.shape(x)[1:]), np.asarray(x).dtype
                                                       if not hasattr(x, "dtype") else x.dtype), params)


@dataclasses.dataclass
class Program:
    """One scene's program for one layout, compiled; :meth:`run` runs trials of the shapes it was made for."""

    scene: object
    cfg: trial.TrialConfig
    options: RunOptions
    layout: layout.Layout
    n: int
    compiled: object  # an AOT-compiled batch function or pool.CompiledPool; the jitted function when sharding
    entries: tuple  # the store's Program of each compiled part (empty where the store is not used)
    extra: object
    compile_s: float | None  # None: compiled on the first run (its time is in the run's)
    shard: bool = False

    @property
    def source(self) -> str:
        """``stored`` when every part came from the program store, else ``compiled``."""
        return "stored" if self.entries and all(e.source == "stored" for e in self.entries) else "compiled"

    def run(self, params: trial.TrialParams, desc: str | None = None) -> Results:
        """Run ``params`` (``n`` trials); a stored program that fails its check is recompiled and rerun."""
        n = int(np.shape(params.T_start)[0])
        if n != self.n:
            raise ValueError(f"params: {n} trials, but the program was prepared for {self.n}")
        t0 = time.perf_counter()
        res, rec, pool_stats = self._run_once(params, desc)
        rerun = not all([e.confirmed() for e in self.entries])
        if rerun:
            fresh = prepare(self.scene, self.cfg, params, self.options, ahead=True, use_store=False)
            self.compiled, self.entries, self.compile_s = fresh.compiled, (), fresh.compile_s
            res, rec, pool_stats = self._run_once(params, desc)
        stats = {"layout": self.layout.kind, "width": self.layout.width, "program": self.source,
                 "compile_s": None if self.compile_s is None else round(self.compile_s, 3), "run_s": round(time.perf_counter() - t0, 3),
                 "rerun_stale_program": rerun, "pool": pool_stats,
                 "check_s": sum(e.check_seconds or 0.0 for e in self.entries) or None}
        return Results(res, rec if self.options.keep_records else {}, stats)

    def _run_once(self, params, desc):
        o, s = self.options, self.scene
        label = desc or o.desc
        if self.layout.pooled:
            res, rec, st = pool_mod.run(self.compiled, s.mjx_model, s.prisms, params, self.extra,
                                        progress=o.progress, desc=label)
            return res, rec, st
        res, rec = batch.run_chunks(self.compiled, s.mjx_model, s.prisms, batch.padded(params, self.layout.width),
                                    self.layout.width, self.n, self.extra, o.progress, label, shard=self.shard)
        return res, rec, None


def choose_layout(n: int, options: RunOptions) -> layout.Layout:
    """The layout :func:`prepare` uses for ``n`` trials on this process's devices."""
    backend = jax.default_backend()
    cfg = programs.cnn_config() if options.perception == "cnn" else None
    cap = layout.max_width(backend, options.perception, cfg)
    return layout.choose(n, options, backend, cap, jax.local_device_count())


def prepare(scene, cfg: trial.TrialConfig, params, options: RunOptions = RunOptions(), ahead: bool = False,
            use_store: bool | None = None) -> Program:
    """``scene``'s program for ``params``' shapes (a ``TrialParams`` of NumPy/JAX arrays or shapes).

    The program is compiled now where the program store is on (an accelerator) or with ``ahead`` (callers
    compile the next scene's program in a thread while another runs); else on its first run, through jit's own
    cache, so that repeated runs of one shape in a process compile once.
    """
    t0 = time.perf_counter()
    n = int(np.shape(params.T_start)[0])
    lay = choose_layout(n, options)
    extra = programs.extra_for(options.perception)
    use_store = options.store if use_store is None else use_store
    aot = ahead or (use_store and store.store_dir() is not None)
    if lay.pooled:
        p = programs.trial_pool(scene.static, cfg, options.perception, lay.width, options.chunk_moves,
                                options.keep_records)
        if not aot:
            return Program(scene, cfg, options, lay, n, p, (), extra, None)
        compiled = p.compile(scene.mjx_model, scene.prisms, _shapes(params, n), extra, store=use_store)
        return Program(scene, cfg, options, lay, n, compiled, compiled.programs, extra, time.perf_counter() - t0)
    fn = programs.batch_fn(scene.static, cfg, options.perception)
    shard = jax.local_device_count() > 1  # sharded over the devices by jit, compiled on first call
    if shard or not aot:
        return Program(scene, cfg, options, lay, n, fn, (), extra, None, shard=shard)
    args = (scene.mjx_model, scene.prisms, _shapes(params, lay.width), extra)
    key = (scene.static, cfg, options.perception)
    entry = store.load_or_compile("mjx_push.engine.batch", key, args, lambda: fn.lower(*args), use_store=use_store)
    entry.start_check()
    return Program(scene, cfg, options, lay, n, entry.compiled, (entry,), extra, time.perf_counter() - t0)


def run_trials(scene, params: trial.TrialParams, cfg: trial.TrialConfig | None = None,
               options: RunOptions = RunOptions()) -> Results:
    """Run every trial of ``params`` in ``scene``: the one entry point for running trials.

    ``scene``: :func:`mjx_push.engine.build_scene` or ``build_union_scene``; ``params``: the trials' inputs
    (:func:`mjx_push.randomize.draw_params`); ``cfg``: the trial's static settings (default
    ``trial.TrialConfig()``); ``options``: perception, layout and outputs (:class:`RunOptions`).
    """
    cfg = trial.TrialConfig() if cfg is None else cfg
    return prepare(scene, cfg, params, options).run(params)
