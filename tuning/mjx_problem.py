"""The tuning problem on MJX: a spec's trials, placed once, scored by the tuner's compiled programs.

Each object has its own scene and program, or (``one_program``, the default when objects are generated) every
object shares one union scene (:func:`mjx_push.engine.build_union_scene`): one compiled program, each trial's
object given by its variant. Calls are padded to ``chunk`` (``jvp_chunk``) trials, so nothing recompiles, and
compiled programs are cached across problems with the same scene and trial configuration
(:mod:`mjx_push.tuning.programs`). The report's runs with the tactile CNN in the loop go through the engine
(:func:`mjx_push.engine.run_trials`).
"""

from __future__ import annotations

import dataclasses
import functools
import time

import jax
import jax.numpy as jnp
import numpy as np

from mjx_push import contact, engine, mjx_adapter, randomize, trial
from mjx_push.engine import pool as trial_pool
from mjx_push.engine.options import RunOptions
from mjx_push.scenes import objects as scene_objects

from . import generated as generated_mod
from . import loss as loss_mod
from . import params as params_mod
from . import programs
from .errors import TuneError
from .groups import LABELS, PARTS
from .problem import Eval, Problem, Rows


@dataclasses.dataclass(frozen=True)
class ObjectDraw:
    """What :func:`mjx_push.randomize.draw_params` reads of a scene: the object and its contact prisms."""

    object: scene_objects.ObjectSpec
    prisms: contact.PrismSet


@functools.lru_cache(maxsize=16)
def _scene(obj, physics, x64: bool):
    del x64  # the MJX model's dtype follows jax_enable_x64 at build time
    return engine.build_scene(obj, physics)


@functools.lru_cache(maxsize=4)
def _union_scene(objs: tuple, physics, x64: bool):
    del x64
    return engine.build_union_scene(list(objs), physics)


def _seed(*parts) -> int:
    return int(np.random.SeedSequence([int(p) for p in parts]).generate_state(1)[0] % (2**31 - 1))


def _cast(x, dtype):
    return x.astype(dtype) if jnp.issubdtype(x.dtype, jnp.floating) else x


