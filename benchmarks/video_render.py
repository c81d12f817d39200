"""Time `mjx-push video` end to end on this machine's headless GL (EGL on a GPU machine, OSMesa on a CPU one).

Runs the README's quick push (one trial per cell), then renders its median trial's MP4 and GIF and prints JSON:
the GL back end and renderer, frames, seconds and frames/s of the rendering and encoding, and the file sizes::

    python benchmarks/video_render.py --out /tmp/video_bench          # MUJOCO_GL from mjx_push.viz.gl unless set
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.metadata
import json
import sys
import time
from pathlib import Path

import jax

from mjx_push import run_job
from mjx_push.scenario import load_scenario
from mjx_push.viz import record as trial_record
from mjx_push.viz import render_process, video

ROOT = Path(__file__).resolve().parents[1]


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
    rep = render_process.run([video.job(rt, out)], options)  # the rendering child, as `mjx-push video` runs it
    t_video = time.perf_counter() - t1
    n, paths = rep["frames"], rep["paths"]
    print(
        json.dumps(
            {
                "command": " ".join([sys.executable, *sys.argv]),
                "jax_device": str(jax.devices()[0].device_kind),
                "mujoco_gl": rep["mujoco_gl"],
                "gl_renderer": rep["gl_renderer"],
                "mujoco": importlib.metadata.version("mujoco"),
                "trial_moves": rt.n_moves,
                "frames": n,
                "frame_width": 2 * options.width,
                "run_s": round(t_run, 1),
                "video_s": round(t_video, 1),  # the child's start, its rendering and encoding, the TacTip images
                "render_s": rep["render_s"],
                "frames_per_s": round(n / rep["render_s"], 2),
                "bytes": {p.name: p.stat().st_size for p in paths},
            },
            indent=2,
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
