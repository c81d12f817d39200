"""Bias, variance and cost of the tuner's gradient estimators on the MJX closed loop (default elliptic physics).

Estimators, each on ``--batches`` disjoint batches of ``--batch`` training trials (Experiment 1 cells of the blue
square: 7 contact offsets x 3 angles, domain-randomised, fresh perception noise per trial), at Table 1's gains:

* ``pathwise``: exact derivatives of the realisation through ``mjx_adapter`` (``--mode forward | reverse``);
* ``smoothed_pathwise``: the same with contacts from distance in the derivatives only (``--smoothing-mm``);
* ``smoothed``: the zero-order antithetic Gaussian estimator (``--sigma``, ``--pairs`` per trial).

References, over the union of all batches (common random numbers): ``fd``, central differences of the batch-mean
objective at step ``--fd-step`` (default ``--sigma``), and ``fd_smoothed``, central differences of the
Gaussian-smoothed objective ``E F(theta + sigma eps)`` (``--ref-samples`` shared draws of ``eps`` per trial).
For each estimator and batch size: bias (the mean over batches minus each reference, its norm, relative norm and
cosine, and the standard error of that mean), variance across batches (trace of the covariance), the mean
per-batch cosine with each reference, and cost per gradient (wall seconds after a warm-up call, and trial
evaluations). Prints JSON (``--out`` writes it):

    python benchmarks/estimator_compare.py --batch 2 --batches 3 --moves 6 --fast-compile --out /tmp/ec.json  # CPU
    python benchmarks/estimator_compare.py --batch 64 256 --batches 4 --moves 60 --ref-samples 2 --chunk 1024 \
        --out ec.json                                                                                     # GPU
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import _common  # noqa: E402
import jax  # noqa: E402
import numpy as np  # noqa: E402

from mjx_push import mjx_adapter  # noqa: E402
from mjx_push.tuning import estimators as est  # noqa: E402
from mjx_push.tuning import mjx_problem  # noqa: E402
from mjx_push.tuning import problem as problem_mod  # noqa: E402
from mjx_push.tuning import spec as spec_mod  # noqa: E402

NAMES = ("pathwise", "smoothed_pathwise", "smoothed")
OFFSETS_MM = [-15, -10, -5, 0, 5, 10, 15]
ANGLES_DEG = [-10, 0, 10]


def build_spec(args, n_trials: int) -> spec_mod.TuneSpec:
    cells = len(OFFSETS_MM) * len(ANGLES_DEG)
    target = [0, 200, 400, 0, 0, 0]
    d = {
        "name": "estimator_compare",
        "seed": args.seed,
        "max_moves": args.moves,
        "precision": args.precision,
        "train": {
            "surfaces": [args.surface],
            "starts": ["start1"],
            "contact_offset_mm": OFFSETS_MM,
            "contact_angle_deg": ANGLES_DEG,
            "trials": math.ceil(n_trials / cells),
            "target": target,
        },
        "heldout": {"surfaces": [args.surface], "starts": ["start2"], "target": target},
        "free": {f: True for f in args.free if "." not in f} | _vector_free(args.free),
        "estimator": {
            "name": "pathwise",
            "sigma": args.sigma,
            "pairs": args.pairs,
            "mode": args.mode,
            "smoothing_mm": args.smoothing_mm,
            "smoothing_strength": args.smoothing_strength,
        },
        "chunk": args.chunk,
        "fast_compile": args.fast_compile,
    }
    return spec_mod.parse_spec(d, source="estimator_compare")


def _vector_free(names) -> dict:
    out = {}
    for n in names:
        if "." in n:
            f, ch = n.split(".")
            out.setdefault(f, []).append(ch)
    return out


def smoothed_fd_plan(problem, theta, rows, sigma: float, h: float, samples: int, rng) -> problem_mod.Plan:
    """Central differences of ``E F(theta + sigma eps)`` along each coordinate, ``samples`` shared draws a trial."""
    d, B = len(theta), rows.n
    eps = rng.standard_normal((B, samples, d))
    base = np.asarray(theta)[None, None] + sigma * eps  # (B, S, d)
    e = np.eye(d)[None, None]  # (1, 1, d, d): row j moves coordinate j
    thetas = np.stack([base[:, :, None] + h * e, base[:, :, None] - h * e], 3)  # (B, S, d, 2, d)

    def finish(ev, _):
        L = ev.loss.reshape(B, samples, d, 2)
        ok = np.all(np.isfinite(L), (1, 2, 3))
        D = ((L[..., 0] - L[..., 1]) / (2 * h)).mean(1)  # (B, d)
        return est.GradResult(
            "fd_smoothed",
            float(np.mean(L[ok])),
            D[ok].mean(0),
            D[ok].std(0, ddof=1) / np.sqrt(max(ok.sum(), 1)),
            L.size,
            0,
            int((~ok).sum()),
            D,
        )

    return problem_mod.Plan(thetas.reshape(-1, d), rows.repeat(samples * d * 2), None, finish, "fd_smoothed")


def _plan(problem, name, theta, rows, args, rng):
    smoothing = mjx_adapter.ContactSmoothing(args.smoothing_mm, args.smoothing_strength)
    return est.make_plan(
        problem,
        name,
        theta,
        rows,
        args.sigma,
        args.pairs,
        rng,
        args.mode == "reverse",
        smoothing if name == "smoothed_pathwise" else None,
    )


def _timed_estimates(problem, name, theta, batches, args) -> tuple[list, list]:
    rng = np.random.default_rng([args.seed, 5])
    problem_mod.execute(problem, [_plan(problem, name, theta, batches[0], args, rng)])  # warm-up: compiles
    out, times = [], []
    for rows in batches:
        t = time.perf_counter()
        out.append(problem_mod.execute(problem, [_plan(problem, name, theta, rows, args, rng)])[0])
        times.append(time.perf_counter() - t)
    return out, times


def summarize(results: list, times: list, refs: dict) -> dict:
    G = np.stack([r.grad for r in results])  # (K, d)
    K = len(G)
    mean = G.mean(0)
    var = G.var(0, ddof=1) if K > 1 else np.zeros(G.shape[1])
    out = {
        "grad_mean": mean,
        "grad_sd_across_batches": np.sqrt(var),
        "variance_trace": float(var.sum()),
        "bias_se": float(np.sqrt(var.sum() / K)),
        "n_bad": int(sum(r.n_bad for r in results)),
        "wall_s_per_gradient": float(np.mean(times)),
        "rows_per_gradient": results[0].rows,
        "jvp_rows_per_gradient": results[0].jvp_rows,
        "vjp_rows_per_gradient": results[0].vjp_rows,
    }
    for k, ref in refs.items():
        b = mean - ref.grad
        out[f"vs_{k}"] = {
            "bias": b,
            "bias_norm": float(np.linalg.norm(b)),
            "bias_rel": est.rel_error(mean, ref.grad),
            "cosine_of_mean": est.cosine(mean, ref.grad),
            "mean_batch_cosine": float(np.mean([est.cosine(g, ref.grad) for g in G])),
            "variance_over_ref_norm2": float(var.sum() / max(np.sum(ref.grad**2), 1e-300)),
        }
    return out


def run(args, write=lambda out: None) -> dict:
    """Every estimator at every batch size; ``write(partial results)`` after the references and each item."""
    K, Bmax = args.batches, max(args.batch)
    problem = mjx_problem.MJXProblem(build_spec(args, K * Bmax), log=lambda m: print(m, flush=True))
    ids = problem.train_ids[: K * Bmax]
    if len(ids) < K * Bmax:
        raise SystemExit(f"the pool has {len(ids)} training trials; {K} x {Bmax} needed")
    theta = np.zeros(problem.param.d)
    all_rows = problem.rows(ids)
    rng = np.random.default_rng([args.seed, 3])
    h = args.fd_step or args.sigma
    plans = {
        "fd": lambda: est.fd_plan(problem, theta, all_rows, h),
        "fd_smoothed": lambda: smoothed_fd_plan(problem, theta, all_rows, args.sigma, h, args.ref_samples, rng),
    }
    t = time.perf_counter()
    refs = dict(zip(args.references, problem_mod.execute(problem, [plans[k]() for k in args.references]), strict=True))
    out = {
        "coordinates": problem.param.names(),
        "reference_s": time.perf_counter() - t,
        "references": {k: {"grad": r.grad, "se": r.se, "rows": r.rows, "value": r.value} for k, r in refs.items()},
        "estimators": {},
    }
    print(json.dumps({"references": out["references"]}, default=_jsonable), flush=True)
    write(out)
    for B in args.batch:
        batches = [problem.rows(ids[k * B : (k + 1) * B]) for k in range(K)]
        for name in args.estimators:
            res, times = _timed_estimates(problem, name, theta, batches, args)
            out["estimators"].setdefault(str(B), {})[name] = s = summarize(res, times, refs)
            print(json.dumps({"batch": B, "estimator": name, **s}, default=_jsonable), flush=True)
            write(out)
    return out


def _jsonable(x):
    return np.asarray(x).tolist()


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--batch", type=int, nargs="+", default=[2], help="trials per gradient (one or more sizes)")
    ap.add_argument("--batches", type=int, default=3, help="independent batches per size (>= 2 for a variance)")
    ap.add_argument("--moves", type=int, default=8)
    ap.add_argument("--surface", default="planar", choices=["planar", "convex", "concave"])
    ap.add_argument("--free", nargs="+", default=["align_kp", "align_kd", "kp.alpha"])
    ap.add_argument("--estimators", nargs="+", default=list(NAMES), choices=NAMES)
    ap.add_argument("--mode", default="forward", choices=["forward", "reverse"], help="pathwise derivatives")
    ap.add_argument("--sigma", type=float, default=0.1, help="zero-order smoothing sd in theta")
    ap.add_argument("--pairs", type=int, default=4, help="antithetic pairs per trial (smoothed)")
    ap.add_argument("--fd-step", type=float, default=None, help="reference FD step (default: --sigma)")
    ap.add_argument("--ref-samples", type=int, default=4, help="shared eps draws a trial for fd_smoothed")
    ap.add_argument("--references", nargs="+", default=["fd", "fd_smoothed"], choices=["fd", "fd_smoothed"])
    ap.add_argument("--smoothing-mm", type=float, default=2.0)
    ap.add_argument("--smoothing-strength", type=float, default=0.01)
    ap.add_argument("--precision", default="float32", choices=["float32", "float64"])
    ap.add_argument("--chunk", type=int, default=8, help="trials per compiled call (plain and derivative rows)")
    ap.add_argument("--fast-compile", action="store_true", help="XLA's quick CPU compile (runs slower)")
    ap.add_argument("--out", default=None)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    if args.batches < 2:
        ap.error("--batches: at least 2 (the variance across batches)")
    info = _common.device_info()
    _common.print_device(info)
    head = {"device": info, "config": vars(args)}

    def write(out):  # after every item, so that a run stopped by a time limit keeps what it measured
        if args.out:
            Path(args.out).write_text(json.dumps({**head, **out}, indent=1, default=_jsonable) + "\n")

    with jax.enable_x64(args.precision == "float64"):
        res = {**head, **run(args, write)}
    print(json.dumps(res, indent=1, default=_jsonable))
    return res


if __name__ == "__main__":
    main()