class MJXProblem(Problem):
    """The training, held-out and report trials of a :class:`~mjx_push.tuning.spec.TuneSpec`, on MJX."""

    def __init__(self, spec, log=print):
        t0 = time.perf_counter()
        self.spec = spec
        self.seed = spec.seed
        self.param = params_mod.Parametrization.from_spec(spec)
        self.weights = loss_mod.weights(spec.loss)
        self.x64 = bool(jax.config.jax_enable_x64)
        if spec.precision == "float64" and not self.x64:
            raise RuntimeError("precision float64 needs jax_enable_x64 (run the job inside jax.enable_x64(True))")
        self.dtype = jnp.float64 if self.x64 else jnp.float32
        self.cfg = dataclasses.replace(trial.TrialConfig(), max_moves=spec.max_moves)
        self.chunk, self.jvp_chunk = spec.chunk, spec.jvp_chunk
        self.primal_via_jvp, self.pool_slots = spec.primal_via_jvp, spec.pool_slots
        #: Derivatives trace through mjx_adapter (finite on either cone), which needs the MJX it was written for.
        self.has_jvp = self.has_vjp = mjx_adapter.supported()
        self.checkpoint_steps = False  # reverse mode: also rematerialise each physics step (less memory)
        self.objects = spec.objects()
        self.union = spec.union_scene()
        if self.union:
            self.scenes = [_union_scene(tuple(self.objects), spec.physics, self.x64)]
        else:
            self.scenes = [_scene(o, spec.physics, self.x64) for o in self.objects]
        self.lp = loss_mod.LossParams.from_spec(spec.loss, self.dtype)
        self.arrays = self.param.arrays(self.dtype)
        self._place(spec)
        gfn = self.param.gains_fn()
        self._gains_rows = jax.jit(jax.vmap(gfn, in_axes=(None, 0, 0)))
        self._gains_rows_jvp = jax.jit(
            jax.vmap(lambda a, th, t, s: jax.jvp(lambda x: gfn(a, x, s), (th,), (t,)), in_axes=(None, 0, 0, 0))
        )
        self._gains_rows_vjp = jax.jit(
            jax.vmap(lambda a, th, s, ct: jax.vjp(lambda x: gfn(a, x, s), th)[1](ct)[0], in_axes=(None, 0, 0, 0))
        )
        self.setup_s = time.perf_counter() - t0
        scenes_text = "one union scene" if self.union else f"{len(self.scenes)} scene(s)"
        log(
            f"pool: {len(self.train_ids)} train + {len(self.heldout_ids)} held-out + {len(self.report_ids)} report "
            f"trials of {len(self.objects)} object(s) ({scenes_text}) placed in {self.setup_s:.1f} s; theta has "
            f"{self.param.d} coordinates"
        )

    # --- set-up -------------------------------------------------------------------------------------------

    def _scene_index(self, name: str) -> int:
        return 0 if self.union else [o.name for o in self.objects].index(name)

    def _draw(self, obj, cells, g, oi_g: int, base):
        """One group's trials of ``obj``, drawn and (in a union scene) given the object's variant."""
        si = self._scene_index(obj.name)
        scene = self.scenes[si]
        drawer = ObjectDraw(obj, contact.prism_set(obj.parts)) if self.union else scene
        specs = [randomize.TrialSpec(c.surface, c.start, c.target, c.placement) for c in cells]
        p = randomize.draw_params(
            drawer, specs, base, g.randomization, _seed(g.seed, oi_g), surfaces=self.spec.sheet.surfaces()
        )
        return si, engine.with_variant(p, scene, obj.name) if self.union else p

    def _place(self, spec) -> None:
        """Draw every trial's inputs: per group and object, into one pool per scene."""
        base = spec.load_base_gains(self.dtype)
        cells, split, scene_of, local, keys = [], [], [], [], []
        pools = [[] for _ in self.scenes]
        counts = [0] * len(self.scenes)
        for part in PARTS:
            for gi, (g, gcells) in enumerate(zip(spec.groups()[part], spec.parts[part], strict=True)):
                for oi_g, obj in enumerate(g.objects_for(f"{LABELS[part]}{gi}")):
                    mine = [c for c in gcells if c.object.name == obj.name]
                    if not mine:
                        continue
                    try:
                        si, p = self._draw(obj, mine, g, oi_g, base)
                    except ValueError as e:
                        raise TuneError(f"{part}: placing {obj.name}: {e}") from None
                    pools[si].append(p)
                    keys.append(np.asarray(p.key, np.uint32).reshape(len(mine), -1)[:, :2])
                    cells += mine
                    split += [part] * len(mine)
                    scene_of += [si] * len(mine)
                    local += list(range(counts[si], counts[si] + len(mine)))
                    counts[si] += len(mine)
        self.pool = [
            jax.tree.map(lambda x: _cast(x, self.dtype), jax.tree.map(lambda *xs: jnp.concatenate(xs), *ps))
            if ps
            else None
            for ps in pools
        ]
        self.cells, self.split = cells, np.array(split)
        self.obj_of, self.local = np.array(scene_of), np.array(local)
        self.pool_keys = np.concatenate(keys).astype(np.uint32)
        if self.param.sets == ("all",):
            self.pool_set_idx = np.zeros(len(cells), np.int32)
        else:
            self.pool_set_idx = np.array([self.param.set_index(c.surface) for c in cells], np.int32)
        self.train_ids = np.nonzero(self.split == "train")[0]
        self.heldout_ids = np.nonzero(self.split == "heldout")[0]
        self.report_ids = np.nonzero(self.split == "report_heldout")[0]
        self.fns = [
            programs.compiled_fns(s.static, self.cfg, self.param.scheduled, self.x64, spec.fast_compile)
            for s in self.scenes
        ]

    # --- evaluation ---------------------------------------------------------------------------------------

    def _chunks(self, gains_rows, rows: Rows, tangents, C: int):
        """``(row indices, params, tangents)`` of each padded chunk of ``rows``, scene by scene."""
        for si in range(len(self.scenes)):
            sel = np.nonzero(self.obj_of[rows.trial] == si)[0]
            for s0 in range(0, len(sel), C):
                part = sel[s0 : s0 + C]
                pad = np.concatenate([part, np.full(C - len(part), part[-1])])
                idx = self.local[rows.trial[pad]]
                p = jax.tree.map(lambda x, i=idx: x[i], self.pool[si])
                g = jax.tree.map(lambda x, i=pad: x[i], gains_rows)
                p = p.replace(gains=g, key=jnp.asarray(rows.key[pad], jnp.uint32))
                gt = None if tangents is None else jax.tree.map(lambda x, i=pad: x[i], tangents)
                yield si, part, p, gt

    def _run(self, gains_rows, rows: Rows, tangents=None, smoothing=None, reverse: bool = False):
        """Score ``rows`` with per-row gains: chunked calls, one compiled fn per scene. With ``tangents`` also the
        components' tangents ``(N, K)``; with ``reverse`` each row's dloss/dgains (a gains pytree of rows)."""
        want_tangents = tangents is not None
        if not want_tangents and not reverse and self.primal_via_jvp:
            tangents = jax.tree.map(jnp.zeros_like, gains_rows)
        C = self.chunk if (tangents is None and not reverse) else self.jvp_chunk
        pending = [
            (part, self._call(si, p, gt, smoothing, reverse))
            for si, part, p, gt in self._chunks(gains_rows, rows, tangents, C)
        ]
        N, K = rows.n, len(loss_mod.COMPONENTS)
        comps = np.zeros((N, K))
        met = {k: np.zeros(N, np.float64) for k in programs.METRICS}
        deriv = None
        if reverse:
            deriv = jax.tree.map(lambda x: np.zeros((N,) + np.shape(x)[1:]), gains_rows)
        elif tangents is not None:
            deriv = np.zeros((N, K))
        for part, res in pending:
            n = len(part)
            comps[part] = np.asarray(res[0], np.float64)[:n]
            for k in met:
                met[k][part] = np.asarray(res[1][k], np.float64)[:n]
            if reverse:
                for out, r in zip(jax.tree.leaves(deriv), jax.tree.leaves(res[2]), strict=True):
                    out[part] = np.asarray(r, np.float64)[:n]
            elif tangents is not None:
                deriv[part] = np.asarray(res[2], np.float64)[:n]
        met["status"] = met["status"].astype(int)
        met["moves"] = met["moves"].astype(int)
        ev = Eval(comps, comps @ self.weights, met)
        return (ev, deriv) if (want_tangents or reverse) else ev

    def _call(self, si: int, p: trial.TrialParams, gt, smoothing, reverse: bool):
        """One chunk through scene ``si``'s compiled function of the right kind."""
        scene, spec = self.scenes[si], self.spec
        if reverse:
            fn = programs.reverse_fn(
                scene.static,
                self.cfg,
                self.param.scheduled,
                self.x64,
                spec.fast_compile,
                smoothing,
                self.checkpoint_steps,
            )
            return fn(scene.mjx_model, scene.prisms, p, self.lp, jnp.asarray(self.weights, self.dtype))
        if gt is None:
            return (
                self._run_pool(si, p) if self.pool_slots else self.fns[si][0](scene.mjx_model, scene.prisms, p, self.lp)
            )
        fns = (
            self.fns[si]
            if smoothing is None
            else programs.compiled_fns(
                scene.static, self.cfg, self.param.scheduled, self.x64, spec.fast_compile, smoothing
            )
        )
        return fns[1](scene.mjx_model, scene.prisms, p, gt, self.lp)

    def _run_pool(self, si: int, p: trial.TrialParams):
        """One chunk's plain objective through the trial pool: ``(components, metrics)`` like the batch's."""
        scene = self.scenes[si]
        # the spec keeps pool_slots <= chunk: each chunk of trials is one pool run
        pool, comps_fn = programs.pooled_fns(scene.static, self.cfg, self.pool_slots, self.x64)
        res, rec, _ = trial_pool.run(pool, scene.mjx_model, scene.prisms, p, progress=False)
        comps = comps_fn(rec["distance_mm"], rec["y_targ_mm"], rec["active"], p.gains.stop_radius, self.lp)
        return comps, {k: res[k] for k in programs.METRICS}

    def _theta_gains(self, theta_rows, rows: Rows):
        th = jnp.asarray(np.asarray(theta_rows), self.dtype)
        return self._gains_rows(self.arrays, th, jnp.asarray(rows.set_idx, jnp.int32))

    def _fixed_gains(self, gains, n: int):
        g = self.param.paper_like(jax.tree.map(lambda x: jnp.asarray(x, self.dtype), gains))
        return randomize.batch_gains(g, n)

    def evaluate(self, theta_rows, rows: Rows) -> Eval:
        return self._run(self._theta_gains(theta_rows, rows), rows)

    def evaluate_jvp(self, theta_rows, tangent_rows, rows: Rows, smoothing=None):
        th = jnp.asarray(np.asarray(theta_rows), self.dtype)
        tn = jnp.asarray(np.asarray(tangent_rows), self.dtype)
        g, gt = self._gains_rows_jvp(self.arrays, th, tn, jnp.asarray(rows.set_idx, jnp.int32))
        return self._run(g, rows, gt, smoothing=smoothing)

    def evaluate_grad(self, theta_rows, rows: Rows, smoothing=None):
        """``(Eval, dloss/dtheta (N, d))`` by reverse mode: one backward pass a row, for every coordinate."""
        th = jnp.asarray(np.asarray(theta_rows), self.dtype)
        s = jnp.asarray(rows.set_idx, jnp.int32)
        ev, dg = self._run(self._gains_rows(self.arrays, th, s), rows, smoothing=smoothing, reverse=True)
        dg = jax.tree.map(lambda x: jnp.asarray(x, self.dtype), dg)
        return ev, np.asarray(self._gains_rows_vjp(self.arrays, th, s, dg), np.float64)

    def evaluate_gains(self, gains, rows: Rows) -> Eval:
        """Every row with the same ``gains`` (a ``control.Gains``; scheduled problems: near = far = it)."""
        return self._run(self._fixed_gains(gains, rows.n), rows)

    def compare(self, theta, gains, rows: Rows):
        """``rows`` scored at ``theta`` and with fixed ``gains`` (e.g. the paper's), in the same calls."""
        n = rows.n
        g1 = self._theta_gains(np.broadcast_to(np.asarray(theta), (n, self.param.d)), rows)
        g = jax.tree.map(lambda a, b: jnp.concatenate([a, b]), g1, self._fixed_gains(gains, n))
        ev = self._run(g, Rows.concat([rows, rows]))
        return ev.take(slice(0, n)), ev.take(slice(n, 2 * n))

    def compare_with_cnn(self, theta, gains, rows: Rows):
        """:meth:`compare` with the tactile CNN in the loop (the engine's programs; its real errors, no oracle
        noise): ``(Eval at theta, Eval with gains)``."""
        n = rows.n
        g1 = self._theta_gains(np.broadcast_to(np.asarray(theta), (n, self.param.d)), rows)
        out = []
        for g in (g1, self._fixed_gains(gains, n)):
            out.append(self._engine_eval(g, rows, "cnn"))
        return out[0], out[1]

    def _engine_eval(self, gains_rows, rows: Rows, perception: str) -> Eval:
        comps = np.zeros((rows.n, len(loss_mod.COMPONENTS)))
        met = {k: np.zeros(rows.n, np.float64) for k in programs.METRICS}
        loss_fn = programs.records_loss(self.cfg.max_moves)
        options = RunOptions(perception=perception, layout="batch", chunk=self.chunk, progress=False)
        for si in range(len(self.scenes)):
            sel = np.nonzero(self.obj_of[rows.trial] == si)[0]
            if not len(sel):
                continue
            p = jax.tree.map(lambda x, i=self.local[rows.trial[sel]]: x[i], self.pool[si])
            p = p.replace(gains=jax.tree.map(lambda x, i=sel: x[i], gains_rows))
            out = engine.run_trials(self.scenes[si], p, self.cfg, options)
            rec = out.records
            comps[sel] = np.asarray(
                loss_fn(
                    jnp.asarray(rec["distance_mm"]),
                    jnp.asarray(rec["y_targ_mm"]),
                    jnp.asarray(rec["active"]),
                    p.gains.stop_radius,
                    self.lp,
                ),
                np.float64,
            )
            for k in met:
                met[k][sel] = np.asarray(out.results[k], np.float64)
        met["status"], met["moves"] = met["status"].astype(int), met["moves"].astype(int)
        return Eval(comps, comps @ self.weights, met)

    def cell_info(self, ids) -> list[dict]:
        out = []
        for i in np.asarray(ids):
            c = self.cells[i]
            gen = c.object.source.startswith("generated") and not generated_mod.is_builtin(c.object)
            out.append(
                {
                    "object": c.object.name,
                    "object_group": "generated" if gen else c.object.name,
                    "part": str(self.split[i]),
                    "surface": c.surface,
                    "start": c.start_name,
                    "cell": c.label(),
                }
            )
        return out
