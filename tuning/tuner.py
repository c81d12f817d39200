"""The tuning loop: estimator check, optimiser steps with an Orbax checkpoint after each, final held-out comparison.

Output folder::

    spec.json            the resolved spec (a resumed job must match it)
    check.json           the estimator check (skipped on resume when present)
    checkpoints/         Orbax: step, theta, optimiser state, RNG-free history (2 kept)
    history.json         objective curves so far (rewritten after every step)
    final.json           held-out trials, paper vs tuned gains, and the table
    tuned_gains*.json    the tuned gains (control.load_gains / scenario ``gains: path``)
    tuned_schedule*.json with a schedule (schedule.load_controller)
    curves.png, report.md
    log.txt

Every file is written to a temporary name and renamed; a checkpoint is committed
atomically by Orbax. Everything random is a function of (seed, step), so a job
killed at any point and resumed with ``--resume`` continues from its last
checkpoint (at most the step in flight is lost) and ends where the
uninterrupted job would have.
"""

from __future__ import annotations

import functools
import json
import math
import os
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import optax

from mjx_push import control, determinism, trial
from mjx_push import schedule as schedule_mod

from . import check as check_mod
from . import estimators as est
from . import spec as spec_mod
from .problem import execute


class TuneError(ValueError):
    """A tuning job cannot run as asked (resume mismatch, placement failure); the message says why."""


#: Spec keys that may change between a job and its resumption.
RESUMABLE_CHANGES = ("time_budget_s", "source")


def write_json(path, obj) -> None:
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(obj, indent=2, allow_nan=True, default=_jsonable) + "\n")
    os.replace(tmp, path)


def _jsonable(x):
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, (np.ndarray, jax.Array)):
        return np.asarray(x).tolist()
    raise TypeError(f"not JSON serialisable: {type(x)}")


@functools.lru_cache(maxsize=32)
def _update_fn(o: spec_mod.OptimizerSpec, steps: int, theta_lo: tuple, theta_hi: tuple, n_sets: int):
    """Jitted ``(grad, opt_state, theta) -> (theta, opt_state)``: optimiser step, then the projection."""
    opt, _ = make_optimizer(o, steps)
    lo = np.tile(np.asarray(theta_lo), n_sets)
    hi = np.tile(np.asarray(theta_hi), n_sets)

    def update(grad, opt_state, theta):
        updates, opt_state = opt.update(grad, opt_state, theta)
        th = optax.apply_updates(theta, updates)
        return jnp.clip(th, jnp.asarray(lo, th.dtype), jnp.asarray(hi, th.dtype)).astype(theta.dtype), opt_state

    return jax.jit(update)


def make_optimizer(o: spec_mod.OptimizerSpec, steps: int):
    """``clip_by_global_norm`` + Adam/SGD with the spec's learning-rate schedule (Optax)."""
    n = max(steps, 1)
    if o.schedule == "constant":
        lr = optax.constant_schedule(o.learning_rate)
    elif o.schedule == "cosine":
        lr = optax.cosine_decay_schedule(o.learning_rate, n, alpha=o.final_fraction)
    else:
        lr = optax.warmup_cosine_decay_schedule(0.0, o.learning_rate, o.warmup_steps, n,
                                                end_value=o.learning_rate * o.final_fraction)
    core = optax.adam(lr, b1=o.b1, b2=o.b2) if o.name == "adam" else optax.sgd(lr)
    parts = ([optax.clip_by_global_norm(o.clip_norm)] if o.clip_norm else []) + [core]
    return optax.chain(*parts), lr


class Checkpoints:
    """Orbax checkpoints of the training state, one per completed step (the last two kept)."""

    def __init__(self, directory):
        import orbax.checkpoint as ocp

        self._ocp = ocp
        self.mngr = ocp.CheckpointManager(
            Path(directory).absolute(),
            options=ocp.CheckpointManagerOptions(max_to_keep=2, create=True, enable_async_checkpointing=False),
        )

    def latest(self):
        return self.mngr.latest_step()

    def save(self, step: int, state) -> None:
        self.mngr.save(step, args=self._ocp.args.StandardSave(state))
        self.mngr.wait_until_finished()

    def restore(self, step: int, like):
        return self.mngr.restore(step, args=self._ocp.args.StandardRestore(like))

    def close(self):
        self.mngr.close()


