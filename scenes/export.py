"""Write every built-in object x surface scene as a self-contained MJCF file.

``python -m mjx_push.scenes.export [--out scenes/mjcf]`` writes
``<object>_<surface>.xml`` (inline meshes and hfield elevation), viewable with
``python -m mujoco.viewer --mjcf=scenes/mjcf/blue_square_planar.xml``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from mjx_push.physics import Physics
from mjx_push.scenes import builder
from mjx_push.scenes.catalog import BUILTIN_OBJECTS
from mjx_push.scenes.surfaces import SURFACE_KINDS

DEFAULT_OUT = Path(__file__).resolve().parent / "mjcf"


def export_builtin_scenes(out_dir=DEFAULT_OUT, physics: Physics = Physics()) -> list[Path]:
    """Write one XML per built-in object and surface into ``out_dir`` with ``physics`` (default: what the
    simulator runs by default); return the paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, obj in BUILTIN_OBJECTS.items():
        for kind in SURFACE_KINDS:
            p = out / f"{name}_{kind}.xml"
            p.write_text(builder.build_mjcf(obj, kind, physics))
            paths.append(p)
    return paths


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(DEFAULT_OUT), help="output folder (default: scenes/mjcf)")
    args = ap.parse_args(argv)
    paths = export_builtin_scenes(args.out)
    print(f"wrote {len(paths)} scenes to {args.out}")


if __name__ == "__main__":
    main()
