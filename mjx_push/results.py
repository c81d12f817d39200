"""Writing a run's outputs: ``results.json`` (per trial + summary), ``trajectories.npz`` and figures.

Every file is written to a temporary name and renamed, and a run's folder is written beside its destination
and swapped in whole once complete (:func:`staged_dir`), so an interrupted run never leaves a half-written
result, or a folder that looks complete, behind.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import shutil
from pathlib import Path

import jax.numpy as jnp
import numpy as np

from mjx_push import geometry, trial, validation


class OutputError(validation.InputError):
    """An output folder cannot be written; the message names it and why."""


def check_out_dir(path, what: str = "out") -> Path:
    """``path`` as an output folder that exists (made if need be) and is writable, else :class:`OutputError`."""
    path = Path(path)
    try:
        if path.exists() and not path.is_dir():
            raise OutputError(f"{what}: {path} exists and is not a folder")
        path.mkdir(parents=True, exist_ok=True)
    except OutputError:
        raise
    except PermissionError:
        raise OutputError(f"{what}: {path} cannot be created (permission denied)") from None
    except OSError as e:
        why = "name too long" if e.errno == errno.ENAMETOOLONG else (e.strerror or type(e).__name__)
        raise OutputError(f"{what}: {validation.show(str(path))} cannot be created ({why})") from None
    if not os.access(path, os.W_OK | os.X_OK):
        raise OutputError(f"{what}: {path} is not writable")
    return path


@contextlib.contextmanager
def staged_dir(out, files: tuple[str, ...], marker: str = "results.json"):
    """A fresh folder beside ``out`` to write a run's ``files`` into. Earlier copies of them in ``out`` are
    removed first; on success the new ones move in, ``marker`` last, so a folder with ``marker`` is complete; on
    failure the staging folder goes and ``out`` holds none of them. Other files in ``out`` are left alone."""
    out = check_out_dir(out)
    tmp = out.parent / f".{out.name}.partial-{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    try:
        for f in (marker, *files):
            (out / f).unlink(missing_ok=True)
        yield tmp
        for f in sorted({*files, marker} - {marker}) + [marker]:
            if (tmp / f).exists():
                os.replace(tmp / f, out / f)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _atomic_write_bytes(path: Path, data: bytes) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def write_json(path, obj) -> None:
    _atomic_write_bytes(Path(path), (json.dumps(obj, indent=2, allow_nan=False, default=_jsonable) + "\n").encode())


def _jsonable(x):
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(f"not JSON serialisable: {type(x)}")


def write_npz(path, **arrays) -> None:
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp.npz")
    np.savez_compressed(tmp, **arrays)
    os.replace(tmp, path)


def per_trial(results: dict, cells=None) -> list[dict]:
    """One JSON-ready record per trial."""
    out = []
    sensor = to_work_pose(results["T_sensor_w"])
    obj = to_work_pose(results["T_object_w"])
    for i, s in enumerate(np.asarray(results["status"])):
        reached = int(s) == trial.REACHED
        rec = {
            "trial": i,
            "status": trial.STATUS_NAMES[int(s)],
            "y_targ_mm": float(results["y_targ_mm"][i]) if reached else None,
            "distance_mm": float(results["distance_mm"][i]) if np.isfinite(results["distance_mm"][i]) else None,
            "moves": int(results["moves"][i]),
            "final_sensor_pose_w": [round(float(v), 4) for v in sensor[i]] if np.all(np.isfinite(sensor[i])) else None,
            "final_object_pose_w": [round(float(v), 4) for v in obj[i]] if np.all(np.isfinite(obj[i])) else None,
        }
        if cells is not None:
            rec["contact_offset_mm"], rec["contact_angle_deg"] = float(cells[i][0]), float(cells[i][1])
        out.append(rec)
    return out


def summarize(results: dict) -> dict:
    """Mean and sd of y_targ over reached trials, success rate and counts by status."""
    status = np.asarray(results["status"])
    y = np.asarray(results["y_targ_mm"])
    reached = status == trial.REACHED
    counts = {name: int(np.sum(status == i)) for i, name in enumerate(trial.STATUS_NAMES)}
    yr = y[reached]
    return {
        "trials": int(len(status)),
        "reached": int(reached.sum()),
        "success_rate": float(reached.mean()) if len(status) else float("nan"),
        "y_targ_mean_mm": float(yr.mean()) if len(yr) else None,
        "y_targ_sd_mm": float(yr.std(ddof=1)) if len(yr) > 1 else (0.0 if len(yr) == 1 else None),
        "moves_mean": float(np.asarray(results["moves"])[reached].mean()) if len(yr) else None,
        "status_counts": counts,
    }


def to_work_pose(T_w) -> np.ndarray:
    """Work-frame transforms (..., 4, 4) to poses (mm, deg), for reports."""
    return np.asarray(geometry.matrix_to_pose(jnp.asarray(T_w, jnp.float32)), np.float64)
