"""Sample efficiency of the tuner's gradient estimators: held-out loss against simulated trials, with a random
search over the same free gains on the same trial budget (``mjx_push.tuning.efficiency``).

The problem: one object on the convex surface from randomised starts to randomised targets (sampled groups,
``mjx_push.tuning.groups``), held out on starts training never had (``heldout_new_in: [start]``), the default
elliptic physics. Methods: ``pathwise`` (``--mode forward | reverse``), ``smoothed_pathwise``, ``smoothed``
(zero-order) and ``random`` (a random search in ``[-radius, radius]`` of theta). The JSON (rewritten after every
method, so a run stopped by a time limit keeps what it measured) holds each curve, the random search's final
held-out loss as the target, every estimator's trials to reach it, the speed-up over the random search's budget,
the ranking and the winner; ``--png`` plots the curves. A results file is evidence for ``estimator: auto``
(``estimator.evidence: FILE``; the shipped one: ``tuning/evidence/sample_efficiency.json``).

    python benchmarks/sample_efficiency.py --tiny --out /tmp/se.json                              # CPU, ~3 min
    python benchmarks/sample_efficiency.py --train 256 --heldout 128 --batch 64 --budget 2048 --moves 120 \\
        --chunk 1024 --out se_gpu.json --png se_gpu.png                                          # GPU
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import _common  # noqa: E402
import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from mjx_push.tuning import efficiency  # noqa: E402
from mjx_push.tuning import spec as spec_mod  # noqa: E402
from mjx_push.tuning.mjx_problem import MJXProblem  # noqa: E402

METHODS = ("pathwise", "smoothed_pathwise", "smoothed", "random")
FREE = ("align_kp", "align_kd", "kp.z", "kp.alpha", "ki.alpha")
TINY = {
    "train": 4,
    "heldout": 2,
    "batch": 2,
    "budget": 12,
    "moves": 8,
    "chunk": 4,
    "fast_compile": True,
    "free": ["align_kp", "align_kd"],
    "per_round": 2,
}


def _free(names) -> dict:
    out = {}
    for n in names:
        field, _, ch = n.partition(".")
        out[field] = True if not ch else [*out.get(field, []), ch]
    return out


def build_spec(args) -> spec_mod.TuneSpec:
    """The benchmark's tuning problem as a spec (sampled groups on the convex surface)."""
    group = {
        "objects": args.objects,
        "surfaces": [args.surface],
        "start_region": {"margin_mm": 100.0, "bearing_deg": [-60.0, 60.0]},
        "target_region": {"margin_mm": 80.0, "distance_mm": [args.min_distance, args.max_distance]},
        "contact_offset_range_mm": [-10.0, 10.0],
        "contact_angle_range_deg": [-10.0, 10.0],
    }
    d = {
        "name": "sample_efficiency",
        "seed": args.seed,
        "max_moves": args.moves,
        "train": {**group, "sample": args.train},
        "heldout": {**group, "sample": args.heldout},
        "heldout_new_in": ["start"],
        "free": _free(args.free),
        "estimator": {"name": "pathwise", "sigma": args.sigma, "pairs": args.pairs, "mode": args.mode},
        "optimizer": {"learning_rate": args.learning_rate, "schedule": "constant"},
        "chunk": args.chunk,
        "jvp_chunk": args.jvp_chunk or args.chunk,
        "fast_compile": args.fast_compile,
        "primal_via_jvp": args.primal_via_jvp,
        "check": {"enabled": False},
    }
    return spec_mod.parse_spec(d, source="sample_efficiency")


def measure(problem, spec, args, write=lambda out: None, log=print, done: dict | None = None) -> dict:
    """Every method of ``args.methods`` on ``problem`` not in ``done`` (methods measured before); ``write(partial
    results)`` after each."""
    out = {
        "coordinates": problem.param.names(),
        "budget_trials": args.budget,
        "batch": args.batch,
        "methods": dict(done or {}),
    }
    for m in args.methods:
        if ("random_search" if m == "random" else m) in out["methods"]:
            log(f"{m}: measured before (--resume)")
            continue
        t0 = time.perf_counter()
        if m == "random":
            res = efficiency.run_random_search(
                problem, args.batch, args.budget, args.radius, args.per_round, args.seed, log
            )
            out["methods"]["random_search"] = res
        else:
            res = efficiency.run_estimator(
                problem, m, spec.estimator, spec.optimizer, args.batch, args.budget, args.seed, log
            )
            out["methods"][m] = res
        res["method_wall_s"] = time.perf_counter() - t0
        out.update(efficiency.rank(out["methods"]))
        write(out)
    return out


