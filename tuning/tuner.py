"""The tuning loop: estimator check, optimiser steps with an Orbax checkpoint after each, final held-out comparison.

Output folder::

    spec.json            the resolved spec (a resumed job must match it)
    check.json           the estimator check (skipped on resume when present)
    checkpoints/         Orbax: step, theta, optimiser state, RNG-free history (2 kept)
    history.json         objective curves so far, with trials simulated (rewritten after every step)
    final.json           held-out trials, Table 1's vs the tuned gains, the tables, the physics config
    tuned_gains*.json    the tuned gains (control.load_gains / scenario ``gains: path``)
    tuned_schedule*.json with a schedule (schedule.load_controller)
    curves.png, y_targ_hist.png, report.md, log.txt

Every file is written to a temporary name and renamed; a checkpoint is committed atomically by Orbax.
Everything random is a function of (seed, step), so a job killed at any point and resumed with ``--resume``
continues from its last checkpoint (at most the step in flight is lost) and ends where the uninterrupted job
would have. Each step logs a progress line: loss, held-out loss, gradient norm and trials simulated a second.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from tqdm.auto import tqdm

from . import check as check_mod
from . import estimators as est
from . import final as final_mod
from . import optim
from . import spec as spec_mod
from .checkpoints import Checkpoints
from .errors import TuneError
from .mjx_problem import MJXProblem
from .outputs import Log, history_json, write_gains_files, write_json
from .problem import execute
from .stats import heldout_stats

__all__ = ["TuneError", "heldout_stats", "progress_line", "tune", "write_gains_files"]

#: Spec keys that may change between a job and its resumption (none changes a step): a finished job resumed
#: with another ``report`` (e.g. the CNN's perception too) or ``select`` only redoes its final comparison.
RESUMABLE_CHANGES = ("time_budget_s", "source", "report", "select")
#: Per-step history entries (one value a step) and per-theta ones (one more: the value after the last step).
STEP_KEYS = ("train_value", "grad_norm", "lr", "wall_s", "train_trials", "eval_trials", "trials_per_s")
THETA_KEYS = ("heldout_value", "heldout_reached", "heldout_y_targ_mm")


@dataclasses.dataclass
class Job:
    """A job's folder, log and the settings of this run of it."""

    out: Path
    log: Log
    resume: bool
    progress: bool
    fault: object = None


def _spec_fingerprint(spec) -> dict:
    d = spec_mod.spec_to_dict(spec)
    for k in RESUMABLE_CHANGES:
        d.pop(k, None)
    return json.loads(json.dumps(d, default=str))


