"""Held-out trials that training never saw: the spec's disjointness rules, checked on the drawn trials.

* Every held-out (and report) cell differs from every training cell (object, surface, start, target,
  placement, offset and angle: :attr:`~mjx_push.tuning.groups.Cell.key`).
* A **sampled** held-out group, and every ``report_heldout`` group, is new in start, target and object (the
  spec's ``heldout_new_in``, default all three): none of its starts or targets lies within ``separation_mm``
  (work (y, z)) of a training start or target, and none of its objects (by name or by geometry,
  :func:`~mjx_push.tuning.generated.fingerprint`) is a training object. ``report_heldout`` is new against the
  held-out trials as well, since the tuned gains may be selected on those.
"""

from __future__ import annotations

import numpy as np

from . import generated as generated_mod
from .groups import Cell, pose_label

#: What a new set of trials differs from training in, by default.
NEW_IN = ("start", "target", "object")


def check_cells(train: list[Cell], heldout: list[Cell], where: str = "heldout") -> None:
    """Fail unless no held-out cell is a training cell."""
    tk = {c.key for c in train}
    both = []
    for c in heldout:
        if c.key in tk and c.label() not in both:
            both.append(c.label())
    if both:
        shown = "; ".join(both[:5]) + (f"; ... ({len(both)} in all)" if len(both) > 5 else "")
        raise ValueError(f"{where}: must be disjoint from train, but these cells are in both: {shown}")


def _nearest(points: np.ndarray, y: float, z: float) -> float:
    return float(np.min(np.hypot(points[:, 0] - y, points[:, 1] - z))) if len(points) else float("inf")


def check_unseen(
    cells: list[Cell], earlier: list[Cell], separation_mm: float, where: str, against: str, new_in=NEW_IN
) -> None:
    """Fail unless ``cells`` are new against ``earlier`` (named ``against``) in each of ``new_in``."""
    seen_names = {c.object.name for c in earlier}
    seen_shapes = {generated_mod.fingerprint(c.object) for c in earlier}
    for c in cells if "object" in new_in else ():
        o = c.object
        if o.name in seen_names or generated_mod.fingerprint(o) in seen_shapes:
            raise ValueError(
                f"{where}.objects: {o.name!r} is also a {against} object; a set of new trials holds "
                "only objects it never saw (generated objects of its own are new)"
            )
    starts = np.array([(c.start[1], c.start[2]) for c in earlier]).reshape(-1, 2)
    targets = np.array([(c.target[1], c.target[2]) for c in earlier]).reshape(-1, 2)
    checks = [(c, "start", starts) for c in cells if "start" in new_in] + [
        (c, "target", targets) for c in cells if "target" in new_in
    ]
    for c, what, pts in checks:
        pose = c.start if what == "start" else c.target
        d = _nearest(pts, pose[1], pose[2])
        if d < separation_mm:
            raise ValueError(
                f"{where}.{what}: {pose_label(pose)} is {d:.1f} mm from a {against} {what}; a set of "
                f"new trials keeps heldout_separation_mm ({separation_mm:g} mm) from every one"
            )


def check_parts(parts: dict, groups: dict, separation_mm: float, new_in=NEW_IN) -> None:
    """The rules above on ``parts`` (:func:`mjx_push.tuning.sampling.draw_parts`) of ``groups``."""
    train = [c for cells in parts["train"] for c in cells]
    heldout = [c for cells in parts["heldout"] for c in cells]
    report = [c for cells in parts.get("report_heldout", []) for c in cells]
    check_cells(train, heldout, "heldout")
    check_cells(train, report, "report_heldout")
    multi = len(groups["heldout"]) > 1
    for i, (g, cells) in enumerate(zip(groups["heldout"], parts["heldout"], strict=True)):
        if g.sampled:
            check_unseen(cells, train, separation_mm, f"heldout[{i}]" if multi else "heldout", "training", new_in)
    multi = len(groups.get("report_heldout", ())) > 1
    for i, cells in enumerate(parts.get("report_heldout", [])):
        where = f"report_heldout[{i}]" if multi else "report_heldout"
        check_unseen(cells, train, separation_mm, where, "training", new_in)
        check_unseen(cells, heldout, separation_mm, where, "held-out", new_in)
