"""A tuning job's files: JSON written atomically, the log, the history and the tuned gains files."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import jax
import numpy as np

from mjx_push import schedule as schedule_mod
from mjx_push import trial


def write_json(path, obj) -> None:
    """``obj`` as JSON at ``path``, written to a temporary name and renamed."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(obj, indent=2, allow_nan=True, default=_jsonable) + "\n")
    os.replace(tmp, path)


def _jsonable(x):
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, (np.ndarray, jax.Array)):
        return np.asarray(x).tolist()
    raise TypeError(f"not JSON serialisable: {type(x)}")


class Log:
    """Timestamped lines to ``log.txt`` and, with ``echo``, to stdout."""

    def __init__(self, path, echo=True):
        self.path, self.echo = Path(path), echo

    def __call__(self, msg: str) -> None:
        line = f"[{time.strftime('%H:%M:%S')}] {msg}"
        if self.echo:
            print(line, flush=True)
        with open(self.path, "a") as f:
            f.write(line + "\n")


def eval_json(ev) -> dict:
    return {
        "loss": ev.loss.tolist(),
        "status": [trial.STATUS_NAMES[int(s)] for s in ev.metrics["status"]],
        "y_targ_mm": ev.metrics["y_targ_mm"].tolist(),
        "moves": ev.metrics["moves"].tolist(),
    }


def history_json(hist: dict, n_done: int, coordinates: list) -> dict:
    """The history's first ``n_done`` steps (and the value after the last, for per-theta entries)."""
    n_steps = len(hist["grad_norm"])
    return {
        "steps_done": n_done,
        "coordinates": coordinates,
        **{k: np.asarray(v)[: n_done + (1 if v.shape[0] > n_steps else 0)].tolist() for k, v in hist.items()},
    }


def write_gains_files(param, theta, out, spec, steps_done) -> list[str]:
    """The tuned gains: one file per gain set, loadable by ``control.load_gains`` (or the schedule loader)."""
    files = []
    for s, set_name in enumerate(param.sets):
        g = param.gains_for_set(np.asarray(theta, np.float32), s)
        meta = {
            "spec": spec.name,
            "source": spec.source,
            "steps": steps_done,
            "gain_set": set_name,
            "surface": None if set_name == "all" else set_name,
            "physics": spec.physics.to_dict(),
        }
        suffix = "" if set_name == "all" else f"_{set_name}"
        if param.scheduled:
            fname = f"tuned_schedule{suffix}.json"
            schedule_mod.save_scheduled_gains(g, Path(out) / fname, meta)
        else:
            fname = f"tuned_gains{suffix}.json"
            write_json(Path(out) / fname, {"gains": g.to_dict(), "tuning": meta})
        files.append(fname)
    return files
