"""MJX model settings for speed, with the accuracy each costs next to it.

    python benchmarks/speed_tuning.py --n 64 --max-moves 150 --out tuning.json
    python benchmarks/speed_tuning.py --settings reference default newton_4_6 --xla-flags=--xla_gpu_triton_gemm_any=True
    python benchmarks/speed_tuning.py --quick --out /tmp/tuning.json           # CPU smoke run

Every setting runs the same ``--n`` Experiment 1 trials (same seed: same
placements, randomised physics and perception-noise keys) for
``--max-moves`` moves as one batch through the engine (``engine.prepare``). Per setting: compile time, run time,
trials/s and physics steps/s at that batch, speed-up over ``default``, and
accuracy against ``reference`` (the most accurate setting: half the
timestep, twice the substeps, 30 Newton / 30 line-search iterations): final
y_targ (mean, sd over reached trials) and success rate, the fraction of
trials ending with the same status, the mean and max distance between the
final object positions, the object position deviation after
``--early-moves`` moves (before the closed loops part ways), and the mean
|y_targ| difference over trials that reached the target in both.

Settings (``SETTINGS``): solver Newton/CG, iterations / line-search
iterations, timestep with substeps scaled to keep the same motion, sparse
Jacobian, and the contact set (support spheres under the object, the mesh
footprint instead, the tip's contact dimensionality), each a field of the
physics config (``mjx_push.physics.Physics``). Contact pairs need no
filtering: the scene collides only through explicit ``<pair>``s, and the
builder already caps MJX's candidate contacts (``max_contact_points``). A
setting the physics config refuses is recorded as unavailable. ``--xla-flags``
runs ``default`` again in a child process per flag set (XLA flags must be set
before jax starts). ``--repeat-check`` runs each setting's prepared program
a second time and reports how far its trials
are from the first run's: bit for bit on the CPU; on a GPU, unordered
reductions can part them (``--xla-flags=--xla_gpu_deterministic_ops=true``
is XLA's switch against that, at a cost this measures).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import subprocess
import sys
import tempfile
import time

import _common as C
import mujoco
import numpy as np
from mujoco import mjx

from mjx_push import engine, results, trial
from mjx_push.physics import Physics

#: name -> overrides: Physics fields, plus "dt_scale" (timestep x, substeps / x) and "jacobian" (the C model's).
SETTINGS = {
    "reference": {"dt_scale": 0.5, "iterations": 30, "ls_iterations": 30},
    "default": {},
    "newton_6_6": {"iterations": 6, "ls_iterations": 6},
    "newton_4_6": {"iterations": 4, "ls_iterations": 6},
    "newton_10_4": {"ls_iterations": 4},
    "cg_10_10": {"solver": "CG"},
    "cg_30_30": {"solver": "CG", "iterations": 30, "ls_iterations": 30},
    "dt_7.5ms": {"dt_scale": 1.5},
    "dt_10ms": {"dt_scale": 2.0},
    "sparse_jacobian": {"jacobian": "sparse"},
    # Contact set: fewer support spheres under the object, the mesh footprint instead, point contact at the tip.
    "support_points_5": {"support_points": 5},
    "support_mesh": {"support": "mesh"},
    "tip_condim_3": {"tip_condim": 3},
}
DEFAULT_ORDER = [
    "reference",
    "default",
    "newton_4_6",
    "dt_10ms",
    "cg_10_10",
    "support_points_5",
    "newton_6_6",
    "sparse_jacobian",
    "support_mesh",
    "tip_condim_3",
    "dt_7.5ms",
    "newton_10_4",
    "cg_30_30",
]


JACOBIANS = {"sparse": mujoco.mjtJacobian.mjJAC_SPARSE, "dense": mujoco.mjtJacobian.mjJAC_DENSE}


def build_scene(overrides: dict):
    """The blue square's engine scene with the setting's physics; ``(scene, dt_scale)``."""
    ov = dict(overrides)
    dt_scale = ov.pop("dt_scale", 1.0)
    jac = ov.pop("jacobian", None)
    missing = [k for k in ov if k not in Physics.model_fields]
    if missing:
        raise KeyError(f"Physics has no field(s) {missing}")
    physics = Physics().replace(timestep_s=Physics().timestep_s * dt_scale, **ov)
    scene = C.blue_scene(physics)
    if jac is not None:  # not a Physics field: set on the C model, then put on the device again
        scene.mj_model.opt.jacobian = JACOBIANS[jac]
        scene = dataclasses.replace(scene, mjx_model=mjx.put_model(scene.mj_model))
    return scene, dt_scale


def scaled_cfg(max_moves: int, dt_scale: float):
    return trial.for_timestep(trial.TrialConfig(max_moves=max_moves), trial.BASE_TIMESTEP_S * dt_scale)


def _final_diff(res: dict, other: dict):
    """Trial-by-trial outcome of ``res`` against ``other``: the fraction with the same status, the final object
    distance per trial (mm: ``T_object_w`` is in mm) and |dy_targ| over trials both reached."""
    st, st2 = np.asarray(res["status"]), np.asarray(other["status"])
    d = np.linalg.norm(np.asarray(res["T_object_w"])[:, :3, 3] - np.asarray(other["T_object_w"])[:, :3, 3], axis=-1)
    both = (st == trial.REACHED) & (st2 == trial.REACHED)
    dy = np.abs(np.asarray(res["y_targ_mm"]) - np.asarray(other["y_targ_mm"]))[both]
    return float(np.mean(st == st2)), d, dy


def repeat_diff(res: dict, again: dict) -> dict:
    """How a second execution of the same compiled batch differs from the first, trial by trial.

    On the CPU the two are bit for bit; on a GPU, reductions that sum in no fixed order can move the last bits, and a
    contact-rich push amplifies them (``--repeat-check``)."""
    same_status, d, dy = _final_diff(res, again)
    same_bits = np.all(np.asarray(res["T_object_w"]) == np.asarray(again["T_object_w"]), axis=(-2, -1))
    return {
        "bitwise_identical_fraction": float(np.mean(same_bits)),
        "same_status_fraction": same_status,
        "final_object_diff_mm_mean": float(np.mean(d)),
        "final_object_diff_mm_max": float(np.max(d)),
        "y_targ_abs_diff_mm_mean": float(dy.mean()) if len(dy) else None,
        "y_targ_abs_diff_mm_max": float(dy.max()) if len(dy) else None,
    }


def run_setting(
    name: str,
    overrides: dict,
    n: int,
    max_moves: int,
    seed: int,
    distinct: int,
    reps: int = 0,
    repeat_check: bool = False,
):
    scene, dt_scale = build_scene(overrides)
    cfg = scaled_cfg(max_moves, dt_scale)
    params = C.draw(scene, n, seed, distinct=distinct)
    program = engine.prepare(scene, cfg, params, C.batch_options(n), ahead=True)
    first_s, run_s, ran = C.timed(program.run, params, reps=reps)
    res, rec = ran.results, ran.records
    steps = C.steps_per_trial(cfg)
    row = {
        "name": name,
        "overrides": overrides,
        "scene": C.scene_info(scene),
        "timestep_s": float(scene.mj_model.opt.timestep),
        "steps_per_move": C.steps_per_move(cfg),
        "program": program.source,
        "compile_s": program.compile_s,
        "first_run_s": first_s,
        "run_s": run_s,
        "trials_per_s": n / run_s,
        "steps_per_s": n * steps / run_s,
        "sim_s_per_s": n * steps * scene.mj_model.opt.timestep / run_s,
        "summary": results.summarize(res),
    }
    if repeat_check:
        row["repeat"] = repeat_diff(res, program.run(params).results)
    return row, res, rec


def compare(row, res, rec, ref, early: int) -> dict:
    rres, rrec = ref
    same_status, d, dy = _final_diff(res, rres)
    k = min(early, rec["object_pos_w"].shape[1]) - 1
    de = np.linalg.norm(np.asarray(rec["object_pos_w"])[:, k] - np.asarray(rrec["object_pos_w"])[:, k], axis=-1)
    return {
        "same_status_fraction": same_status,
        "final_object_dev_mm_mean": float(np.mean(d)),
        "final_object_dev_mm_max": float(np.max(d)),
        f"object_dev_mm_after_{k + 1}_moves_mean": float(np.mean(de)),
        "object_dev_mm_early_mean": float(np.mean(de)),
        "early_moves": k + 1,
        "reached_both": len(dy),
        "y_targ_abs_diff_mm_mean": float(dy.mean()) if len(dy) else None,
    }


def _print_repeat(name: str, r: dict) -> None:
    dy = r["y_targ_abs_diff_mm_max"]
    print(
        f"{name}: run again: {100 * r['bitwise_identical_fraction']:.0f} % of trials bit for bit, same status "
        f"{100 * r['same_status_fraction']:.0f} %, final object {r['final_object_diff_mm_mean']:.3g} mm apart on "
        f"average (max {r['final_object_diff_mm_max']:.3g}), y_targ max diff {dy if dy is None else round(dy, 3)} mm",
        flush=True,
    )


def main(argv=None) -> int:
    ap = C.base_args(argparse.ArgumentParser(description=__doc__.split("\n\n")[0]))
    ap.add_argument(
        "--settings", nargs="+", default=None, help=f"from {list(SETTINGS)}, run in this order (default: all)"
    )
    ap.add_argument("--n", type=int, default=64, help="trials per setting (one batch)")
    ap.add_argument("--distinct", type=int, default=None, help="drawn trials tiled to --n (default: all drawn)")
    ap.add_argument("--max-moves", type=int, default=150)
    ap.add_argument("--early-moves", type=int, default=10)
    ap.add_argument("--reps", type=int, default=0, help="timed runs after the first (best is reported; 0: the first)")
    ap.add_argument(
        "--xla-flags",
        action="append",
        default=[],
        help="an XLA_FLAGS set to try on 'default' in a child process; repeat for more; "
        "write it as --xla-flags=--xla_flag=value",
    )
    ap.add_argument(
        "--repeat-check",
        action="store_true",
        help="run each setting's compiled batch once more and report how its trials differ from the "
        "first run (run-to-run determinism, e.g. against "
        "--xla-flags=--xla_gpu_deterministic_ops=true)",
    )
    ap.add_argument("--save-raw", default=None, help=argparse.SUPPRESS)  # child mode: write res of one setting
    a = ap.parse_args(argv)
    if a.quick:
        a.settings = a.settings or ["default", "newton_4_6"]
        a.n, a.max_moves, a.early_moves, a.distinct, a.reps = 2, 2, 2, 2, 1
    a.settings = a.settings or DEFAULT_ORDER
    unknown = [s for s in a.settings if s not in SETTINGS]
    if unknown:
        raise SystemExit(f"unknown settings {unknown}; known: {list(SETTINGS)}")
    budget = C.Budget(a.budget_s)
    info = C.device_info()
    C.print_device(info)
    out = {
        "benchmark": "speed_tuning",
        "info": info,
        "n": a.n,
        "max_moves": a.max_moves,
        "seed": a.seed,
        "rows": [],
        "skipped": [],
    }
    ref_name = "reference" if "reference" in a.settings else a.settings[0]
    order = [ref_name] + [s for s in a.settings if s != ref_name]
    out["reference"] = ref_name
    ref = None
    est = 0.0
    for name in order:
        if ref is not None and not budget.allows(est):
            out["skipped"].append({"name": name, "reason": f"budget ({budget.left():.0f} s left, ~{est:.0f} s needed)"})
            print(f"{name}: skipped (budget)", flush=True)
            continue
        t = time.perf_counter()
        try:
            row, res, rec = run_setting(
                name, SETTINGS[name], a.n, a.max_moves, a.seed, a.distinct, a.reps, a.repeat_check
            )
        except (KeyError, ValueError) as e:  # an option this scene builder does not have, or refuses
            out["skipped"].append({"name": name, "reason": f"unavailable: {e}"})
            print(f"{name}: unavailable ({e})", flush=True)
            continue
        if ref is None:
            ref = (res, rec)
        row["vs_reference"] = compare(row, res, rec, ref, a.early_moves)
        row["final_object_dev_mm_mean"] = row["vs_reference"]["final_object_dev_mm_mean"]
        out["rows"].append(row)
        if a.save_raw:
            np.savez(a.save_raw, **{f"res_{k}": v for k, v in res.items()}, **{f"rec_{k}": v for k, v in rec.items()})
        s, v = row["summary"], row["vs_reference"]
        m = s["y_targ_mean_mm"]
        sd = s["y_targ_sd_mm"]
        print(
            f"{name:16s} compile {C.fmt_s(row['compile_s'])}  run {row['run_s']:7.2f} s  "
            f"{row['trials_per_s']:8.3g} trials/s  "
            f"y_targ {m if m is None else round(m, 2)} +- {sd if sd is None else round(sd, 2)} mm  "
            f"success {100 * s['success_rate']:5.1f} %  vs {ref_name}: "
            f"same status {100 * v['same_status_fraction']:.0f} %, "
            f"object dev after {v['early_moves']} moves {v['object_dev_mm_early_mean']:.2f} mm, "
            f"final {v['final_object_dev_mm_mean']:.1f} mm",
            flush=True,
        )
        if "repeat" in row:
            _print_repeat(name, row["repeat"])
        est = (time.perf_counter() - t) * 1.2
        C.write_json(a.out, out)
    rows = {r["name"]: r for r in out["rows"]}
    if "default" in rows:
        for r in out["rows"]:
            r["speedup_vs_default"] = r["trials_per_s"] / rows["default"]["trials_per_s"]

    for flags in a.xla_flags:
        if ref is None or not budget.allows(est + 20):
            out["skipped"].append({"name": f"default+XLA_FLAGS={flags}", "reason": "budget"})
            continue
        with tempfile.TemporaryDirectory() as td:
            env = dict(os.environ, XLA_FLAGS=(os.environ.get("XLA_FLAGS", "") + " " + flags).strip())
            cmd = [
                sys.executable,
                os.path.abspath(__file__),
                "--settings",
                "default",
                "--n",
                str(a.n),
                "--max-moves",
                str(a.max_moves),
                "--seed",
                str(a.seed),
                "--early-moves",
                str(a.early_moves),
                "--reps",
                str(a.reps),
                "--out",
                f"{td}/o.json",
                "--save-raw",
                f"{td}/raw.npz",
            ]
            if a.distinct:
                cmd += ["--distinct", str(a.distinct)]
            if a.quick:
                cmd += ["--quick"]
            if a.repeat_check:
                cmd += ["--repeat-check"]
            t = time.perf_counter()
            r = subprocess.run(cmd, env=env, capture_output=True, text=True)
            if r.returncode != 0:
                out["rows"].append({"name": f"default+XLA_FLAGS={flags}", "error": r.stderr[-500:]})
                print(f"XLA_FLAGS={flags}: failed\n{r.stderr[-1000:]}", flush=True)
                continue
            row = json.loads(open(f"{td}/o.json").read())["rows"][0]
            z = np.load(f"{td}/raw.npz")
            res = {k[4:]: z[k] for k in z.files if k.startswith("res_")}
            rec = {k[4:]: z[k] for k in z.files if k.startswith("rec_")}
        row["name"] = f"default+XLA_FLAGS={flags}"
        row["xla_flags"] = flags
        row["vs_reference"] = compare(row, res, rec, ref, a.early_moves)
        row["final_object_dev_mm_mean"] = row["vs_reference"]["final_object_dev_mm_mean"]
        if "default" in rows:
            row["speedup_vs_default"] = row["trials_per_s"] / rows["default"]["trials_per_s"]
        out["rows"].append(row)
        if "repeat" in row:
            _print_repeat(row["name"], row["repeat"])
        print(
            f"{row['name']}: compile {C.fmt_s(row['compile_s'])}  run {row['run_s']:.2f} s  "
            f"{row['trials_per_s']:.3g} trials/s  "
            f"speed-up vs default {row.get('speedup_vs_default', float('nan')):.2f}  "
            f"(child wall {time.perf_counter() - t:.0f} s)",
            flush=True,
        )
        est = time.perf_counter() - t
        C.write_json(a.out, out)
    out["wall_s"] = budget.elapsed()
    C.write_json(a.out, out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
