"""Time `mjx-push video` end to end on this machine's headless GL (EGL on a GPU machine, OSMesa on a CPU one).

Runs the README's quick push (one trial per cell), then renders its median trial's MP4 and GIF and prints JSON:
the GL back end and renderer, frames, seconds and frames/s of the rendering and encoding, and the file sizes::

    python benchmarks/video_render.py --out /tmp/video_bench          # MUJOCO_GL from mjx_push.viz.gl unless set
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

from mjx_push.viz import gl

gl.select_backend()  # before mujoco is imported (below, through mjx_push)

import jax  # noqa: E402
import mujoco  # noqa: E402
from OpenGL import GL  # noqa: E402

from mjx_push import run_job  # noqa: E402
from mjx_push.scenario import load_scenario  # noqa: E402
from mjx_push.viz import record as trial_record  # noqa: E402
from mjx_push.viz import video  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def gl_renderer_name(model) -> str:
    """The OpenGL renderer string of the context MuJoCo renders in (e.g. the GPU's name, or llvmpipe)."""
    r = gl.make_renderer(model, 16, 16)
    try:
        return GL.glGetString(GL.GL_RENDERER).decode()
    finally:
        r.close()


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", required=True, help="scratch folder for the run and its video")
    p.add_argument("--width", type=int, default=480)
    p.add_argument("--frames-per-move", type=int, default=2)
    args = p.parse_args(argv)
    out = Path(args.out)
    sc = load_scenario(ROOT / "scenes/examples/quick_push.yaml")
    t0 = time.perf_counter()
    run_job.run_scenario(dataclasses.replace(sc, trials=1), out / "run", progress=False)
    t_run = time.perf_counter() - t0
    ts = trial_record.load_run(out / "run")
    ((s, i),) = trial_record.pick([ts], "median")
    rt = s.trial(i)
    options = video.VideoOptions(width=args.width, frames_per_move=args.frames_per_move, gif=True)
    t1 = time.perf_counter()
    n = 0

    def counted():
        nonlocal n
        for f in video.frames(rt, options):
            n += 1
            yield f

    paths = video.write_video(counted(), out / "bench.mp4", options.fps, out / "bench.gif", options.gif_width)
    t_video = time.perf_counter() - t1
    renderer = gl_renderer_name(mujoco.MjModel.from_xml_string("<mujoco/>"))
    print(
        json.dumps(
            {
                "command": " ".join([sys.executable, *sys.argv]),
                "jax_device": str(jax.devices()[0].device_kind),
                "mujoco_gl": gl.select_backend(),
                "gl_renderer": renderer,
                "mujoco": mujoco.__version__,
                "trial_moves": rt.n_moves,
                "frames": n,
                "frame_width": 2 * options.width,
                "run_s": round(t_run, 1),
                "video_s": round(t_video, 1),
                "frames_per_s": round(n / t_video, 2),
                "bytes": {p.name: p.stat().st_size for p in paths},
            },
            indent=2,
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