def _open(spec, out_dir, resume: bool, echo: bool, progress: bool, fault) -> Job:
    """The job folder, checked against a job already in it (``--resume``) and given this spec."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    fp = _spec_fingerprint(spec)
    if (out / "spec.json").exists():
        if not resume:
            raise FileExistsError(
                f"{out} already holds a tuning job; pass --resume to continue it or choose another --out"
            )
        old_fp = json.loads((out / "spec.json").read_text()).get("fingerprint", {})
        diff = sorted(k for k in set(old_fp) | set(fp) if old_fp.get(k) != fp.get(k))
        if diff:
            raise TuneError(f"--resume: the spec differs from the job in {out} in {diff}")
    write_json(out / "spec.json", {"fingerprint": fp, "source": spec.source})
    return Job(out, Log(out / "log.txt", echo), resume, progress, fault)


def _estimator_check(problem, spec, job: Job) -> dict:
    if job.resume and (job.out / "check.json").exists():
        chk = json.loads((job.out / "check.json").read_text())
        job.log(f"check: loaded from check.json -> {chk['chosen']}")
    else:
        chk = check_mod.run_check(problem, spec, job.log) if spec.check.enabled else check_mod.unchecked(spec)
        write_json(job.out / "check.json", chk)
    if chk.get("refused"):
        raise TuneError(chk["refused"])
    if chk["chosen"] in ("pathwise", "smoothed_pathwise") and not problem.has_jvp:
        raise RuntimeError(f"estimator {chk['chosen']}: this problem has no derivatives (mjx_adapter refuses this MJX)")
    return chk


def _init_state(problem, spec, opt, dtype):
    n, d = spec.steps, problem.param.d
    theta = jnp.asarray(problem.param.theta0(), dtype)
    hist = {k: np.full(n, np.nan) for k in STEP_KEYS} | {k: np.full(n + 1, np.nan) for k in THETA_KEYS}
    hist["theta"] = np.full((n + 1, d), np.nan)
    hist["theta"][0] = np.asarray(theta)
    return {"step": np.array(0, np.int32), "theta": theta, "opt_state": opt.init(theta), "history": hist}


def _restore(ckpt: Checkpoints, state, job: Job):
    last = ckpt.latest()
    if last is None:
        return state
    if not job.resume:
        raise FileExistsError(f"{job.out / 'checkpoints'} holds checkpoints; pass --resume")
    state = ckpt.restore(last, state)
    job.log(f"resumed from the checkpoint of step {int(state['step'])}")
    return state


@dataclasses.dataclass
class Loop:
    """What every step of one training run shares."""

    spec: object
    problem: object
    name: str  # the estimator
    job: Job
    update: object
    lr_fn: object
    dtype: object
    ho_rows: object
    rows_per_step: int
    t_start: float


def _rows_per_step(spec, problem, name: str) -> int:
    d0 = problem.param.d0
    if name == "smoothed":
        return spec.batch_size * 2 * spec.estimator.pairs
    if name in ("pathwise", "smoothed_pathwise"):
        return spec.batch_size * (1 if spec.estimator.mode == "reverse" else d0)
    return spec.batch_size * 2 * d0


def _out_of_time(lp: Loop, step: int, step_times: list) -> bool:
    """Whether the time budget ends training before ``step`` (the final evaluation must still fit)."""
    spec, now = lp.spec, time.perf_counter() - lp.t_start
    if spec.time_budget_s is None:
        return False
    if not step_times:
        if now > 0.8 * spec.time_budget_s:
            lp.job.log(f"time budget: {now:.0f} s used before the first step; no training")
            return True
        return False
    t_step = float(np.mean(step_times))
    derivative = lp.name in ("pathwise", "smoothed_pathwise")
    c_step = spec.jvp_chunk if (derivative or spec.primal_via_jvp) else spec.chunk
    c_final = spec.jvp_chunk if spec.primal_via_jvp else spec.chunk
    n_final = 2 * (lp.ho_rows.n + len(lp.problem.report_ids))
    t_final = t_step * max(1.0, math.ceil(n_final / c_final) / max(1, math.ceil(lp.rows_per_step / c_step))) + 10.0
    if now + t_step + t_final > spec.time_budget_s:
        lp.job.log(
            f"time budget: stopping after {step} of {spec.steps} steps (step ~{t_step:.0f} s, final "
            f"evaluation ~{t_final:.0f} s)"
        )
        return True
    return False


def _step(lp: Loop, step: int, theta, opt_state, hist: dict):
    """One optimiser step (its held-out evaluation in the same calls); returns the new theta, state, log line."""
    spec, problem, t0 = lp.spec, lp.problem, time.perf_counter()
    rows = problem.step_rows(step, spec.batch_size)
    rng = np.random.default_rng([spec.seed, 13, step])
    th_np = np.asarray(theta, np.float64)
    plans = [est.spec_plan(problem, spec.estimator, lp.name, th_np, rows, rng)]
    do_eval = step % spec.eval_every == 0
    if do_eval:
        plans.append(est.value_plan(th_np, lp.ho_rows, "heldout"))
    results = execute(problem, plans, spec.primal_via_jvp)
    g = results[0]
    if lp.job.fault is not None:
        lp.job.fault("evaluated", step)
    # rows with non-finite scores or derivatives are already out of the mean (g.n_bad); a coordinate that is
    # still not finite is zeroed, never stepped on
    bad_coords = int(np.sum(~np.isfinite(g.grad)))
    grad = jnp.asarray(np.where(np.isfinite(g.grad), g.grad, 0.0), lp.dtype)
    theta, opt_state = lp.update(grad, opt_state, theta)
    wall = time.perf_counter() - t0
    n_train, n_eval = g.rows + g.jvp_rows + g.vjp_rows, lp.ho_rows.n if do_eval else 0
    vals = {
        "train_value": g.value,
        "grad_norm": float(np.linalg.norm(np.asarray(grad))),
        "lr": float(lp.lr_fn(step)),
        "wall_s": wall,
        "train_trials": n_train,
        "eval_trials": n_eval,
        "trials_per_s": (n_train + n_eval) / max(wall, 1e-9),
    }
    for k, v in vals.items():
        hist[k][step] = v
    if do_eval:
        hist["heldout_value"][step], hist["heldout_reached"][step], hist["heldout_y_targ_mm"][step] = heldout_stats(
            results[1]
        )
    hist["theta"][step + 1] = np.asarray(theta)
    return theta, opt_state, progress_line(step, spec.steps, lp.name, hist, g.n_bad, bad_coords, do_eval)


def progress_line(step: int, steps: int, name: str, hist: dict, n_bad: int, bad_coords: int, evaluated: bool) -> str:
    """A step's progress line: its loss, the held-out loss, the gradient norm and the trials simulated a second."""
    msg = f"step {step + 1}/{steps}: loss {hist['train_value'][step]:.3f} ({name})"
    if evaluated:
        msg += f", held-out {hist['heldout_value'][step]:.3f} ({hist['heldout_reached'][step] * 100:.0f} % reached)"
    if n_bad or bad_coords:
        msg += f", {n_bad} non-finite row(s) masked"
        msg += f", {bad_coords} coordinate(s) zeroed" if bad_coords else ""
    n = int(hist["train_trials"][step] + hist["eval_trials"][step])
    return (
        msg + f", |g| {hist['grad_norm'][step]:.3g}, {n} trials in {hist['wall_s'][step]:.1f} s "
        f"({hist['trials_per_s'][step]:.1f} trials/s)"
    )


