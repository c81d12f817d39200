"""The compiled-program store (`mjx_push.engine.store`) on this machine: a pool of `mjx-push reproduce --one-program`
trials compiled and stored by one process, then loaded (not traced) by fresh ones, each run to the end and compared.

Phases, each a fresh process on one empty compile cache:
  compile  trace, lower and compile (nothing cached), store the executables; run the trials
  load     load the stored executables, run, wait for the background check (trace + lower, digest compared)
  resave   with the store emptied but JAX's cache full: compile (a JAX cache hit), store what the cache gave
  load2    load that, run, check

    python benchmarks/program_store.py [--perception oracle] [--slots 16] [--full] [--out FILE.json]

Each phase prepares the program through the engine (``engine.prepare``, as ``reproduce`` does) and runs it
(``Program.run``, which waits for a stored program's check before it returns). Prints and writes each phase's
program source, compile-or-load seconds, run seconds (the check's wait included), check seconds and whether its
trials equal the compile phase's (y_targ, moves). The store is off on the CPU backend (``mjx_push.engine.store``),
so on a CPU every phase compiles.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import jax
import numpy as np

from mjx_push import engine, trial
from mjx_push.engine import cache as compile_cache
from mjx_push.reproduce import cli as rcli
from mjx_push.reproduce import plan as rplan
from mjx_push.reproduce import simulate as rsim

PHASES = ("compile", "load", "resave", "load2")


def _phase(a) -> dict:
    """One phase in this (fresh) process: prepare the one-program pool through the engine, run it, keep its trials."""
    t_start = time.perf_counter()
    compile_cache.enable(a.cache)
    argv = [
        "--one-program",
        "--perception",
        a.perception,
        "--out",
        str(Path(a.work) / "unused"),
        "--pool-slots",
        str(a.slots),
        "--no-progress",
    ] + ([] if a.full else ["--quick"])
    cfg = rcli.config_from_args(rcli.build_parser().parse_args(argv))
    plans = rplan.plan_units(cfg)
    tcfg = trial.for_timestep(trial.TrialConfig(max_moves=cfg.max_moves), cfg.physics.timestep_s)
    g = rsim.plan_groups(cfg, plans)[0]
    rsim.fill_params(cfg, g, rplan.set_up(cfg, plans, False)[0])
    program = engine.prepare(g.scene, tcfg, g.params, rsim.run_options(cfg), ahead=True)
    source, programs_s = program.source, [round(e.seconds, 2) for e in program.entries]
    t0 = time.perf_counter()
    out = program.run(g.params)
    t_run = time.perf_counter() - t0
    res, st = out.results, out.stats
    np.savez(Path(a.work) / f"{a.phase}.npz", y=res["y_targ_mm"], moves=res["moves"])
    return {
        "phase": a.phase,
        "device": jax.devices()[0].device_kind,
        "trials": g.n,
        "slots": st["width"],
        "layout": st["layout"],
        "source": source,
        "compile_or_load_s": round(program.compile_s or 0.0, 2),
        "programs_s": programs_s,
        "run_s": round(t_run, 2),
        "iterations": st["pool"]["iterations"] if st["pool"] else None,
        "check_s": st["check_s"],
        "confirmed": not st["rerun_stale_program"],
        "y_targ_mean_mm": float(np.mean(res["y_targ_mm"])),
        "process_s": round(time.perf_counter() - t_start, 2),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--perception", default="oracle", choices=["oracle", "cnn"])
    ap.add_argument("--slots", type=int, default=16, help="pool slots (default 16)")
    ap.add_argument("--full", action="store_true", help="all 710 trials (default: the quick plan)")
    ap.add_argument("--out", default=None, help="also write the phases here (JSON)")
    ap.add_argument("--phase", choices=PHASES, help=argparse.SUPPRESS)
    ap.add_argument("--cache", help=argparse.SUPPRESS)
    ap.add_argument("--work", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.slots < 1:
        ap.error(f"--slots: must be >= 1, got {a.slots}")
    if a.phase:
        print("ROW " + json.dumps(_phase(a)), flush=True)
        return 0
    work = Path(tempfile.mkdtemp(prefix="program_store_"))
    cache = work / "cache"
    rows = []
    try:
        for phase in PHASES:
            if phase == "resave":
                shutil.rmtree(cache / "programs", ignore_errors=True)
            cmd = [
                sys.executable,
                __file__,
                "--phase",
                phase,
                "--cache",
                str(cache),
                "--work",
                str(work),
                "--perception",
                a.perception,
                "--slots",
                str(a.slots),
            ] + (["--full"] if a.full else [])
            t0 = time.perf_counter()
            env = {**os.environ, "MJX_PUSH_CACHE_DIR": str(cache)}
            p = subprocess.run(cmd, capture_output=True, text=True, env=env)
            wall = time.perf_counter() - t0
            row = next((json.loads(line[4:]) for line in p.stdout.splitlines() if line.startswith("ROW ")), None)
            if row is None:
                row = {"phase": phase, "rc": p.returncode, "error": (p.stderr or p.stdout)[-2000:]}
            row["wall_s"] = round(wall, 2)
            rows.append(row)
            print(json.dumps(row), flush=True)
            if "error" in row:
                break
        ref = np.load(work / "compile.npz") if (work / "compile.npz").exists() else None
        for row in rows:
            f = work / f"{row['phase']}.npz"
            if ref is not None and f.exists():
                got = np.load(f)
                row["same_trials_as_compile"] = bool(
                    np.array_equal(got["y"], ref["y"]) and np.array_equal(got["moves"], ref["moves"])
                )
                row["max_y_targ_diff_mm"] = float(np.max(np.abs(got["y"] - ref["y"])))
    finally:
        shutil.rmtree(work, ignore_errors=True)
    for row in rows:
        print(
            f"{row['phase']:8s} {row.get('source', '-'):8s} compile/load {row.get('compile_or_load_s', '-')} s, "
            f"run {row.get('run_s', '-')} s, check {row.get('check_s', '-')} s, confirmed "
            f"{row.get('confirmed', '-')}, same trials {row.get('same_trials_as_compile', '-')}, "
            f"process wall {row['wall_s']} s"
        )
    if a.out:
        with open(a.out, "w") as f:
            json.dump({"perception": a.perception, "slots": a.slots, "full": a.full, "phases": rows}, f, indent=1)
    return 0 if all("error" not in r for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
