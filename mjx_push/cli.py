"""The ``mjx-push`` command line: a thin layer over the library.

Every subcommand turns bad input and OS errors (a missing, unreadable or unwritable file or folder) into one
line on stderr and exit status 2; nothing prints a traceback for them.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys

from mjx_push import determinism, quiet, validation
from mjx_push.engine import cache as compile_cache

#: Subcommands that never import JAX or MJX (the simulated robot controller starts in a fraction of a second).
LIGHT_COMMANDS = ("ur-sim",)
#: Subcommands whose own argument parsers live with their code: name -> (module, help).
PASSTHROUGH = {
    "check": ("mjx_push.check", "validate scenario, gains and tuning spec files without simulating"),
    "reproduce": ("mjx_push.reproduce.cli", "reproduce the paper's Experiments 1-3 and write a report with figures"),
    "tune": ("mjx_push.tuning.cli", "tune the controller gains by gradient on randomised scenarios"),
    "train-tactile": ("mjx_push.tactile.train", "render the flat-surface data sets and train the pose CNN"),
    "eval-tactile": ("mjx_push.tactile.evaluate", "score a pose CNN checkpoint on real TacTip images (shear data)"),
    "deploy": ("mjx_push.hardware.deploy_cli", "run the controller on a robot (a UR5 at an IP address, or sim)"),
    "replay": ("mjx_push.hardware.replay", "re-run a deploy run log through perception and controller offline"),
    "collect-tactile": ("mjx_push.hardware.collect_cli", "collect a tactile data set on the robot for train-tactile"),
    "ur-sim": ("mjx_push.hardware.ur_sim.server", "serve a simulated UR5 controller (RTDE, dashboard) on loopback"),
    "video": ("mjx_push.viz.video_cli", "replay recorded trials of a run or reproduce folder as MP4 / GIF videos"),
    "view": ("mjx_push.viz.view", "open a scenario's simulated model (its physics, trial 0 placed) in mujoco.viewer"),
}


def _cmd_run(args) -> int:
    # the simulator's modules load only for a command that simulates (the others start in a fraction of a second)
    from mjx_push import run_job  # noqa: PLC0415
    from mjx_push.engine.options import RunOptions  # noqa: PLC0415
    from mjx_push.scenario import load_scenario  # noqa: PLC0415

    sc = load_scenario(args.scenario)
    if args.pool_slots is not None and args.pool_slots < 0:
        raise validation.InputError(f"--pool-slots: must be an integer >= 0 (0: fixed batches), got {args.pool_slots}")
    if args.pool_slots and args.chunk is not None:
        raise validation.InputError(
            f"--chunk: sets fixed batches and cannot go with --pool-slots {args.pool_slots}; "
            "give one of them (--pool-slots 0 for fixed batches)"
        )
    if args.trials is not None:
        if args.trials < 1:
            raise validation.InputError(f"--trials: must be an integer >= 1, got {args.trials}")
        sc = sc.replace(trials=args.trials)
    try:
        options = RunOptions(
            chunk=args.chunk,
            slots=args.pool_slots or None,
            progress=not args.no_progress,
            layout="batch" if args.pool_slots == 0 else "auto",
            backend=args.backend,
        )
    except validation.ValidationError as e:
        raise validation.InputError("--" + validation.describe(e, model=RunOptions)) from None
    summary = run_job.run_scenario(sc, args.out, options)
    print(f"{sc.name}: {run_job.format_summary(summary)}")
    print(f"wrote {args.out}/results.json, trajectories.npz, trajectories.png")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="mjx-push", description="MJX batch simulator of goal-driven tactile pushing")
    p.add_argument(
        "--deterministic",
        action="store_true",
        help="bit-for-bit reproducible runs on a GPU (XLA's deterministic ops; slower; also "
        "MJX_PUSH_DETERMINISTIC=1); the CPU is deterministic already",
    )
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="simulate a scenario file's trials")
    r.add_argument("scenario", help="scenario YAML (see scenes/examples/)")
    r.add_argument("--out", required=True, help="output folder")
    r.add_argument("--trials", type=int, default=None, help="override the trials per cell")
    r.add_argument("--chunk", type=int, default=None, help="fixed batches of this many trials per call")
    r.add_argument(
        "--pool-slots",
        type=int,
        default=None,
        metavar="N",
        help="run the trials through a pool of N slots that starts the next trial as one ends (0: fixed "
        "batches; default: chosen for the device)",
    )
    r.add_argument("--no-progress", action="store_true", help="no progress bar")
    r.add_argument(
        "--backend",
        choices=("auto", "mjx", "mujoco"),
        default="mjx",
        help="mjx (batched MJX, the default: the calibration's engine), mujoco (C MuJoCo, a trial a "
        "core) or auto (the faster by a measured cost model)",
    )
    r.set_defaults(func=_cmd_run)
    for name, (_, text) in PASSTHROUGH.items():
        sub.add_parser(name, help=f"{text} (see: mjx-push {name} --help)", add_help=False)
    return p


def _dispatch(argv: list[str]) -> int:
    if argv and argv[0] in PASSTHROUGH:
        rc = importlib.import_module(PASSTHROUGH[argv[0]][0]).main(argv[1:])
        return rc if isinstance(rc, int) else 0
    args = build_parser().parse_args(argv)
    return args.func(args)


def main(argv=None) -> int:
    compile_cache.enable()  # persistent JAX compilation cache ($MJX_PUSH_CACHE_DIR, "off" disables)
    logging.getLogger("absl").setLevel(logging.ERROR)
    argv = sys.argv[1:] if argv is None else list(argv)
    deterministic = bool(argv) and argv[0] == "--deterministic"
    if deterministic:
        argv = argv[1:]
    name = argv[0] if argv else "mjx-push"
    if name not in LIGHT_COMMANDS:
        quiet.import_mjx()
    try:
        if deterministic or determinism.requested():
            determinism.enable()
        return _dispatch(argv)
    except (validation.InputError, determinism.DeterminismError) as e:
        print(f"mjx-push {name}: error: {e}", file=sys.stderr)
    except OSError as e:
        print(
            f"mjx-push {name}: error: {validation.show(e.filename) if e.filename else ''} {e.strerror or e}".strip(),
            file=sys.stderr,
        )
    except KeyboardInterrupt:
        print(f"mjx-push {name}: interrupted", file=sys.stderr)
        return 130
    return 2


if __name__ == "__main__":
    sys.exit(main())
