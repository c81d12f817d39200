"""``mjx-push tune SPEC.yaml --out DIR [--resume]``: a gradient-based gain-tuning job.

Bad input (the spec, its files, a resume that does not match, an unplaceable trial) and OS errors (a folder that
cannot be written) print one line on stderr and exit with status 2.
"""

from __future__ import annotations

import argparse
import logging
import sys
import time

import jax

from mjx_push import validation

from . import tuner
from .errors import SpecError
from .settings import ReportSpec
from .spec import load_spec
from .stats import overall


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="mjx-push tune",
        description="tune the controller gains by gradient on "
        "randomised MJX push trials, check the gradient estimators, report on held-out trials",
    )
    p.add_argument("spec", help="tuning spec YAML (see mjx_push/tuning/examples/ and docs/tuning.md)")
    p.add_argument("--out", required=True, help="output folder (checkpoints, report.md, tuned gains)")
    p.add_argument("--resume", action="store_true", help="continue the job in --out from its last checkpoint")
    p.add_argument("--steps", type=int, default=None, help="override the spec's steps")
    p.add_argument("--time-budget", type=float, default=None, help="override time_budget_s (s, whole job)")
    p.add_argument(
        "--perception",
        nargs="+",
        default=None,
        choices=["oracle", "cnn"],
        help="override report.perception (oracle, or oracle cnn); with --resume on a finished job only "
        "the final comparison runs again",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--quiet", action="store_true", help="log to DIR/log.txt only")
    return p


def _spec(args):
    spec = load_spec(args.spec)
    changes = {}
    if args.steps is not None:
        if args.steps < 0:
            raise SpecError(f"--steps: must be >= 0, got {args.steps}")
        changes["steps"] = args.steps
    if args.time_budget is not None:
        if not args.time_budget > 0:
            raise SpecError(f"--time-budget: must be > 0 s, got {args.time_budget:g}")
        changes["time_budget_s"] = args.time_budget
    if args.perception is not None:
        try:
            changes["report"] = ReportSpec.model_validate({**spec.report.model_dump(), "perception": args.perception})
        except validation.ValidationError as e:
            raise SpecError(f"--perception: {validation.describe(e, model=ReportSpec)}") from None
    if not changes:
        return spec
    try:
        return spec.replace(**changes)
    except validation.ValidationError as e:
        raise SpecError("--" + validation.describe(e)) from None


def main(argv=None) -> int:
    t_start = time.perf_counter()
    logging.getLogger("absl").setLevel(logging.ERROR)
    args = build_parser().parse_args(sys.argv[1:] if argv is None else list(argv))
    try:
        spec = _spec(args)
        with jax.enable_x64(spec.precision == "float64"):
            final = tuner.tune(
                spec, args.out, resume=args.resume, progress=not args.no_progress, echo=not args.quiet, t_start=t_start
            )
    except (validation.InputError, OSError) as e:
        print(f"mjx-push tune: error: {e}", file=sys.stderr)
        return 2
    row = overall(final["table"])
    print(
        f"{spec.name}: {final['steps_done']} steps ({final['estimator']}); held-out loss paper "
        f"{row['paper']['loss_mean']:.3f} -> tuned {row['tuned']['loss_mean']:.3f}; "
        f"success {row['paper']['success_rate'] * 100:.0f} % -> {row['tuned']['success_rate'] * 100:.0f} %; "
        f"wrote {args.out}/report.md"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
