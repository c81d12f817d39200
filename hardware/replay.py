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

import numpy as np

from mjx_push import control, schedule
from mjx_push.hardware.perceivers import CNNPerception
from mjx_push.hardware.push_control import controller_step, hold_work_height, target_offset
from mjx_push.hardware.robot import rotation_angle_deg
from mjx_push.hardware.runlog import read_run
from mjx_push.tactile import preprocess as pre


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
    max_diff: dict = field(
        default_factory=lambda: {
            "image": 0.0,
            "prediction_mm": 0.0,
            "prediction_deg": 0.0,
            "command_mm": 0.0,
            "command_deg": 0.0,
            "distance_mm": 0.0,
        }
    )
    notes: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.mismatches

    def bump(self, key: str, value) -> None:
        """Raise the largest difference seen for ``key`` (a :class:`ReplayTolerance` field) to ``value``."""
        self.max_diff[key] = max(self.max_diff[key], float(value))


@dataclass(frozen=True)
class _Setup:
    """What a run logged about its set-up that every move's replay needs."""

    gains: object
    T_start: np.ndarray
    T_target: np.ndarray
    W: np.ndarray
    stop_radius: float
    hold: bool
    params: pre.PreprocessParams

    @classmethod
    def from_meta(cls, meta: dict) -> _Setup:
        gains = schedule.controller_from_dict(meta["gains"])  # a gain set or a schedule, as the run logged it
        return cls(
            gains=gains,
            T_start=np.asarray(meta["T_base_start"], np.float64),
            T_target=np.asarray(meta["T_base_target"], np.float64),
            W=np.asarray(meta["work_frame"], np.float64),
            stop_radius=float(np.asarray(gains.stop_radius)),
            # Logs written before hold_height existed held no height.
            hold=bool(meta.get("deploy", {}).get("hold_height", False)),
            params=pre.PreprocessParams.from_dict(meta["perception"]["preprocess"]),
        )


def _perception(pmeta: dict, checkpoint: str | None, params, rep: ReplayReport) -> CNNPerception | None:
    """The run's CNN (``checkpoint`` overrides it), checked against the logged one; None for a non-CNN run."""
    if pmeta["kind"] != "cnn":
        rep.notes.append(
            f"perception {pmeta['kind']!r} is not a function of the frame: the logged predictions "
            "drive the controller (preprocessing and controller checked)"
        )
        return None
    cnn = CNNPerception(checkpoint or pmeta["checkpoint"])
    if cnn.digest != pmeta.get("sha256"):
        rep.notes.append(
            f"checkpoint {cnn.checkpoint} differs from the one the run used "
            f"(sha256 {cnn.digest[:12]} vs {str(pmeta.get('sha256'))[:12]})"
        )
    if cnn.params.to_dict() != params.to_dict():
        rep.mismatches.append(f"preprocessing: checkpoint {cnn.params.to_dict()} vs run {params.to_dict()}")
    return cnn


def _check_log(run, rep: ReplayReport) -> None:
    """Notes on an empty or unfinished log; a mismatch where the summary's move count disagrees with the log."""
    if not run.moves:
        rep.notes.append("the log holds no moves")
    if run.summary is None:
        rep.notes.append("the run has no summary.json (it was killed?): replaying the moves it logged")
    elif run.summary.get("moves") is not None and run.summary["moves"] != len(run.moves):
        rep.mismatches.append(f"summary says {run.summary['moves']} moves, the log holds {len(run.moves)}")


def _prediction(run, k: int, where: str, params, cnn, tol: ReplayTolerance, rep: ReplayReport) -> np.ndarray:
    """Move ``k``'s frame preprocessed again and perceived again (logged prediction without a CNN), compared."""
    logged_img = run.processed(k)
    frame = run.frame(k)
    if frame is not None:
        img = pre.preprocess_cv(frame, params)
        d = float(np.max(np.abs(img - logged_img))) if img.shape == logged_img.shape else math.inf
        rep.bump("image", d)
        if d > tol.image:
            rep.mismatches.append(
                f"{where}: preprocessed image differs from the log by {d:.3g} (tolerance {tol.image:g})"
            )
    else:
        img = logged_img
    logged_pred = np.asarray(run.moves[k]["prediction"], np.float64)
    if cnn is None:
        return logged_pred
    pred = cnn(img)
    dz, da = abs(pred[0] - logged_pred[0]), float(np.max(np.abs(pred[1:] - logged_pred[1:])))
    rep.bump("prediction_mm", dz)
    rep.bump("prediction_deg", da)
    if dz > tol.prediction_mm or da > tol.prediction_deg:
        rep.mismatches.append(
            f"{where}: prediction {np.round(pred, 4).tolist()} vs logged "
            f"{np.round(logged_pred, 4).tolist()} (|dz| {dz:.3g} mm, |d angle| {da:.3g} deg; "
            f"tolerance {tol.prediction_mm:g} mm, {tol.prediction_deg:g} deg)"
        )
    return pred


