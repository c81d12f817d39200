"""The example mesh files, generated here (``python -m mjx_push.scenes.example_meshes``).

``examples/objects/l_bracket.stl``: an angle bracket standing on one flange, the side-view L profile
``L_BRACKET_PROFILE_MM`` (x along the foam, z up) extruded ``L_BRACKET_LENGTH_MM`` along y: a 60 x 80 x 15 mm
flange on the foam and a 12 mm thick upright to 75 mm. Its 2.5D decomposition (:mod:`meshes`) is exact: two
height bands, one box each.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import trimesh

from mjx_push.scenes import polygons

L_BRACKET_PROFILE_MM = ((0.0, 0.0), (60.0, 0.0), (60.0, 15.0), (12.0, 15.0), (12.0, 75.0), (0.0, 75.0))
L_BRACKET_LENGTH_MM = 80.0
EXAMPLES_DIR = Path(__file__).resolve().parent / "examples" / "objects"


def extrude_profile(profile_xz, length_y: float) -> trimesh.Trimesh:
    """A watertight mesh of the simple polygon ``profile_xz`` (x, z) swept over ``y`` in ``[-length/2, length/2]``,
    outward normals (caps: the profile's constrained Delaunay triangles)."""
    v = polygons.validate_polygon(profile_xz, "profile_xz", min_area_mm2=0.0)  # counter-clockwise in (x, z)
    n = len(v)
    front = np.column_stack([v[:, 0], np.full(n, -length_y / 2), v[:, 1]])
    back = front + np.array([0.0, length_y, 0.0])
    faces = []
    for i, j, k in polygons.triangles(v):  # CCW in (x, z) faces -y: the front cap as is, the back cap reversed
        faces += [(i, j, k), (n + i, n + k, n + j)]
    for a in range(n):
        b = (a + 1) % n
        faces += [(a, n + a, n + b), (a, n + b, b)]
    return trimesh.Trimesh(np.concatenate([front, back]), np.asarray(faces), process=True)


def l_bracket_mesh() -> trimesh.Trimesh:
    return extrude_profile(L_BRACKET_PROFILE_MM, L_BRACKET_LENGTH_MM)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description="Write the example mesh files.")
    ap.add_argument("--out", type=Path, default=EXAMPLES_DIR)
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "l_bracket.stl"
    l_bracket_mesh().export(path)
    print(path)


if __name__ == "__main__":
    main()
