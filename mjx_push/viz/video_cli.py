"""``mjx-push video DIR``: MP4 (and GIF) replays of recorded trials of a run or reproduce folder."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from mjx_push.scenario import ScenarioError, load_scenario
from mjx_push.viz import gl, video
from mjx_push.viz import record as trial_record


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="mjx-push video",
        description="Replay recorded trials of an `mjx-push run` or "
        "`mjx-push reproduce` folder as MP4 videos (MuJoCo's renderer; headless: EGL on a "
        "GPU machine, OSMesa on a CPU one).",
    )
    p.add_argument("folder", help="an `mjx-push run --out` or `mjx-push reproduce --out` folder")
    which = p.add_mutually_exclusive_group(required=True)
    which.add_argument("--trial", type=int, metavar="N", help="trial N (in a reproduce folder: of --unit)")
    which.add_argument(
        "--worst",
        type=int,
        metavar="K",
        help="the K worst trials (missed targets first, then the "
        "largest y_targ); in a reproduce folder, per perception and experiment unless --unit",
    )
    which.add_argument("--median", action="store_true", help="the median trial by y_targ over the reached ones")
    p.add_argument(
        "--unit",
        metavar="KEY",
        help="in a reproduce folder: one result set, e.g. oracle_exp1_blue_square (the raw/KEY.npz file)",
    )
    p.add_argument(
        "--scenario",
        metavar="FILE",
        help="the run's scenario, for a run folder written before results.json recorded its scene",
    )
    p.add_argument(
        "--out", metavar="DIR", help="where the videos go (default: FOLDER/videos, where the HTML report links them)"
    )
    p.add_argument("--gif", action="store_true", help="also write a GIF of each video")
    p.add_argument(
        "--gif-width", type=int, default=480, help="the GIF's width in pixels (default 480; at most the video's)"
    )
    p.add_argument(
        "--width",
        type=int,
        default=480,
        help="width of each scene view in pixels, a multiple of 16 (default 480: 960 x 528 frames)",
    )
    p.add_argument(
        "--frames-per-move",
        type=int,
        default=2,
        help="frames from one move to the next, interpolated (default 2; 1: the recorded poses only)",
    )
    p.add_argument("--fps", type=int, default=12, help="frames per second (default 12)")
    return p


def choose(sets, args) -> list:
    """``(TrialSet, trial)`` pairs that ``args`` asks for (``RecordError`` naming the option when it cannot)."""
    if args.unit is not None:
        keep = [s for s in sets if s.prefix == f"{args.unit}_"]
        if not keep:
            keys = [s.prefix[:-1] for s in sets if s.prefix] or ["none: this is a run folder"]
            raise trial_record.RecordError(f"--unit {args.unit}: not in {args.folder}; its units: {', '.join(keys)}")
        sets = keep
    if args.trial is not None:
        if len(sets) > 1:
            keys = ", ".join(s.prefix[:-1] for s in sets)
            raise trial_record.RecordError(
                f"--trial: {args.folder} holds {len(sets)} result sets; name one with --unit KEY ({keys})"
            )
        sets[0].trial(args.trial)  # range check before anything renders
        return [(sets[0], args.trial)]
    if args.worst is not None and args.worst < 1:
        raise trial_record.RecordError(f"--worst {args.worst}: must be >= 1")
    out = []
    for group in trial_record.by_experiment(sets).values():
        out += trial_record.pick(group, "median") if args.median else trial_record.pick(group, "worst", args.worst)
    return out


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        options = video.VideoOptions(
            width=args.width, frames_per_move=args.frames_per_move, fps=args.fps, gif=args.gif, gif_width=args.gif_width
        )
    except ValueError as e:  # named as VideoOptions' fields, which are the options' names
        print(f"mjx-push video: error: --{str(e).replace('_', '-')}", file=sys.stderr)
        return 2
    try:
        scenario = load_scenario(args.scenario) if args.scenario else None
        chosen = choose(trial_record.load_folder(args.folder, scenario), args)
        out_dir = Path(args.out) if args.out else Path(args.folder) / trial_record.VIDEO_DIR
        for ts, i in chosen:
            for path in video.trial_video(ts.trial(i), out_dir, options):
                print(f"wrote {path} ({ts.name} trial {i}: {ts.outcome(i)})")
    except (trial_record.RecordError, gl.GLUnavailable, ScenarioError) as e:
        print(f"mjx-push video: error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
