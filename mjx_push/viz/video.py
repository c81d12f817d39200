"""Videos of recorded trials: MuJoCo's views of the push, what the TacTip saw, and the numbers behind each move.

Each frame holds, on top, the scene from an oblique camera and from above (:mod:`mjx_push.viz.render`: the
object's outline, the sensor's path so far, the target circle), and below, the rendered TacTip frame and the CNN's
input (preprocessed) at that move, rendered from the recorded *true* contact pose on a flat face as the CNN's
training images were, and a caption: move, distance and bearing of the target, contact pose true against
predicted. Between two recorded moves the poses are interpolated (``frames_per_move``).

The MP4 is H.264 through imageio's ffmpeg plugin (imageio-ffmpeg ships the ffmpeg binary in its wheel), the
GIF through imageio's Pillow plugin; each is written to a hidden temporary name and renamed when complete.
MuJoCo's views render in a child process (:mod:`mjx_push.viz.render_process`): GL never loads where JAX runs.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import os
import time
import warnings
from pathlib import Path

import cv2
import imageio.v2 as imageio
import imageio.v3 as iio
import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from mjx_push.tactile import dataset, pipeline
from mjx_push.tactile import preprocess as pre
from mjx_push.tactile import render as tactile_render
from mjx_push.viz import gl, render_process
from mjx_push.viz import record as trial_record
from mjx_push.viz import render as scene_render
from mjx_push.viz.record import RecordedTrial

#: Tactile frames rendered per jitted call (one compile for any trial length).
TACTILE_CHUNK = 16
FONT = cv2.FONT_HERSHEY_SIMPLEX
TRUE_RGB, PREDICTED_RGB, TEXT_RGB, PANEL_RGB = (90, 200, 90), (255, 160, 60), (235, 235, 235), (28, 28, 32)


@dataclasses.dataclass(frozen=True)
class VideoOptions:
    """``width``: each scene view's width in pixels (a multiple of 16; its height is about 3/4 of it);
    ``frames_per_move``: frames from one recorded move to the next (1: the recorded poses only); ``fps``;
    ``hold_s``: how long the last frame stays; ``gif``: also write a GIF, ``gif_width`` wide, of every
    ``gif_every``-th frame; ``outline_every``: the object's outline is drawn every this many moves."""

    width: int = 480
    frames_per_move: int = 2
    fps: int = 12
    hold_s: float = 1.0
    gif: bool = False
    gif_width: int = 480
    gif_every: int = 2
    outline_every: int = 10

    def __post_init__(self):
        if not (isinstance(self.width, int) and self.width >= 160 and self.width % 16 == 0):
            raise ValueError(f"width: must be a multiple of 16 and >= 160 pixels, got {self.width!r}")
        for f, lo in (("frames_per_move", 1), ("fps", 1), ("gif_width", 64), ("gif_every", 1), ("outline_every", 1)):
            v = getattr(self, f)
            if isinstance(v, bool) or not isinstance(v, int) or v < lo:
                raise ValueError(f"{f}: must be an integer >= {lo}, got {v!r}")
        if not self.hold_s >= 0:
            raise ValueError(f"hold_s: must be >= 0 seconds, got {self.hold_s!r}")


@dataclasses.dataclass(frozen=True)
class Layout:
    """Pixel sizes of a frame: two scene views ``view_w x view_h`` above, a strip ``strip_h`` high below."""

    view_w: int
    view_h: int
    strip_h: int

    @classmethod
    def for_width(cls, width: int) -> Layout:
        h = 16 * max(1, round(0.75 * width / 16))
        return cls(width, h, 16 * max(1, round(h / 32)))

    @property
    def tactile_w(self) -> int:
        return 4 * self.strip_h // 3


# --- per-move numbers and images ------------------------------------------------------------------------------


def bearing_deg(moves: dict, target_w) -> np.ndarray:
    """The target's signed bearing (deg) off the sensor's central axis in its pushing (y, z) plane, each move."""
    R = np.zeros((len(moves["sensor_quat_w"]), 9))
    for k, q in enumerate(np.asarray(moves["sensor_quat_w"], np.float64)):
        mujoco.mju_quat2Mat(R[k], q)
    d = np.asarray(target_w[:3], np.float64) - np.asarray(moves["sensor_pos_w"], np.float64)
    local = np.einsum("kji,kj->ki", R.reshape(-1, 3, 3), d)  # R^T d: the target in the sensor frame
    return np.rad2deg(np.arctan2(local[:, 1], local[:, 2]))


def _checkpoint_configs():
    with open(os.path.join(pipeline.DEFAULT_CHECKPOINT, "config.json")) as fh:
        return pipeline.configs_from_meta(json.load(fh))


@functools.lru_cache(maxsize=4)
def _tactile_fn(render_cfg, pre_params):
    """The jitted, vmapped frame and CNN input of contact poses on a flat face (one per config: compiled once)."""
    flat = dataset.flat_surface()

    def one(label, key):
        frame = tactile_render.render(render_cfg, dataset.flat_contact_transform(label), flat, jnp.zeros(2), key)
        return frame, pre.preprocess_jax(frame, pre_params)

    return jax.jit(jax.vmap(one))


