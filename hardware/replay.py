"""``mjx-push replay RUNDIR``: re-run a deploy log through perception and the controller, offline.

For every logged move, in order: the raw frame (when logged) is preprocessed
again with the run's parameters and compared with the logged CNN input; the
CNN of the run's checkpoint runs on it and its prediction is compared with
the logged one; the stop test (distance to the target) is recomputed from the
logged sensor pose; and the jitted ``control.step`` (the same call as the
deploy loop, its state carried from move to move from a fresh start) gives
the command, compared with the logged command. Any difference above the
tolerances (:class:`ReplayTolerance`) is a mismatch: reported move by move,
exit code 1. Exit 0 when everything reproduces, 2 for an unreadable log.

A run with ``perception: oracle`` (simulation only) cannot be re-perceived
from its frames; its logged predictions are fed to the controller instead,
so only preprocessing and the controller are checked (said in the report).
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from mjx_push.hardware.robot import rotation_angle_deg


@dataclass(frozen=True)
class ReplayTolerance:
    """Largest differences accepted between the log and the replay.

    ``image``: per pixel of the preprocessed image (0..1); ``prediction_mm`` /
    ``prediction_deg``: CNN depth (mm) and angles (deg); ``command_mm``: commanded
    tip position; ``command_deg``: commanded orientation (angle of the relative
    rotation); ``distance_mm``: the stop test's distance. The defaults allow
    float32 rounding across CPUs/XLA builds, far below anything that matters on
    a robot (on the machine that recorded the run the replay is exact).
    """

    image: float = 1e-5
    prediction_mm: float = 1e-3
    prediction_deg: float = 1e-3
    command_mm: float = 1e-3
    command_deg: float = 1e-3
    distance_mm: float = 1e-3

    def __post_init__(self):
        for name in self.__dataclass_fields__:
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"ReplayTolerance.{name}: expected a finite number >= 0, got {v!r}")


@dataclass
class ReplayReport:
    """Outcome of :func:`replay_run`: ``mismatches`` (one line each), the largest differences, notes."""

    moves: int = 0
    commands: int = 0
    mismatches: list[str] = field(default_factory=list)
    max_diff: dict = field(default_factory=lambda: {"image": 0.0, "prediction_mm": 0.0, "prediction_deg": 0.0,
                                                    "command_mm": 0.0, "command_deg": 0.0, "distance_mm": 0.0})
    notes: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.mismatches

    def _bump(self, key, value):
        self.max_diff[key] = max(self.max_diff[key], float(value))


def replay_run(path, checkpoint: Optional[str] = None, tol: ReplayTolerance = ReplayTolerance()) -> ReplayReport:
    """Replay the run directory ``path`` (see the module docstring); ``checkpoint`` overrides the logged one."""
    from mjx_push import control, schedule
    from mjx_push.hardware.deploy import CNNPerception, controller_step, hold_work_height, target_offset
    from mjx_push.hardware.runlog import read_run
    from mjx_push.tactile import preprocess as pre

    run = read_run(path)
    meta = run.meta
    rep = ReplayReport()
    gains = schedule.controller_from_dict(meta["gains"])  # a gain set or a schedule, as the run logged it
    T_target = np.asarray(meta["T_base_target"], np.float64)
    stop_radius = float(np.asarray(gains.stop_radius))
    # Logs written before hold_height existed held no height.
    hold = bool(meta.get("deploy", {}).get("hold_height", False))
    T_start = np.asarray(meta["T_base_start"], np.float64)
    W = np.asarray(meta["work_frame"], np.float64)
    pmeta = meta["perception"]
    params = pre.PreprocessParams.from_dict(pmeta["preprocess"])
    cnn = None
    if pmeta["kind"] == "cnn":
        cnn = CNNPerception(checkpoint or pmeta["checkpoint"])
        if cnn.digest != pmeta.get("sha256"):
            rep.notes.append(f"checkpoint {cnn.checkpoint} differs from the one the run used "
                             f"(sha256 {cnn.digest[:12]} vs {str(pmeta.get('sha256'))[:12]})")
        if cnn.params.to_dict() != params.to_dict():
            rep.mismatches.append(f"preprocessing: checkpoint {cnn.params.to_dict()} vs run {params.to_dict()}")
    else:
        rep.notes.append(f"perception {pmeta['kind']!r} is not a function of the frame: the logged predictions "
                         "drive the controller (preprocessing and controller checked)")
    if not run.moves:
        rep.notes.append("the log holds no moves")
    if run.summary is None:
        rep.notes.append("the run has no summary.json (it was killed?): replaying the moves it logged")
    elif run.summary.get("moves") is not None and run.summary["moves"] != len(run.moves):
        rep.mismatches.append(f"summary says {run.summary['moves']} moves, the log holds {len(run.moves)}")

    state = control.init_state()
    for k, rec in enumerate(run.moves):
        rep.moves += 1
        where = f"move {rec.get('move', k)}"
        if rec.get("move") != k:
            rep.mismatches.append(f"{where}: out of order (expected move {k})")
        logged_img = run.processed(k)
        frame = run.frame(k)
        if frame is not None:
            img = pre.preprocess_cv(frame, params)
            d = float(np.max(np.abs(img - logged_img))) if img.shape == logged_img.shape else math.inf
            rep._bump("image", d)
            if d > tol.image:
                rep.mismatches.append(f"{where}: preprocessed image differs from the log by {d:.3g} "
                                      f"(tolerance {tol.image:g})")
        else:
            img = logged_img
        logged_pred = np.asarray(rec["prediction"], np.float64)
        if cnn is not None:
            pred = cnn(img)
            dz, da = abs(pred[0] - logged_pred[0]), float(np.max(np.abs(pred[1:] - logged_pred[1:])))
            rep._bump("prediction_mm", dz)
            rep._bump("prediction_deg", da)
            if dz > tol.prediction_mm or da > tol.prediction_deg:
                rep.mismatches.append(f"{where}: prediction {np.round(pred, 4).tolist()} vs logged "
                                      f"{np.round(logged_pred, 4).tolist()} (|dz| {dz:.3g} mm, |d angle| {da:.3g} deg; "
                                      f"tolerance {tol.prediction_mm:g} mm, {tol.prediction_deg:g} deg)")
        else:
            pred = logged_pred
        T_sensor = np.asarray(rec["sensor"], np.float64)
        dist, _ = target_offset(T_sensor, T_target)
        dd = abs(dist - float(rec["distance_mm"]))
        rep._bump("distance_mm", dd)
        if dd > tol.distance_mm:
            rep.mismatches.append(f"{where}: distance {dist:.4f} mm vs logged {rec['distance_mm']:.4f} mm")
        reached = dist < stop_radius
        if reached != (rec.get("event") == "reached"):
            rep.mismatches.append(f"{where}: the replay {'stops' if reached else 'does not stop'} here "
                                  f"(distance {dist:.2f} mm, stop radius {stop_radius:g} mm) but the log "
                                  f"{'stopped' if rec.get('event') == 'reached' else 'went on'}")
        if rec.get("command") is None:
            if rec.get("event") is None:
                rep.mismatches.append(f"{where}: no command logged and no event to explain it")
            if k != len(run.moves) - 1:
                rep.mismatches.append(f"{where}: moves follow a move that ended the run ({rec.get('event')})")
            continue
        state, _, T_cmd = controller_step(gains, state, T_sensor, pred, T_target)
        if hold:
            T_cmd = hold_work_height(T_cmd, T_start, W)
        logged = np.asarray(rec["command"], np.float64)
        dmm = float(np.linalg.norm(T_cmd[:3, 3] - logged[:3, 3]))
        ddeg = rotation_angle_deg(T_cmd[:3, :3], logged[:3, :3])
        rep.commands += 1
        rep._bump("command_mm", dmm)
        rep._bump("command_deg", ddeg)
        if dmm > tol.command_mm or ddeg > tol.command_deg:
            rep.mismatches.append(f"{where}: command differs from the log by {dmm:.4g} mm and {ddeg:.4g} deg "
                                  f"(tolerance {tol.command_mm:g} mm, {tol.command_deg:g} deg)")
    return rep


def build_parser() -> argparse.ArgumentParser:
    d = ReplayTolerance()
    p = argparse.ArgumentParser(
        prog="mjx-push replay",
        description="Re-run a deploy run log (mjx-push deploy --log RUNDIR) through preprocessing, the CNN and the "
                    "jitted controller offline, and report any difference from the logged predictions and commands.",
        epilog="exit codes: 0 everything reproduces within the tolerances, 1 mismatch, 2 unreadable log",
    )
    p.add_argument("run", metavar="RUNDIR", help="run log directory")
    p.add_argument("--checkpoint", default=None, metavar="DIR", help="CNN checkpoint (default: the one the run logged)")
    p.add_argument("--tol-mm", type=float, default=d.command_mm,
                   help="tolerance on commanded position, prediction depth and distance "
                        f"(mm, default {d.command_mm:g})")
    p.add_argument("--tol-deg", type=float, default=d.command_deg,
                   help=f"tolerance on commanded orientation and predicted angles (deg, default {d.command_deg:g})")
    p.add_argument("--tol-image", type=float, default=d.image,
                   help=f"tolerance per pixel of the preprocessed image (default {d.image:g})")
    return p


def main(argv=None) -> int:
    """``mjx-push replay``: returns 0 (reproduced), 1 (mismatch) or 2 (unreadable log)."""
    args = build_parser().parse_args(argv)
    try:
        tol = ReplayTolerance(image=args.tol_image, prediction_mm=args.tol_mm, prediction_deg=args.tol_deg,
                              command_mm=args.tol_mm, command_deg=args.tol_deg, distance_mm=args.tol_mm)
        rep = replay_run(args.run, args.checkpoint, tol)
    except (FileNotFoundError, ValueError, KeyError) as e:
        print(f"mjx-push replay: error: {args.run}: {type(e).__name__}: {e}", file=sys.stderr)
        return 2
    for note in rep.notes:
        print(f"note: {note}")
    diffs = ", ".join(f"{k} {v:.3g}" for k, v in rep.max_diff.items())
    if rep.ok:
        print(f"replay {args.run}: {rep.moves} moves, {rep.commands} commands reproduced within "
              f"{tol.command_mm:g} mm / {tol.command_deg:g} deg (largest differences: {diffs})")
        return 0
    for line in rep.mismatches:
        print(f"MISMATCH {line}", file=sys.stderr)
    print(f"replay {args.run}: {len(rep.mismatches)} mismatch(es) in {rep.moves} moves "
          f"(largest differences: {diffs})", file=sys.stderr)
    return 1


if __name__ == "__main__":
    sys.exit(main())
