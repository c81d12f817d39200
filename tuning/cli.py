"""``mjx-push tune SPEC.yaml --out DIR [--resume]``: a gradient-based gain-tuning job."""

from __future__ import annotations

import argparse
import dataclasses
import logging
import sys
import time


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="mjx-push tune", description="tune the controller gains by gradient on "
                                "randomised MJX push trials, check the gradient estimators, report on held-out trials")
    p.add_argument("spec", help="tuning spec YAML (see mjx_push/tuning/examples/ and docs/tuning.md)")
    p.add_argument("--out", required=True, help="output folder (checkpoints, report.md, tuned gains)")
    p.add_argument("--resume", action="store_true", help="continue the job in --out from its last checkpoint")
    p.add_argument("--steps", type=int, default=None, help="override the spec's steps")
    p.add_argument("--time-budget", type=float, default=None, help="override time_budget_s (s, whole job)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--quiet", action="store_true", help="log to DIR/log.txt only")
    return p


def main(argv=None) -> int:
    t_start = time.perf_counter()
    logging.getLogger("absl").setLevel(logging.ERROR)
    args = build_parser().parse_args(sys.argv[1:] if argv is None else list(argv))
    from .spec import SpecError, load_spec

    try:
        spec = load_spec(args.spec)
        if args.steps is not None:
            if args.steps < 0:
                raise SpecError(f"--steps: must be >= 0, got {args.steps}")
            spec = dataclasses.replace(spec, steps=args.steps)
        if args.time_budget is not None:
            spec = dataclasses.replace(spec, time_budget_s=args.time_budget)
    except SpecError as e:
        print(f"mjx-push tune: error: {e}", file=sys.stderr)
        return 2
    import jax

    from . import tuner

    enable_x64 = getattr(jax, "enable_x64", None)
    if enable_x64 is None:  # older JAX
        from jax.experimental import enable_x64
    try:
        with enable_x64(spec.precision == "float64"):
            final = tuner.tune(spec, args.out, resume=args.resume, progress=not args.no_progress,
                               echo=not args.quiet, t_start=t_start)
    except (FileExistsError, tuner.TuneError) as e:
        print(f"mjx-push tune: error: {e}", file=sys.stderr)
        return 2
    allrow = [r for r in final["table"] if r["surface"] == "all" and r["object"] == "all"][0]
    print(f"{spec.name}: {final['steps_done']} steps ({final['estimator']}); held-out loss paper "
          f"{allrow['paper']['loss_mean']:.3f} -> tuned {allrow['tuned']['loss_mean']:.3f}; "
          f"success {allrow['paper']['success_rate'] * 100:.0f} % -> {allrow['tuned']['success_rate'] * 100:.0f} %; "
          f"wrote {args.out}/report.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