def tactile_images(contact_true, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """TacTip frames ``(n, 480, 640)`` uint8 and CNN inputs ``(n, size, size)`` in [0, 1] for contact poses
    ``(n, 3)`` (depth mm, alpha, beta deg) on a flat face, with the shipped checkpoint's renderer and
    preprocessing; move ``k``'s nuisance comes from ``fold_in(PRNGKey(seed), k)``."""
    fn = _tactile_fn(*_checkpoint_configs())
    labels = np.asarray(contact_true, np.float32)
    n = len(labels)
    keys = jax.vmap(lambda k: jax.random.fold_in(jax.random.PRNGKey(seed), k))(jnp.arange(n))
    frames, inputs = [], []
    for i in range(0, n, TACTILE_CHUNK):
        idx = np.minimum(np.arange(i, i + TACTILE_CHUNK), n - 1)  # pad the last chunk: one shape, one compile
        f, c = fn(jnp.asarray(labels[idx]), keys[idx])
        keep = min(TACTILE_CHUNK, n - i)
        frames.append(np.asarray(f)[:keep])
        inputs.append(np.asarray(c)[:keep])
    return np.concatenate(frames), np.concatenate(inputs)


def caption(rt: RecordedTrial, k: int, bearing: float) -> list[tuple[str, tuple]]:
    """The caption of move ``k``: ``(text, rgb)`` lines."""
    mv = rt.moves
    t, p = mv["contact_true"][k], mv["contact_perceived"][k]
    row = lambda name, c: f"{name:<9} {c[0]:6.2f} mm {c[1]:+6.1f} {c[2]:+6.1f} deg"  # noqa: E731
    end = ""
    if k == rt.n_moves - 1:
        end = f"end: {rt.status}" + (f", y_targ {rt.y_targ_mm:.2f} mm" if rt.y_targ_mm is not None else "")
    return [
        (rt.label, TEXT_RGB),
        (f"move {k + 1}/{rt.n_moves}  distance {float(mv['distance_mm'][k]):.1f} mm", TEXT_RGB),
        (f"bearing {bearing:+.1f} deg  y_targ {float(mv['y_targ_mm'][k]):.1f} mm", TEXT_RGB),
        ("contact    depth       alpha   beta", TEXT_RGB),
        (row("true", t), TRUE_RGB),
        (row("predicted", p), PREDICTED_RGB),
        (end, TEXT_RGB),
    ]


# --- frames ---------------------------------------------------------------------------------------------------


def _label(img: np.ndarray, text: str, scale: float) -> None:
    cv2.putText(img, text, (4, int(14 * scale / 0.45)), FONT, scale, (20, 20, 20), 3, cv2.LINE_AA)
    cv2.putText(img, text, (4, int(14 * scale / 0.45)), FONT, scale, TEXT_RGB, 1, cv2.LINE_AA)


def compose(lay: Layout, oblique, top, tactile_frame, cnn_input, lines) -> np.ndarray:
    """One video frame ``(view_h + strip_h, 2 view_w, 3)`` uint8 from its parts."""
    s = lay.strip_h
    scale = max(0.25, s / 400)
    views = np.concatenate([oblique, top], 1)
    _label(views, "oblique", scale)
    cv2.putText(views, "from above", (lay.view_w + 4, int(14 * scale / 0.45)), FONT, scale, TEXT_RGB, 1, cv2.LINE_AA)
    tact = cv2.resize(tactile_frame, (lay.tactile_w, s), interpolation=cv2.INTER_AREA)
    cnn = cv2.resize((np.asarray(cnn_input) * 255).astype(np.uint8), (s, s), interpolation=cv2.INTER_NEAREST)
    tact, cnn = np.repeat(tact[..., None], 3, -1), np.repeat(cnn[..., None], 3, -1)
    _label(tact, "TacTip (true contact)", scale)
    _label(cnn, "CNN input", scale)
    text = np.empty((s, 2 * lay.view_w - lay.tactile_w - s, 3), np.uint8)
    text[:] = PANEL_RGB
    step = s / (len(lines) + 0.5)
    for i, (line, rgb) in enumerate(lines):
        cv2.putText(text, line, (6, int(step * (i + 0.9))), FONT, 1.5 * scale, rgb, 1, cv2.LINE_AA)
    return np.concatenate([views, np.concatenate([tact, cnn, text], 1)], 0)


def frames(rt: RecordedTrial, options: VideoOptions, tactile):
    """The video's frames, one at a time (a long trial never sits in memory as a whole); ``tactile``: the
    trial's :func:`tactile_images`, made by the parent (the rendering child runs no JAX)."""
    lay = Layout.for_width(options.width)
    tact, cnn = tactile
    bearing = bearing_deg(rt.moves, rt.target_w)
    views = scene_render.SceneViews(rt, lay.view_w, lay.view_h, options.outline_every)
    try:
        frame = None
        for k in range(rt.n_moves):
            lines = caption(rt, k, float(bearing[k]))
            for j in range(1 if k == 0 else options.frames_per_move):
                views.set_state(k, (j + 1) / options.frames_per_move if k else 1.0)
                frame = compose(lay, *views.render(), tact[k], cnn[k], lines)
                yield frame
        for _ in range(int(round(options.hold_s * options.fps))):
            yield frame
    finally:
        views.close()


# --- files ----------------------------------------------------------------------------------------------------


def _partial(path: Path) -> Path:
    return path.with_name(f".{path.stem}.partial{path.suffix}")


def write_video(frame_iter, mp4_path, fps: int, gif_path=None, gif_width: int = 480, gif_every: int = 2) -> list[Path]:
    """Encode ``frame_iter`` into ``mp4_path`` (and a GIF at ``gif_path``); nothing partial is left behind."""
    mp4_path = Path(mp4_path)
    mp4_path.parent.mkdir(parents=True, exist_ok=True)
    tmp, gif_frames = _partial(mp4_path), []
    out = [mp4_path]
    try:
        with warnings.catch_warnings():
            # imageio starts ffmpeg as a child process at the first frame: subprocess forks and at once execs it,
            # which is safe where JAX has started threads (JAX warns of forks that go on running Python)
            warnings.filterwarnings("ignore", message="os.fork", category=RuntimeWarning)
            w = imageio.get_writer(
                tmp,
                format="FFMPEG",
                mode="I",
                fps=fps,
                codec="libx264",
                pixelformat="yuv420p",
                macro_block_size=16,
                quality=7,
                ffmpeg_log_level="error",
                output_params=["-movflags", "+faststart"],
            )
            try:
                for i, f in enumerate(frame_iter):
                    w.append_data(f)
                    if gif_path is not None and i % gif_every == 0:
                        gw = min(gif_width, f.shape[1])  # never larger than the video
                        size = (gw, int(round(f.shape[0] * gw / f.shape[1])))
                        gif_frames.append(cv2.resize(f, size, interpolation=cv2.INTER_AREA))
            finally:  # closed here on a failure too (the writer's own __exit__ leaves that to the garbage collector,
                w.close()  # and ffmpeg would write the file after it has been removed)
        if gif_path is not None:
            gif_path = Path(gif_path)
            gtmp = _partial(gif_path)
            try:
                iio.imwrite(gtmp, np.stack(gif_frames), extension=".gif", duration=1000 * gif_every / fps, loop=0)
                os.replace(gtmp, gif_path)
            finally:
                gtmp.unlink(missing_ok=True)
            out.append(gif_path)
        os.replace(tmp, mp4_path)
    finally:
        tmp.unlink(missing_ok=True)
    return out


def job(rt: RecordedTrial, out_dir) -> render_process.Job:
    """The rendering child's job for one trial's video: its TacTip images are made here, with JAX."""
    return render_process.Job(rt, Path(out_dir), tactile_images(rt.moves["contact_true"]))


def trial_video(rt: RecordedTrial, out_dir, options: VideoOptions = VideoOptions()) -> list[Path]:
    """``out_dir/<stem>.mp4`` (and ``.gif``) of one recorded trial; returns the paths written."""
    return render_process.run([job(rt, out_dir)], options)["paths"]


def reproduce_videos(out_dir, options: VideoOptions = VideoOptions()) -> list[Path]:
    """Videos of the median and the worst trial of each experiment (per perception) of a reproduce folder, in
    ``out_dir/videos/`` (named by :func:`trial_record.video_stem`, where the HTML report looks for them)."""
    sets = trial_record.load_reproduce(out_dir)
    jobs = []
    for group in trial_record.by_experiment(sets).values():
        chosen = trial_record.pick(group, "median") + trial_record.pick(group, "worst")
        jobs += [job(ts.trial(i), Path(out_dir) / trial_record.VIDEO_DIR) for ts, i in _unique(chosen)]
    return render_process.run(jobs, options)["paths"]


def render_jobs(jobs: list[render_process.Job], options: VideoOptions) -> dict:
    """In the rendering child: each job's MP4 (and GIF); the paths, frames, seconds and the GL renderer."""
    t0, n, paths = time.perf_counter(), 0, []

    def counted(it):
        nonlocal n
        for f in it:
            n += 1
            yield f

    for j in jobs:
        gif = j.out_dir / f"{j.trial.stem}.gif" if options.gif else None
        it = counted(frames(j.trial, options, j.tactile))
        paths += write_video(
            it, j.out_dir / f"{j.trial.stem}.mp4", options.fps, gif, options.gif_width, options.gif_every
        )
    renderer = gl.renderer_name(mujoco.MjModel.from_xml_string("<mujoco/>"))
    return {"paths": paths, "frames": n, "render_s": round(time.perf_counter() - t0, 2), "gl_renderer": renderer}


def _unique(pairs):
    """``(set, trial)`` pairs without repeats (the median trial can also be the worst)."""
    seen, out = set(), []
    for s, i in pairs:
        if (s.prefix, i) not in seen:
            seen.add((s.prefix, i))
            out.append((s, i))
    return out