def _init_state(problem, spec, opt, dtype):
    d = problem.param.d
    n = spec.steps
    theta = jnp.asarray(problem.param.theta0(), dtype)
    nan = lambda *s: np.full(s, np.nan)  # noqa: E731
    hist = {
        "train_value": nan(n), "heldout_value": nan(n + 1), "heldout_reached": nan(n + 1),
        "heldout_y_targ_mm": nan(n + 1), "grad_norm": nan(n), "lr": nan(n), "wall_s": nan(n), "theta": nan(n + 1, d),
    }
    hist["theta"][0] = np.asarray(theta)
    return {"step": np.array(0, np.int32), "theta": theta, "opt_state": opt.init(theta), "history": hist}


def _heldout_stats(ev):
    reached = ev.metrics["status"] == trial.REACHED
    y = ev.metrics["y_targ_mm"][reached]
    return float(np.mean(ev.loss)), float(np.mean(reached)), float(np.mean(y)) if len(y) else float("nan")


def _spec_fingerprint(spec) -> dict:
    d = spec_mod.spec_to_dict(spec)
    for k in RESUMABLE_CHANGES:
        d.pop(k, None)
    return json.loads(json.dumps(d, default=str))


class Log:
    def __init__(self, path, echo=True):
        self.path, self.echo = Path(path), echo

    def __call__(self, msg: str) -> None:
        line = f"[{time.strftime('%H:%M:%S')}] {msg}"
        if self.echo:
            print(line, flush=True)
        with open(self.path, "a") as f:
            f.write(line + "\n")