def _train(lp: Loop, ckpt: Checkpoints, state):
    """The optimiser steps from ``state`` on; returns the last state and whether the time budget stopped them."""
    spec, job = lp.spec, lp.job
    step0 = int(state["step"])
    hist = {k: np.array(v) for k, v in state["history"].items()}
    theta, opt_state = state["theta"], state["opt_state"]
    step_times = [t for t in hist["wall_s"][:step0] if np.isfinite(t)]
    bar = (
        tqdm(total=spec.steps, initial=step0, desc=f"tune {spec.name}", unit="step", leave=True)
        if job.progress and spec.steps > step0
        else None
    )
    stopped = False
    for step in range(step0, spec.steps):
        if _out_of_time(lp, step, step_times):
            stopped = True
            break
        theta, opt_state, line = _step(lp, step, theta, opt_state, hist)
        step_times.append(hist["wall_s"][step])
        state = {"step": np.array(step + 1, np.int32), "theta": theta, "opt_state": opt_state, "history": hist}
        ckpt.save(step + 1, state)
        write_json(job.out / "history.json", history_json(hist, step + 1, lp.problem.param.names()))
        if job.fault is not None:
            job.fault("saved", step)
        job.log(line)
        if bar is not None:
            bar.set_postfix(
                {"loss": f"{hist['train_value'][step]:.3f}", "trials/s": f"{hist['trials_per_s'][step]:.0f}"}
            )
            bar.update(1)
    if bar is not None:
        bar.close()
    return state, stopped


def tune(
    spec,
    out_dir,
    resume: bool = False,
    problem=None,
    progress: bool = True,
    echo: bool = True,
    t_start: float | None = None,
    fault=None,
) -> dict:
    """Run (or resume) a tuning job; returns the final summary (also in ``final.json``).

    ``problem`` defaults to :class:`~mjx_push.tuning.mjx_problem.MJXProblem` of ``spec``. ``fault(phase, step)``
    is a test hook called at ``"evaluated"`` (mid-step, before the checkpoint) and ``"saved"`` (after it);
    raising there simulates a kill.
    """
    t_start = time.perf_counter() if t_start is None else t_start
    job = _open(spec, out_dir, resume, echo, progress, fault)
    if problem is None:
        problem = MJXProblem(spec, log=job.log)
    chk = _estimator_check(problem, spec, job)
    name = chk["chosen"]
    dtype = jnp.float64 if jax.config.jax_enable_x64 else jnp.float32
    opt, lr_fn = optim.make_optimizer(spec.optimizer, spec.steps)
    pp = problem.param
    lp = Loop(
        spec,
        problem,
        name,
        job,
        optim.update_fn(spec.optimizer, spec.steps, pp.theta_lo, pp.theta_hi, pp.n_sets),
        lr_fn,
        dtype,
        problem.rows(problem.heldout_ids),
        _rows_per_step(spec, problem, name),
        t_start,
    )
    ckpt = Checkpoints(job.out / "checkpoints")
    state, stopped = _train(lp, ckpt, _restore(ckpt, _init_state(problem, spec, opt, dtype), job))
    ckpt.close()
    hist = {k: np.array(v) for k, v in state["history"].items()}
    return final_mod.finish(
        spec, problem, chk, hist, int(np.asarray(state["step"])), stopped, job.out, job.log, t_start
    )