def plot(path, out: dict) -> None:
    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    for name, c in out["methods"].items():
        ax.plot(c["trials"], c["heldout_loss"], "o-" if name != "random_search" else "s--", label=name, ms=3)
    if out.get("target_loss") is not None:
        ax.axhline(out["target_loss"], color="grey", lw=0.8, ls=":", label="random search's final")
    ax.set_xlabel("training trials simulated")
    ax.set_ylabel("held-out loss (batch mean)")
    ax.set_title(f"sample efficiency; winner: {out.get('winner')}")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--methods", nargs="+", default=list(METHODS), choices=METHODS)
    ap.add_argument("--train", type=int, default=64, help="training trials in the pool")
    ap.add_argument("--heldout", type=int, default=32, help="held-out trials (scored after every step)")
    ap.add_argument("--batch", type=int, default=16, help="training trials a step (and per random candidate)")
    ap.add_argument("--budget", type=int, default=512, help="training trials each method may simulate")
    ap.add_argument("--moves", type=int, default=120)
    ap.add_argument("--surface", default="convex", choices=["planar", "convex", "concave"])
    ap.add_argument("--objects", nargs="+", default=["blue_square"])
    ap.add_argument("--min-distance", type=float, default=150.0, help="start-target distance range (mm)")
    ap.add_argument("--max-distance", type=float, default=300.0)
    ap.add_argument("--free", nargs="+", default=list(FREE), help="free gains: field or field.channel")
    ap.add_argument("--mode", default="forward", choices=["forward", "reverse"], help="pathwise derivatives")
    ap.add_argument("--sigma", type=float, default=0.1, help="smoothed: perturbation sd in theta")
    ap.add_argument("--pairs", type=int, default=2, help="smoothed: antithetic pairs a trial")
    ap.add_argument("--learning-rate", type=float, default=0.05)
    ap.add_argument("--radius", type=float, default=1.0, help="random search: the box in theta (log gains)")
    ap.add_argument("--per-round", type=int, default=8, help="random search: candidates per call")
    ap.add_argument("--chunk", type=int, default=8)
    ap.add_argument("--jvp-chunk", type=int, default=None)
    ap.add_argument("--fast-compile", action="store_true")
    ap.add_argument("--primal-via-jvp", action="store_true", help="plain rows through the jvp program (one compile)")
    ap.add_argument("--tiny", action="store_true", help="CPU test size: " + json.dumps(TINY))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=None, help="JSON file")
    ap.add_argument("--png", default=None, help="plot of the curves")
    ap.add_argument("--resume", action="store_true", help="keep the methods --out holds (same settings), run the rest")
    args = ap.parse_args(argv)
    if args.tiny:
        for k, v in TINY.items():
            setattr(args, k, v)
        # one compile: the forward-mode program where a derivative method runs, else the plain one
        args.primal_via_jvp = any(m in ("pathwise", "smoothed_pathwise") for m in args.methods)
    return args


#: Settings that may differ between a run and its --resume (the rest must match: the same problem and budget).
RESUMABLE = ("methods", "out", "png", "resume")


def previous_methods(args) -> dict:
    """The methods an earlier run with the same settings wrote to ``args.out`` (none if there is no file)."""
    if not args.out or not Path(args.out).exists():
        return {}
    old = json.loads(Path(args.out).read_text())
    mine = {k: v for k, v in vars(args).items() if k not in RESUMABLE}
    theirs = {k: v for k, v in old.get("config", {}).items() if k not in RESUMABLE}
    if json.loads(json.dumps(mine)) != theirs:
        diff = sorted(k for k in set(mine) | set(theirs) if mine.get(k) != theirs.get(k))
        raise SystemExit(f"--resume: {args.out} was measured with other settings: {diff}")
    return old.get("methods", {})


def main(argv=None) -> dict:
    args = parse_args(argv)
    info = _common.device_info()
    _common.print_device(info)
    head = {
        "benchmark": "sample_efficiency",
        "device": info["device"],
        "date": info["date"][:10],
        "device_info": info,
        "command": "python benchmarks/sample_efficiency.py " + " ".join(sys.argv[1:] if argv is None else argv),
        "config": vars(args),
    }
    done = previous_methods(args) if args.resume else {}
    spec = build_spec(args)
    problem = MJXProblem(spec, log=lambda m: print(m, flush=True))

    def write(out):
        _common.write_json(args.out, {**head, **out})
        if args.png:
            plot(args.png, out)

    out = {**head, **measure(problem, spec, args, write, lambda m: print(m, flush=True), done)}
    print(
        json.dumps(
            {
                k: out.get(k)
                for k in ("target_loss", "trials_to_target", "speedup_vs_random_search", "ranking", "winner")
            },
            indent=1,
        )
    )
    return out


if __name__ == "__main__":
    main()