def tune(spec, out_dir, resume: bool = False, problem=None, progress: bool = True, echo: bool = True,
         t_start: float | None = None, fault=None) -> dict:
    """Run (or resume) a tuning job; returns the final summary (also in ``final.json``).

    ``problem`` defaults to :class:`~mjx_push.tuning.problem.MJXProblem` of ``spec``.
    ``fault(phase, step)`` is a test hook called at ``"evaluated"`` (mid-step, before
    the checkpoint) and ``"saved"`` (after it); raising there simulates a kill.
    """
    t_start = time.perf_counter() if t_start is None else t_start
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    log = Log(out / "log.txt", echo)
    ck_dir = out / "checkpoints"
    fp = _spec_fingerprint(spec)
    if (out / "spec.json").exists():
        if not resume:
            raise FileExistsError(f"{out} already holds a tuning job; pass --resume to continue it "
                                  "or choose another --out")
        old = json.loads((out / "spec.json").read_text())
        old_fp = old.get("fingerprint", {})
        diff = sorted(k for k in set(old_fp) | set(fp) if old_fp.get(k) != fp.get(k))
        if diff:
            raise TuneError(f"--resume: the spec differs from the job in {out} in {diff}")
    write_json(out / "spec.json", {"fingerprint": fp, "source": spec.source})
    if problem is None:
        from .problem import MJXProblem

        try:
            problem = MJXProblem(spec, log=log)
        except ValueError as e:
            raise TuneError(str(e)) from None
    dtype = jnp.float64 if jax.config.jax_enable_x64 else jnp.float32
    opt, lr_fn = make_optimizer(spec.optimizer, spec.steps)

    # 1. The estimator check.
    if resume and (out / "check.json").exists():
        chk = json.loads((out / "check.json").read_text())
        log(f"check: loaded from check.json -> {chk['chosen']}")
    else:
        chk = check_mod.run_check(problem, spec, log) if spec.check.enabled else check_mod.unchecked(spec)
        write_json(out / "check.json", chk)
    name = chk["chosen"]
    if name in ("pathwise", "smoothed_pathwise") and not problem.has_jvp:
        raise RuntimeError(f"estimator {name}: this problem has no derivatives (mjx_adapter refuses this MJX)")
    derivative = name in ("pathwise", "smoothed_pathwise")

    # 2. Training state: fresh or the last checkpoint.
    ckpt = Checkpoints(ck_dir)
    state = _init_state(problem, spec, opt, dtype)
    last = ckpt.latest()
    if last is not None:
        if not resume:
            raise FileExistsError(f"{ck_dir} holds checkpoints; pass --resume")
        state = ckpt.restore(last, state)
        log(f"resumed from the checkpoint of step {int(state['step'])}")
    step0 = int(state["step"])
    hist = {k: np.array(v) for k, v in state["history"].items()}
    theta, opt_state = state["theta"], state["opt_state"]
    pp = problem.param
    update = _update_fn(spec.optimizer, spec.steps, pp.theta_lo, pp.theta_hi, pp.n_sets)
    ho_rows = problem.rows(problem.heldout_ids)
    rows_per_step = spec.batch_size * (2 * spec.estimator.pairs if name == "smoothed" else
                                       (1 if spec.estimator.mode == "reverse" else problem.param.d0) if derivative
                                       else 2 * problem.param.d0)
    step_times = [t for t in hist["wall_s"][:step0] if np.isfinite(t)]
    stopped_by_budget = False
    bar = None
    if progress and spec.steps > step0:
        from tqdm.auto import tqdm

        bar = tqdm(total=spec.steps, initial=step0, desc=f"tune {spec.name}", unit="step", leave=True)
    for step in range(step0, spec.steps):
        if spec.time_budget_s is not None and not step_times and \
                time.perf_counter() - t_start > 0.8 * spec.time_budget_s:
            log(f"time budget: {time.perf_counter() - t_start:.0f} s used before the first step; no training")
            stopped_by_budget = True
            break
        if spec.time_budget_s is not None and step_times:
            t_step = float(np.mean(step_times))
            c_step = spec.jvp_chunk if (derivative or spec.primal_via_jvp) else spec.chunk
            c_final = spec.jvp_chunk if spec.primal_via_jvp else spec.chunk
            chunks_final = math.ceil(2 * ho_rows.n / c_final)
            chunks_step = max(1, math.ceil(rows_per_step / c_step))
            t_final = t_step * max(1.0, chunks_final / chunks_step) + 10.0
            if time.perf_counter() - t_start + t_step + t_final > spec.time_budget_s:
                log(f"time budget: stopping after {step} of {spec.steps} steps "
                    f"(step ~{t_step:.0f} s, final evaluation ~{t_final:.0f} s)")
                stopped_by_budget = True
                break
        t0 = time.perf_counter()
        rows = problem.step_rows(step, spec.batch_size)
        rng = np.random.default_rng([spec.seed, 13, step])
        th_np = np.asarray(theta, np.float64)
        plans = [est.spec_plan(problem, spec.estimator, name, th_np, rows, rng)]
        do_eval = step % spec.eval_every == 0
        if do_eval:
            plans.append(est.value_plan(th_np, ho_rows, "heldout"))
        results = execute(problem, plans, spec.primal_via_jvp)
        g = results[0]
        if fault is not None:
            fault("evaluated", step)
        # rows with non-finite scores or derivatives are already out of the mean (g.n_bad); a coordinate that is
        # still not finite is zeroed, never stepped on
        bad_coords = int(np.sum(~np.isfinite(g.grad)))
        grad = jnp.asarray(np.where(np.isfinite(g.grad), g.grad, 0.0), dtype)
        theta, opt_state = update(grad, opt_state, theta)
        hist["train_value"][step] = g.value
        hist["grad_norm"][step] = float(np.linalg.norm(np.asarray(grad)))
        hist["lr"][step] = float(lr_fn(step))
        if do_eval:
            hist["heldout_value"][step], hist["heldout_reached"][step], hist["heldout_y_targ_mm"][step] = \
                _heldout_stats(results[1])
        hist["theta"][step + 1] = np.asarray(theta)
        hist["wall_s"][step] = time.perf_counter() - t0
        step_times.append(hist["wall_s"][step])
        state = {"step": np.array(step + 1, np.int32), "theta": theta, "opt_state": opt_state, "history": hist}
        ckpt.save(step + 1, state)
        write_json(out / "history.json", _history_json(hist, step + 1, problem))
        if fault is not None:
            fault("saved", step)
        msg = f"step {step + 1}/{spec.steps}: objective {g.value:.3f} ({name})"
        if do_eval:
            msg += f", held-out {hist['heldout_value'][step]:.3f} ({hist['heldout_reached'][step] * 100:.0f} % reached)"
        if g.n_bad or bad_coords:
            msg += f", {g.n_bad} non-finite row(s) masked"
            msg += f", {bad_coords} coordinate(s) zeroed" if bad_coords else ""
        log(msg + f", |g| {hist['grad_norm'][step]:.3g}, {hist['wall_s'][step]:.1f} s")
        if bar is not None:
            post = {"obj": f"{g.value:.3f}"}
            if do_eval:
                post["heldout"] = f"{hist['heldout_value'][step]:.3f}"
            bar.set_postfix(post)
            bar.update(1)
    if bar is not None:
        bar.close()
    n_done = int(np.asarray(state["step"]))
    ckpt.close()

    # 3. Final held-out comparison: paper gains vs tuned, same trials and seeds.
    theta_f = np.asarray(theta, np.float64)
    t0 = time.perf_counter()
    ev_t, ev_p = problem.compare(theta_f, control.Gains.paper(), ho_rows)
    log(f"final held-out evaluation: {2 * ho_rows.n} trials in {time.perf_counter() - t0:.1f} s")
    hist["heldout_value"][n_done], hist["heldout_reached"][n_done], hist["heldout_y_targ_mm"][n_done] = \
        _heldout_stats(ev_t)
    write_json(out / "history.json", _history_json(hist, n_done, problem))
    files = write_gains_files(problem.param, theta_f, out, spec, n_done)
    from . import report as report_mod

    table = report_mod.heldout_table(problem.cell_info(ho_rows.trial), ev_p, ev_t, seed=spec.seed)
    final = {
        "steps_done": n_done,
        "steps": spec.steps,
        "stopped_by_time_budget": stopped_by_budget,
        "estimator": name,
        "theta": theta_f.tolist(),
        "coordinates": problem.param.names(),
        "values": {s: dict(zip([e.name for e in problem.param.entries], v.tolist()))
                   for s, v in zip(problem.param.sets, problem.param.values(theta_f))},
        "gains_files": files,
        "table": table,
        "heldout": {
            "cells": problem.cell_info(ho_rows.trial),
            "paper": _eval_json(ev_p),
            "tuned": _eval_json(ev_t),
        },
        "wall_s": time.perf_counter() - t_start,
        "device": str(jax.devices()[0].device_kind),
        "xla_deterministic_ops": determinism.active(),
    }
    write_json(out / "final.json", final)
    report_mod.write_report(out, spec, chk, _history_json(hist, n_done, problem), final)
    log(f"wrote {out}/report.md; tuned gains: {', '.join(files)}")
    return final


