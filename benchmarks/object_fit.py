"""How closely own objects' parts match what they model, and what Push-T's coverage asks of a pose (JSON).

    python benchmarks/object_fit.py [--out FILE]

* ``mesh_fits``: the 2.5D decomposition (``scenes.meshes``) of the shipped L bracket and of a bottle of
  revolution made here, at a few tolerances: parts, bands, volume error, top-view and worst-cut Hausdorff
  distances, and the time it takes.
* ``push_t``: the T block's coverage of its own footprint turned by a yaw error about its origin (the footprint
  centroid) or moved along / across its stem, and the errors at which it falls to Diffusion Policy's 95 % and
  ManiSkill3's 90 % success thresholds.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import tempfile
import time
from pathlib import Path

import numpy as np
import trimesh

from mjx_push import pose_metrics
from mjx_push.scenes import meshes
from mjx_push.scenes.object_files import object_from_mapping

ROOT = Path(__file__).resolve().parents[1]
BOTTLE_PROFILE = [[0, 0], [35, 0], [35, 120], [25, 150], [12, 165], [12, 190], [0, 190]]


def mesh_fits(tmp: Path) -> list[dict]:
    bottle = tmp / "bottle.stl"
    trimesh.creation.revolve(np.asarray(BOTTLE_PROFILE, float), sections=48).export(bottle)
    rows = []
    for path, tol in [
        (ROOT / "scenes/examples/objects/l_bracket.stl", 1.0),
        (bottle, 1.0),
        (bottle, 2.0),
        (bottle, 4.0),
    ]:
        t0 = time.perf_counter()
        try:
            _, fit = meshes.mesh_object(path, "m", 0.5, tolerance_mm=tol)
            row = dataclasses.asdict(fit)
        except meshes.MeshError as e:
            row = {"error": str(e)}
        rows.append({"mesh": path.name, "tolerance_mm": tol, "seconds": round(time.perf_counter() - t0, 3), **row})
    return rows


def threshold(f, lo: float, hi: float, level: float, steps: int = 60) -> float:
    """The ``x`` in ``[lo, hi]`` where the decreasing ``f`` crosses ``level`` (bisection)."""
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if f(mid) > level else (lo, mid)
    return 0.5 * (lo + hi)


def push_t() -> dict:
    t = object_from_mapping("objects/t_block.yaml", ROOT / "scenes" / "examples")
    cov = {
        "yaw_deg": lambda a: pose_metrics.coverage(t, (0, 0, a), (0, 0, 0)),
        "along_stem_mm": lambda d: pose_metrics.coverage(t, (d, 0, 0), (0, 0, 0)),
        "across_stem_mm": lambda d: pose_metrics.coverage(t, (0, d, 0), (0, 0, 0)),
    }
    out = {}
    for name, f in cov.items():
        out[name] = {
            f"{level:.2f}": round(threshold(f, 0.0, 90.0, level), 3)
            for level in (pose_metrics.DIFFUSION_POLICY_COVERAGE, pose_metrics.MANISKILL_COVERAGE)
        }
        out[name]["coverage_at"] = {x: round(f(x), 4) for x in (2.0, 5.0, 10.0, 20.0)}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        result = {"benchmark": "object_fit", "mesh_fits": mesh_fits(Path(tmp)), "push_t": push_t()}
    text = json.dumps(result, indent=2)
    if args.out:
        args.out.write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
