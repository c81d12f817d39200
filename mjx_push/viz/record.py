"""Recorded trials for replay: one trial's per-move poses and perception, read back from a run or reproduce folder.

A folder of ``mjx-push run`` (``results.json`` + ``trajectories.npz``) is one :class:`TrialSet`; a folder of
``mjx-push reproduce`` (``raw/*.npz``) holds one per (perception, experiment, object). Each move record has
both full poses (work frame, mm, quaternions w x y z), so a trial replays without re-simulating. This module
also picks trials to show (:func:`worst_order`, :func:`median_index`) and names their videos
(:func:`video_stem`), so that the HTML report can link a trial to its video by name alone.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from mjx_push import experiments, trial
from mjx_push.reproduce import units
from mjx_push.scenario import Physics, Scenario, Sheet
from mjx_push.scenes import catalog
from mjx_push.scenes import objects as scene_objects

#: The move-record fields a replay needs (``trial.MoveRecord``'s names).
REPLAY_FIELDS = (
    "active",
    "sensor_pos_w",
    "sensor_quat_w",
    "object_pos_w",
    "object_quat_w",
    "contact_true",
    "contact_perceived",
    "distance_mm",
    "y_targ_mm",
)
#: Where videos go inside a run or reproduce folder (the HTML report links there).
VIDEO_DIR = "videos"


class RecordError(ValueError):
    """A folder or trial cannot be replayed; the one-line message names the cause and the fix."""


# --- what a run records about its scene -----------------------------------------------------------------------


def object_to_dict(spec: scene_objects.ObjectSpec) -> dict:
    """A JSON-ready description of ``spec`` that :func:`object_from_dict` turns back into an equal spec."""
    parts = []
    for p in spec.parts:
        if isinstance(p, scene_objects.Cylinder):
            parts.append(
                {
                    "cylinder": {
                        "centre_mm": list(p.centre_mm),
                        "radius_mm": p.radius_mm,
                        "z_min_mm": p.z_min_mm,
                        "z_max_mm": p.z_max_mm,
                    }
                }
            )
        else:
            parts.append(
                {
                    "prism": {
                        "vertices_mm": [list(v) for v in p.vertices_mm],
                        "z_min_mm": p.z_min_mm,
                        "z_max_mm": p.z_max_mm,
                    }
                }
            )
    return {
        "name": spec.name,
        "parts": parts,
        "mass_kg": spec.mass_kg,
        "friction": spec.friction,
        "tip_friction": spec.tip_friction,
        "rgba": list(spec.rgba),
        "source": spec.source,
    }


def object_from_dict(d: dict) -> scene_objects.ObjectSpec:
    parts = []
    for p in d["parts"]:
        if "cylinder" in p:
            c = p["cylinder"]
            parts.append(scene_objects.Cylinder(tuple(c["centre_mm"]), c["radius_mm"], c["z_min_mm"], c["z_max_mm"]))
        else:
            q = p["prism"]
            parts.append(scene_objects.Prism(tuple(map(tuple, q["vertices_mm"])), q["z_min_mm"], q["z_max_mm"]))
    return scene_objects.ObjectSpec(
        d["name"], tuple(parts), d["mass_kg"], d["friction"], d["tip_friction"], tuple(d["rgba"]), d.get("source", "")
    )


def scene_record(sc: Scenario) -> dict:
    """What a replay needs of a scenario besides the move records (results.json's ``replay`` entry)."""
    return {
        "object": object_to_dict(sc.object),
        "surface": sc.surface,
        "sheet": sc.sheet.model_dump(),
        "target_w": [float(v) for v in sc.target],
        "physics": sc.physics.to_dict(),
    }


# --- trials ---------------------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class RecordedTrial:
    """One trial to replay: its scene and its active moves (each ``(n_moves, ...)``, work frame, mm / deg)."""

    label: str
    stem: str  # the video's file name without suffix (:func:`video_stem`)
    object: scene_objects.ObjectSpec
    surface: object  # scenes.surfaces.SurfaceSpec
    physics: Physics
    target_w: np.ndarray  # (6,)
    status: str
    y_targ_mm: float | None  # final, reached trials only
    moves: dict

    @property
    def n_moves(self) -> int:
        return int(len(self.moves["active"]))


@dataclasses.dataclass(frozen=True)
class TrialSet:
    """Recorded trials sharing an object and physics: a run, or one reproduce unit (``prefix``: its key + ``_``)."""

    name: str
    prefix: str
    group: str  # what its median and worst trials are picked over: the run, or (perception, experiment)
    object: scene_objects.ObjectSpec
    physics: Physics
    surfaces: tuple  # per trial: scenes.surfaces.SurfaceSpec
    target_w: np.ndarray
    status: np.ndarray  # (n,) int, trial.STATUS_NAMES index
    y_targ_mm: np.ndarray  # (n,) final
    distance_end_mm: np.ndarray  # (n,)
    records: dict  # REPLAY_FIELDS -> (n, max_moves, ...)

    def __len__(self) -> int:
        return int(len(self.status))

    def outcome(self, i: int) -> str:
        """Trial ``i``'s status, with its ``y_targ`` if it reached the target."""
        status = trial.STATUS_NAMES[int(self.status[i])]
        return f"{status}, y_targ {self.y_targ_mm[i]:.2f} mm" if status == "reached" else status

    def trial(self, i: int) -> RecordedTrial:
        """Trial ``i``'s :class:`RecordedTrial`; :class:`RecordError` if ``i`` is out of range."""
        if isinstance(i, bool) or not isinstance(i, (int, np.integer)) or not 0 <= i < len(self):
            raise RecordError(f"--trial {i}: out of range; {self.name} has trials 0 to {len(self) - 1}")
        i = int(i)
        n = int(np.asarray(self.records["active"][i], bool).sum())
        if n == 0:
            raise RecordError(f"--trial {i}: {self.name} trial {i} made no move; pick another trial")
        moves = {k: np.asarray(self.records[k][i, :n]) for k in REPLAY_FIELDS}
        status = trial.STATUS_NAMES[int(self.status[i])]
        y = float(self.y_targ_mm[i]) if status == "reached" else None
        return RecordedTrial(
            f"{self.name} trial {i}",
            video_stem(self.prefix, i),
            self.object,
            self.surfaces[i],
            self.physics,
            self.target_w,
            status,
            y,
            moves,
        )


def video_stem(prefix: str, i: int) -> str:
    """The file name (no suffix) of trial ``i``'s video: ``trial0003`` in a run, ``KEY_trial0003`` in reproduce."""
    return f"{prefix}trial{int(i):04d}"


def _check_fields(records: dict, where: str) -> None:
    missing = [k for k in REPLAY_FIELDS if k not in records]
    if missing:
        raise RecordError(
            f"{where}: no move records {missing} (written before they were recorded); re-run the "
            "simulation to record them"
        )


def load_run(run_dir, scenario: Scenario | None = None) -> TrialSet:
    """The trials of an ``mjx-push run`` folder; ``scenario`` stands in for an older results.json's scene entry."""
    run_dir = Path(run_dir)
    traj, res_path = run_dir / "trajectories.npz", run_dir / "results.json"
    if not traj.is_file() or not res_path.is_file():
        raise RecordError(
            f"{run_dir}: no trajectories.npz and results.json here; run `mjx-push run SCENARIO --out {run_dir}` first"
        )
    doc = json.loads(res_path.read_text())
    scene = scene_record(scenario) if scenario is not None else doc.get("replay")
    if scene is None:
        raise RecordError(
            f"{res_path}: no 'replay' entry (an older run); pass --scenario FILE (the run's scenario) or re-run it"
        )
    with np.load(traj, allow_pickle=False) as z:
        records = {k[5:]: z[k] for k in z.files if k.startswith("move_")}
        res = {k[7:]: z[k] for k in z.files if k.startswith("result_")}
    _check_fields(records, str(traj))
    try:
        physics = Physics(**scene["physics"])
        sheet = Sheet(**scene["sheet"])
        obj = object_from_dict(scene["object"])
    except (TypeError, KeyError, ValueError) as e:
        raise RecordError(f"{res_path}: replay entry unreadable ({e}); pass --scenario FILE or re-run") from None
    surface = sheet.surfaces()[scene["surface"]]
    n = len(res["status"])
    name = str(doc.get("scenario", run_dir.name))
    return TrialSet(
        name,
        "",
        name,
        obj,
        physics,
        (surface,) * n,
        np.asarray(scene["target_w"], np.float64),
        np.asarray(res["status"]),
        np.asarray(res["y_targ_mm"], np.float64),
        np.asarray(res["distance_mm"], np.float64),
        records,
    )


def unit_set(unit: units.Unit) -> TrialSet:
    """One reproduce unit (``units.Unit`` with move records) as a :class:`TrialSet`."""
    _check_fields(unit.records, f"raw/{unit.key}.npz")
    m = unit.meta
    physics = Physics(**m["physics"]) if m.get("physics") else Physics()
    sheets = (Sheet(**m["sheet"]) if m.get("sheet") else Sheet()).surfaces()
    surfaces = tuple(sheets[str(s)] for s in unit.trials["surface"])
    return TrialSet(
        f"{m['perception']} {m['experiment']} {m['object']}",
        f"{unit.key}_",
        f"{m['perception']}_{m['experiment']}",
        catalog.get_object(m["object"]),
        physics,
        surfaces,
        np.asarray(experiments.TARGET_W, np.float64),
        np.asarray(unit.trials["status"]),
        np.asarray(unit.trials["y_targ_mm"], np.float64),
        np.asarray(unit.trials["distance_end_mm"], np.float64),
        unit.records,
    )


def load_reproduce(out_dir) -> list[TrialSet]:
    """Every unit with move records (not the robustness map) of an ``mjx-push reproduce`` folder."""
    raw = Path(out_dir) / "raw"
    if not list(raw.glob("*.npz")):
        raise RecordError(f"{out_dir}: no raw/*.npz here; run `mjx-push reproduce --out {out_dir}` first")
    return [unit_set(u) for u in units.load_units(raw) if u.records]


def load_folder(folder, scenario: Scenario | None = None) -> list[TrialSet]:
    """A run folder's one :class:`TrialSet`, or a reproduce folder's units."""
    folder = Path(folder)
    if not folder.is_dir():
        raise RecordError(f"{folder}: no such folder; give an `mjx-push run` or `mjx-push reproduce` output folder")
    if (folder / "raw").is_dir() and not (folder / "trajectories.npz").exists():
        return load_reproduce(folder)
    return [load_run(folder, scenario)]


# --- which trials to show -------------------------------------------------------------------------------------


def _score(status, y_targ_mm, distance_end_mm):
    reached = np.asarray(status) == trial.REACHED
    score = np.where(reached, np.asarray(y_targ_mm, np.float64), np.asarray(distance_end_mm, np.float64))
    return reached, np.where(np.isfinite(score), score, np.inf)


def worst_order(status, y_targ_mm, distance_end_mm) -> np.ndarray:
    """Trial indices from worst to best: trials that missed the target first (farthest from it first), then the
    reached ones by ``y_targ`` (largest first); ties by index."""
    reached, score = _score(status, y_targ_mm, distance_end_mm)
    return np.lexsort((np.arange(len(score)), -score, reached.astype(int)))


def median_index(status, y_targ_mm, distance_end_mm) -> int:
    """The median trial: by ``y_targ`` among the reached trials (the lower median), else by final distance."""
    reached, score = _score(status, y_targ_mm, distance_end_mm)
    pool = np.flatnonzero(reached) if reached.any() else np.arange(len(score))
    if not len(pool):
        raise RecordError("no trials to pick a median from")
    order = pool[np.lexsort((pool, score[pool]))]
    return int(order[(len(order) - 1) // 2])


def pick(sets: list[TrialSet], which: str, k: int = 1) -> list[tuple[TrialSet, int]]:
    """``(set, trial)`` pairs over ``sets`` taken as one pool: the ``k`` worst (``which="worst"``) or the median."""
    status = np.concatenate([s.status for s in sets])
    y = np.concatenate([s.y_targ_mm for s in sets])
    d = np.concatenate([s.distance_end_mm for s in sets])
    owner = [(s, i) for s in sets for i in range(len(s))]
    if which == "median":
        return [owner[median_index(status, y, d)]]
    if which == "worst":
        return [owner[j] for j in worst_order(status, y, d)[:k]]
    raise ValueError(f"which: must be 'worst' or 'median', got {which!r}")


def by_experiment(sets: list[TrialSet]) -> dict[str, list[TrialSet]]:
    """Reproduce units grouped by perception and experiment (a run folder: one group)."""
    groups: dict[str, list[TrialSet]] = {}
    for s in sets:
        groups.setdefault(s.group, []).append(s)
    return groups
