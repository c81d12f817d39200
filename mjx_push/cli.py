"""The ``mjx-push`` command line: a thin layer over the library."""

from __future__ import annotations

import argparse
import logging
import sys


def _quiet_imports():
    logging.getLogger("absl").setLevel(logging.ERROR)


def _cmd_run(args) -> int:
    from mjx_push import run_job
    from mjx_push.scenario import load_scenario

    sc = load_scenario(args.scenario)
    if args.trials is not None:
        import dataclasses

        sc = dataclasses.replace(sc, trials=args.trials)
    try:
        run_job.check_schedule(args.chunk, args.pool_slots)
    except ValueError as e:  # --chunk / --pool-slots, named as run_scenario's fields
        print(f"mjx-push run: error: {e}", file=sys.stderr)
        return 2
    summary = run_job.run_scenario(sc, args.out, chunk=args.chunk, progress=not args.no_progress,
                                   pool_slots=args.pool_slots)
    print(f"{sc.name}: {run_job.format_summary(summary)}")
    print(f"wrote {args.out}/results.json, trajectories.npz, trajectories.png")
    return 0


#: Subcommands whose own argument parsers live with their code: name -> (module, help).
PASSTHROUGH = {
    "reproduce": ("mjx_push.reproduce", "reproduce the paper's Experiments 1-3 and write a report with figures"),
    "tune": ("mjx_push.tuning.cli", "tune the controller gains by gradient on randomised scenarios"),
    "train-tactile": ("mjx_push.tactile.train", "render the flat-surface data sets and train the pose CNN"),
    "eval-tactile": ("mjx_push.tactile.evaluate", "score a pose CNN checkpoint on real TacTip images (shear data)"),
    "deploy": ("mjx_push.hardware.deploy", "run the controller on a robot (a UR5 at an IP address, or sim)"),
    "replay": ("mjx_push.hardware.replay", "re-run a deploy run log through perception and controller offline"),
    "collect-tactile": ("mjx_push.hardware.collect", "collect a tactile data set on the robot for train-tactile"),
    "ur-sim": ("mjx_push.hardware.ur_sim.server", "serve a simulated UR5 controller (RTDE, dashboard) on loopback"),
}


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="mjx-push", description="MJX batch simulator of goal-driven tactile pushing")
    p.add_argument("--deterministic", action="store_true",
                   help="bit-for-bit reproducible runs on a GPU (XLA's deterministic ops; ~1.8x slower on an H100; "
                        "also MJX_PUSH_DETERMINISTIC=1); the CPU is deterministic already")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="simulate a scenario file as one vmapped batch")
    r.add_argument("scenario", help="scenario YAML (see mjx_push/scenes/examples/)")
    r.add_argument("--out", required=True, help="output folder")
    r.add_argument("--trials", type=int, default=None, help="override the trials per cell")
    r.add_argument("--chunk", type=int, default=None, help="trials per jitted call (default: 32 on CPU, 4096 on GPU)")
    r.add_argument("--pool-slots", type=int, default=None, metavar="N",
                   help="run the trials through a pool of N slots that starts the next trial as one ends (0: fixed "
                        "batches; default: a pool on CPU, and on GPU where the trials exceed one batch)")
    r.add_argument("--no-progress", action="store_true", help="no progress bar")
    r.set_defaults(func=_cmd_run)
    for name, (_, text) in PASSTHROUGH.items():
        sub.add_parser(name, help=f"{text} (see: mjx-push {name} --help)", add_help=False)
    return p


def main(argv=None) -> int:
    from mjx_push import compile_cache, determinism

    compile_cache.enable()  # persistent JAX compilation cache ($MJX_PUSH_CACHE_DIR, "off" disables)
    _quiet_imports()
    argv = sys.argv[1:] if argv is None else list(argv)
    deterministic = bool(argv) and argv[0] == "--deterministic"
    if deterministic:
        argv = argv[1:]
    try:
        if deterministic or determinism.requested():
            determinism.enable()
    except (ValueError, RuntimeError) as e:
        print(f"mjx-push: error: {e}", file=sys.stderr)
        return 2
    if argv and argv[0] in PASSTHROUGH:
        import importlib

        rc = importlib.import_module(PASSTHROUGH[argv[0]][0]).main(argv[1:])
        return rc if isinstance(rc, int) else 0
    args = build_parser().parse_args(argv)
    from mjx_push.scenario import ScenarioError

    try:
        return args.func(args)
    except (ScenarioError, FileNotFoundError) as e:
        print(f"mjx-push: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
