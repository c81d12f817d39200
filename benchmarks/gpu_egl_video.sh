#!/usr/bin/env bash
# The video path on a GPU machine: `mjx-push video` timed by benchmarks/video_render.py, on EGL.
# Needs the GL loaders unpacked (the device README's .gl/ debs) and, for the MP4, an ffmpeg on PATH or
# IMAGEIO_FFMPEG_EXE; without one it still renders a frame on EGL and says so.
#
#   OUT=$OUT bash benchmarks/gpu_egl_video.sh
set -u
: "${OUT:?set OUT to the folder for the logs}"
repo=$(pwd)
export MUJOCO_GL=egl PYOPENGL_PLATFORM=egl
echo "ffmpeg: $(command -v ffmpeg || echo none)" | tee "$OUT/egl_video.log"
if command -v ffmpeg >/dev/null; then
  export IMAGEIO_FFMPEG_EXE=$(command -v ffmpeg)
  timeout 150 python "$repo/benchmarks/video_render.py" --out "$OUT/video_bench" 2>&1 | tee -a "$OUT/egl_video.log"
fi
cd /tmp && timeout 60 python - "$OUT" <<'PY' 2>&1 | tee -a "$OUT/egl_video.log"
import mujoco
import numpy as np

from pathlib import Path

import mjx_push.scenes as scenes

model = mujoco.MjModel.from_xml_path(str(Path(scenes.__file__).parent / "mjcf" / "blue_square_planar.xml"))
data = mujoco.MjData(model)
mujoco.mj_forward(model, data)
with mujoco.Renderer(model, 240, 320) as r:
    r.update_scene(data)
    img = r.render()
print("EGL frame", img.shape, "mean", float(np.mean(img)), "nonblank", bool(np.std(img) > 1.0))
PY