def _check_stop(rec: dict, where: str, T_sensor, setup: _Setup, tol: ReplayTolerance, rep: ReplayReport) -> None:
    """The stop test again: the distance to the target and whether the run should have stopped here."""
    dist, _ = target_offset(T_sensor, setup.T_target)
    dd = abs(dist - float(rec["distance_mm"]))
    rep.bump("distance_mm", dd)
    if dd > tol.distance_mm:
        rep.mismatches.append(f"{where}: distance {dist:.4f} mm vs logged {rec['distance_mm']:.4f} mm")
    reached = dist < setup.stop_radius
    if reached != (rec.get("event") == "reached"):
        rep.mismatches.append(
            f"{where}: the replay {'stops' if reached else 'does not stop'} here "
            f"(distance {dist:.2f} mm, stop radius {setup.stop_radius:g} mm) but the log "
            f"{'stopped' if rec.get('event') == 'reached' else 'went on'}"
        )


def _replay_move(run, k: int, state, cnn, setup: _Setup, tol: ReplayTolerance, rep: ReplayReport):
    """Replay move ``k`` against its record; returns the controller state after it."""
    rec = run.moves[k]
    rep.moves += 1
    where = f"move {rec.get('move', k)}"
    if rec.get("move") != k:
        rep.mismatches.append(f"{where}: out of order (expected move {k})")
    pred = _prediction(run, k, where, setup.params, cnn, tol, rep)
    T_sensor = np.asarray(rec["sensor"], np.float64)
    _check_stop(rec, where, T_sensor, setup, tol, rep)
    if rec.get("command") is None:
        if rec.get("event") is None:
            rep.mismatches.append(f"{where}: no command logged and no event to explain it")
        if k != len(run.moves) - 1:
            rep.mismatches.append(f"{where}: moves follow a move that ended the run ({rec.get('event')})")
        return state
    state, _, T_cmd = controller_step(setup.gains, state, T_sensor, pred, setup.T_target)
    if setup.hold:
        T_cmd = hold_work_height(T_cmd, setup.T_start, setup.W)
    logged = np.asarray(rec["command"], np.float64)
    dmm = float(np.linalg.norm(T_cmd[:3, 3] - logged[:3, 3]))
    ddeg = rotation_angle_deg(T_cmd[:3, :3], logged[:3, :3])
    rep.commands += 1
    rep.bump("command_mm", dmm)
    rep.bump("command_deg", ddeg)
    if dmm > tol.command_mm or ddeg > tol.command_deg:
        rep.mismatches.append(
            f"{where}: command differs from the log by {dmm:.4g} mm and {ddeg:.4g} deg "
            f"(tolerance {tol.command_mm:g} mm, {tol.command_deg:g} deg)"
        )
    return state


def replay_run(path, checkpoint: str | None = None, tol: ReplayTolerance = ReplayTolerance()) -> ReplayReport:
    """Replay the run directory ``path`` (see the module docstring); ``checkpoint`` overrides the logged one."""
    run = read_run(path)
    rep = ReplayReport()
    setup = _Setup.from_meta(run.meta)
    cnn = _perception(run.meta["perception"], checkpoint, setup.params, rep)
    _check_log(run, rep)
    state = control.init_state()
    for k in range(len(run.moves)):
        state = _replay_move(run, k, state, cnn, setup, tol, rep)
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
    p.add_argument(
        "--tol-mm",
        type=float,
        default=d.command_mm,
        help=f"tolerance on commanded position, prediction depth and distance (mm, default {d.command_mm:g})",
    )
    p.add_argument(
        "--tol-deg",
        type=float,
        default=d.command_deg,
        help=f"tolerance on commanded orientation and predicted angles (deg, default {d.command_deg:g})",
    )
    p.add_argument(
        "--tol-image",
        type=float,
        default=d.image,
        help=f"tolerance per pixel of the preprocessed image (default {d.image:g})",
    )
    return p


def main(argv=None) -> int:
    """``mjx-push replay``: returns 0 (reproduced), 1 (mismatch) or 2 (unreadable log)."""
    args = build_parser().parse_args(argv)
    try:
        tol = ReplayTolerance(
            image=args.tol_image,
            prediction_mm=args.tol_mm,
            prediction_deg=args.tol_deg,
            command_mm=args.tol_mm,
            command_deg=args.tol_deg,
            distance_mm=args.tol_mm,
        )
        rep = replay_run(args.run, args.checkpoint, tol)
    except (FileNotFoundError, ValueError, KeyError) as e:
        print(f"mjx-push replay: error: {args.run}: {type(e).__name__}: {e}", file=sys.stderr)
        return 2
    for note in rep.notes:
        print(f"note: {note}")
    diffs = ", ".join(f"{k} {v:.3g}" for k, v in rep.max_diff.items())
    if rep.ok:
        print(
            f"replay {args.run}: {rep.moves} moves, {rep.commands} commands reproduced within "
            f"{tol.command_mm:g} mm / {tol.command_deg:g} deg (largest differences: {diffs})"
        )
        return 0
    for line in rep.mismatches:
        print(f"MISMATCH {line}", file=sys.stderr)
    print(
        f"replay {args.run}: {len(rep.mismatches)} mismatch(es) in {rep.moves} moves (largest differences: {diffs})",
        file=sys.stderr,
    )
    return 1


if __name__ == "__main__":
    sys.exit(main())
