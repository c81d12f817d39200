"""The finished trials of one (perception, experiment, object), saved under ``DIR/raw/`` and read back."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from mjx_push import experiments, results
from mjx_push.reproduce.stats import trial_diagnostics
from mjx_push.scenes import catalog


@dataclasses.dataclass
class Unit:
    """The finished trials of one (perception, experiment, object): metadata, per-trial columns, move records."""

    meta: dict
    trials: dict  # column name -> (n,) array
    records: dict  # RECORD_FIELDS -> (n, max_moves, ...) arrays; empty for the robustness map

    @property
    def key(self) -> str:
        return unit_key(self.meta["perception"], self.meta["experiment"], self.meta["object"])

    def __len__(self) -> int:
        return len(self.trials["status"])


def unit_key(perception: str, experiment: str, obj: str) -> str:
    return f"{perception}_{experiment}_{obj}"


def save_unit(path, unit: Unit) -> None:
    arrays = {f"t_{k}": np.asarray(v) for k, v in unit.trials.items()}
    arrays.update({f"m_{k}": np.asarray(v) for k, v in unit.records.items()})
    results.write_npz(path, meta_json=np.array(json.dumps(unit.meta, default=results._jsonable)), **arrays)


def load_unit(path) -> Unit:
    """A saved unit; its diagnostics are recomputed from the move records where it has them (so a newer report
    explains older raw files too)."""
    with np.load(path, allow_pickle=False) as z:
        meta = json.loads(str(z["meta_json"]))
        trials = {k[2:]: z[k] for k in z.files if k.startswith("t_")}
        records = {k[2:]: z[k] for k in z.files if k.startswith("m_")}
    if records and "T_object_w" in trials:
        res = {
            "status": trials["status"],
            "T_object_w": trials["T_object_w"],
            "y_targ_mm": trials["y_targ_mm"],
            "distance_mm": trials["distance_end_mm"],
        }
        trials.update(trial_diagnostics(res, records))
    return Unit(meta, trials, records)


def load_units(raw_dir) -> list[Unit]:
    """Every saved unit under ``raw_dir``, in experiment, perception, object order."""
    units = [load_unit(p) for p in sorted(Path(raw_dir).glob("*.npz"))]
    order = {e: i for i, e in enumerate(experiments.EXPERIMENTS)}
    perc = {"oracle": 0, "cnn": 1}
    objs = {o: i for i, o in enumerate(catalog.BUILTIN_OBJECTS)}
    return sorted(
        units,
        key=lambda u: (
            perc.get(u.meta["perception"], 9),
            order.get(u.meta["experiment"], 9),
            objs.get(u.meta["object"], 99),
            u.meta["object"],
        ),
    )


#: Record fields kept in the raw files (enough for the figures and the diagnostics).
RECORD_FIELDS = (
    "active",
    "sensor_pos_w",
    "object_pos_w",
    "object_heading_deg",
    "contact_true",
    "contact_perceived",
    "distance_mm",
    "y_targ_mm",
    "sensor_quat_w",
    "object_quat_w",
)