def _eval_json(ev) -> dict:
    return {"loss": ev.loss.tolist(), "status": [trial.STATUS_NAMES[int(s)] for s in ev.metrics["status"]],
            "y_targ_mm": ev.metrics["y_targ_mm"].tolist(), "moves": ev.metrics["moves"].tolist()}


def _history_json(hist, n_done: int, problem) -> dict:
    return {"steps_done": n_done, "coordinates": problem.param.names(),
            **{k: np.asarray(v)[: n_done + (1 if v.shape[0] > len(hist["grad_norm"]) else 0)].tolist()
               for k, v in hist.items()}}


def write_gains_files(param, theta, out, spec, steps_done) -> list[str]:
    """The tuned gains: one file per gain set, loadable by ``control.load_gains`` (or the schedule loader)."""
    files = []
    for s, set_name in enumerate(param.sets):
        g = param.gains_for_set(np.asarray(theta, np.float32), s)
        meta = {"spec": spec.name, "source": spec.source, "steps": steps_done, "gain_set": set_name,
                "surface": None if set_name == "all" else set_name}
        suffix = "" if set_name == "all" else f"_{set_name}"
        if param.scheduled:
            fname = f"tuned_schedule{suffix}.json"
            schedule_mod.save_scheduled_gains(g, out / fname, meta)
        else:
            fname = f"tuned_gains{suffix}.json"
            write_json(out / fname, {"gains": g.to_dict(), "tuning": meta})
        files.append(fname)
    return files
