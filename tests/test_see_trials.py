"""Seeing trials: records read back for replay, videos through MuJoCo's renderer, the HTML report in a real browser.

One tiny real run (4 trials of 10 moves) and one tiny reproduce run (2 trials, the same compiled batch) feed every
test here. The browser is headless Chromium from the system packages; the page's screenshot stays in the test's
tmp folder as an artifact.
"""

import html.parser
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path
from urllib.parse import urlparse

import imageio.v2 as imageio
import mujoco
import numpy as np
import pytest
import yaml
from PIL import Image, ImageSequence
from scipy.spatial.transform import Rotation, Slerp

from mjx_push import cli, frames, reproduce, run_job, trial
from mjx_push.engine.options import RunOptions
from mjx_push.scenario import load_scenario
from mjx_push.scenes import catalog
from mjx_push.scenes import objects as scene_objects
from mjx_push.tactile import preprocess as pre
from mjx_push.viz import gl, video
from mjx_push.viz import html as report_html
from mjx_push.viz import record as trial_record
from mjx_push.viz import render as scene_render

MOVES = 10
#: Poses are recorded in float32 mm: their conversions agree to this (m) and this (rotation matrix entries).
POS_ATOL_M, ROT_ATOL = 2e-6, 2e-5
SMALL = video.VideoOptions(width=160, frames_per_move=1, fps=10, hold_s=0.0)
#: The test's own subprocesses (ffmpeg, Chromium, the CLI) fork and at once exec; JAX's warning is for forks
#: that go on running Python.
pytestmark = pytest.mark.filterwarnings("ignore:os.fork")
CHROMIUM = next(
    (shutil.which(b) for b in ("chromium-headless-shell", "chromium", "chromium-browser") if shutil.which(b)), None
)


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    """A run folder and a reproduce folder, each of real 10-move trials (one compiled batch of 2 serves both)."""
    base = tmp_path_factory.mktemp("see")
    path = base / "tiny.yaml"
    path.write_text(
        yaml.safe_dump(
            {"name": "tiny", "object": "blue_square", "contact_offset_mm": [0, 10], "trials": 2, "max_moves": MOVES}
        )
    )
    run_job.run_scenario(load_scenario(path), base / "run", RunOptions(chunk=2, progress=False))
    rep = base / "rep"
    assert (
        reproduce.main(
            [
                "--out",
                str(rep),
                "--experiment",
                "1",
                "--offsets",
                "0",
                "--angles",
                "0",
                "--trials",
                "2",
                "--max-moves",
                str(MOVES),
                "--chunk",
                "2",
                "--compile-workers",
                "0",
                "--no-progress",
            ]
        )
        == 0
    )
    return base / "run", rep


# --- records --------------------------------------------------------------------------------------------------


def test_object_descriptions_round_trip():
    specs = list(catalog.BUILTIN_OBJECTS.values())
    specs.append(scene_objects.cylinder_object("can", 33.0, 120.0, 0.2, 0.4, rgba=(0.1, 0.2, 0.3, 1.0)))
    for spec in specs:
        back = trial_record.object_from_dict(json.loads(json.dumps(trial_record.object_to_dict(spec))))
        assert back == spec, spec.name


def test_recorded_poses_map_onto_the_simulators_final_poses(folders):
    """The last move's recorded work-frame pose, put into MuJoCo's world, is the simulator's own final pose."""
    ts = trial_record.load_folder(folders[0])[0]
    with np.load(folders[0] / "trajectories.npz") as z:
        final = {"sensor": z["result_T_sensor_w"], "object": z["result_T_object_w"]}
    for i in range(len(ts)):
        rt = ts.trial(i)
        for body in ("sensor", "object"):
            pos, quat = scene_render.work_to_mujoco(rt.moves[f"{body}_pos_w"][-1], rt.moves[f"{body}_quat_w"][-1])
            T = frames.work_frame_np() @ np.asarray(final[body][i], np.float64)
            R = np.zeros(9)
            mujoco.mju_quat2Mat(R, quat / np.linalg.norm(quat))
            np.testing.assert_allclose(pos, T[:3, 3] / 1000, atol=POS_ATOL_M, err_msg=body)
            np.testing.assert_allclose(R.reshape(3, 3), T[:3, :3], atol=ROT_ATOL, err_msg=body)


def test_bearing_agrees_with_the_controllers_offset(folders):
    """|sin(bearing)| x distance is the controller's y_targ, each move (both from the recorded sensor pose)."""
    rt = trial_record.load_folder(folders[0])[0].trial(1)
    b = video.bearing_deg(rt.moves, rt.target_w)
    np.testing.assert_allclose(
        np.abs(np.sin(np.deg2rad(b))) * rt.moves["distance_mm"], rt.moves["y_targ_mm"], rtol=1e-4, atol=1e-3
    )


def test_slerp_matches_scipy():
    q = Rotation.from_euler("xyz", [[10, -40, 70], [-150, 20, 5]], degrees=True)
    ref = Slerp([0, 1], q)
    for s in (0.0, 0.3, 0.5, 1.0):
        w = scene_render.slerp(q[0].as_quat(scalar_first=True), q[1].as_quat(scalar_first=True), s)
        np.testing.assert_allclose(Rotation.from_quat(w, scalar_first=True).as_matrix(), ref(s).as_matrix(), atol=1e-12)


def test_worst_and_median_against_a_sort():
    rng = np.random.default_rng(3)
    status = rng.choice([trial.REACHED, trial.MAX_MOVES, trial.LOST_CONTACT], 40, p=[0.7, 0.2, 0.1])
    y, d = rng.uniform(0, 5, 40), rng.uniform(5, 300, 40)
    ref = sorted(
        range(40), key=lambda i: (status[i] == trial.REACHED, -(y[i] if status[i] == trial.REACHED else d[i]), i)
    )
    assert trial_record.worst_order(status, y, d).tolist() == ref
    reached = sorted(np.flatnonzero(status == trial.REACHED), key=lambda i: (y[i], i))
    assert trial_record.median_index(status, y, d) == reached[(len(reached) - 1) // 2]
    none = np.full(5, trial.MAX_MOVES)
    assert trial_record.median_index(none, y[:5], d[:5]) == sorted(range(5), key=lambda i: d[i])[2]


def test_tactile_inset_is_the_cnn_input_of_the_true_contact():
    """The inset's CNN input is the OpenCV preprocessing of the rendered frame (JAX's agrees within its bound)."""
    contact = np.array([[2.5, 3.0, -2.0], [1.0, -10.0, 12.0], [-0.5, 0.0, 0.0]])
    raw, cnn = video.tactile_images(contact)
    assert raw.shape == (3, 480, 640) and raw.dtype == np.uint8
    for k in range(3):
        np.testing.assert_allclose(cnn[k], pre.preprocess_cv(raw[k]), atol=pre.CV_JAX_ATOL)
    assert not np.array_equal(cnn[0], cnn[2]), "a pressed and an untouched skin look different"


# --- videos ---------------------------------------------------------------------------------------------------


def _env(**extra):
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM", "DISPLAY")}
    return {**env, **extra}


def test_video_command_renders_a_10_move_trial(folders):
    """`mjx-push video` in a fresh process, GL chosen by itself (OSMesa on a CPU machine): MP4 and GIF."""
    run = folders[0]
    argv = [
        sys.executable,
        "-m",
        "mjx_push.cli",
        "video",
        str(run),
        "--trial",
        "1",
        "--width",
        "160",
        "--frames-per-move",
        "1",
        "--fps",
        "10",
        "--gif",
    ]
    r = subprocess.run(argv, env=_env(), capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    out = run / trial_record.VIDEO_DIR
    assert sorted(p.name for p in out.iterdir()) == ["trial0001.gif", "trial0001.mp4"], "no partial file left"
    frames_ = [f for f in imageio.get_reader(out / "trial0001.mp4")]
    assert len(frames_) == MOVES + 10 and frames_[0].shape == (128 + 64, 320, 3)  # 10 moves, then 1 s held
    top = lambda f: f[:128, 160:].astype(float)  # noqa: E731  (the view from above)
    assert top(frames_[0]).std() > 5, "the scene is drawn"
    assert np.abs(top(frames_[0]) - top(frames_[MOVES - 1])).mean() > 0.5, "the tip and object moved"
    with Image.open(out / "trial0001.gif") as gif:  # every 2nd frame, identical ones merged: the same 2 s
        durations = [f.info["duration"] for f in ImageSequence.Iterator(gif)]
        assert gif.size == (320, 192) and sum(durations) == pytest.approx(2000, abs=20)


def test_no_gl_names_the_package_and_leaves_nothing(folders, tmp_path):
    out = tmp_path / "v"
    argv = [sys.executable, "-m", "mjx_push.cli", "video", str(folders[0]), "--trial", "0", "--out", str(out)]
    r = subprocess.run(
        argv, env=_env(MUJOCO_GL="osmesa", PYOPENGL_PLATFORM="egl"), capture_output=True, text=True, timeout=600
    )
    assert r.returncode == 2
    err = [line for line in r.stderr.splitlines() if line.startswith("mjx-push video: error:")]
    assert len(err) == 1 and "apt-get install -y libosmesa6" in err[0] and "MUJOCO_GL=osmesa" in err[0]
    assert not out.exists() or not any(out.iterdir())


def test_a_failed_encode_leaves_no_file(tmp_path):
    def broken():
        for _ in range(3):
            yield np.zeros((64, 64, 3), np.uint8)
        raise RuntimeError("renderer died")

    with pytest.raises(RuntimeError, match="renderer died"):
        video.write_video(broken(), tmp_path / "a.mp4", 10, gif_path=tmp_path / "a.gif")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "args, message",
    [
        (["--trial", "4"], "--trial 4: out of range; tiny has trials 0 to 3"),
        (["--worst", "0"], "--worst 0: must be >= 1"),
        (["--trial", "0", "--unit", "oracle_exp1_x"], "--unit oracle_exp1_x: not in"),
        (["--trial", "0", "--width", "150"], "--width: must be a multiple of 16"),
    ],
)
def test_video_errors_are_one_line(folders, capsys, args, message):
    assert cli.main(["video", str(folders[0]), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1, err


def test_a_folder_without_trajectories(tmp_path, capsys):
    assert cli.main(["video", str(tmp_path), "--median"]) == 2
    err = capsys.readouterr().err.strip()
    assert "no trajectories.npz" in err and "mjx-push run" in err and len(err.splitlines()) == 1


def test_reproduce_videos_are_the_median_and_the_worst(folders):
    rep = folders[1]
    doc = json.loads((rep / "results.json").read_text())
    t = [r for r in doc["trials"] if r["experiment"] == "exp1"]
    status = np.array([trial.STATUS_NAMES.index(r["status"]) for r in t])
    y = np.array([np.nan if r["y_targ_mm"] is None else r["y_targ_mm"] for r in t])
    d = np.array([r["distance_end_mm"] for r in t])
    want = {
        trial_record.video_stem("oracle_exp1_blue_square_", i) + ".mp4"
        for i in (trial_record.median_index(status, y, d), trial_record.worst_order(status, y, d)[0])
    }
    written = video.reproduce_videos(rep, SMALL)
    assert {p.name for p in written} == want
    assert {p.name for p in (rep / trial_record.VIDEO_DIR).iterdir()} == want
    # the videos rendered in a child: no GL library (OSMesa brings its own LLVM) in this JAX process
    loaded = Path("/proc/self/maps").read_text() if Path("/proc/self/maps").exists() else ""
    assert not any(lib in loaded for lib in ("libOSMesa", "libLLVM", "libEGL")), "GL loaded beside XLA"


def test_gl_is_kept_for_the_rendering_child_only(monkeypatch):
    monkeypatch.delenv(gl.RENDER_GL_ENV, raising=False)
    monkeypatch.delenv(gl.RENDER_CHILD_ENV, raising=False)
    monkeypatch.setenv("MUJOCO_GL", "osmesa")
    gl.keep_out()
    assert os.environ["MUJOCO_GL"] == "disable" and os.environ[gl.RENDER_GL_ENV] == "osmesa"
    env = gl.render_env()
    assert env["MUJOCO_GL"] == "osmesa" and gl.RENDER_GL_ENV not in env and env[gl.RENDER_CHILD_ENV] == "1"
    monkeypatch.setenv(gl.RENDER_CHILD_ENV, "1")  # in the child, keep_out leaves the choice alone
    monkeypatch.setenv("MUJOCO_GL", "egl")
    gl.keep_out()
    assert os.environ["MUJOCO_GL"] == "egl"
    monkeypatch.delenv(gl.RENDER_CHILD_ENV)
    monkeypatch.delenv(gl.RENDER_GL_ENV)
    monkeypatch.setenv("MUJOCO_GL", "glfw")  # a desktop back end loads nothing at import: left as it is
    gl.keep_out()
    assert os.environ["MUJOCO_GL"] == "glfw" and gl.render_env()["MUJOCO_GL"] == "glfw"
    monkeypatch.setenv("MUJOCO_GL", "disable")  # turned off by us or the user: the child picks its default
    assert "MUJOCO_GL" not in gl.render_env()


# --- the HTML report in a browser -----------------------------------------------------------------------------


class _Dom(html.parser.HTMLParser):
    """Tables (rows of cell texts), links and the body's attributes of a dumped DOM."""

    def __init__(self):
        super().__init__()
        self.tables, self.links, self.body, self._cell = [], [], {}, None

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "body":
            self.body = a
        elif tag == "table":
            self.tables.append({"class": a.get("class", ""), "rows": []})
        elif tag == "tr" and self.tables:
            self.tables[-1]["rows"].append([])
        elif tag in ("td", "th"):
            self._cell = []
        for k in ("href", "src"):
            if a.get(k):
                self.links.append(a[k])

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None:
            self.tables[-1]["rows"][-1].append("".join(self._cell).strip())
            self._cell = None


def _browse(page: Path, fragment: str = "", screenshot: Path | None = None) -> _Dom:
    url = page.resolve().as_uri() + fragment
    flags = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars", "--virtual-time-budget=5000"]
    if screenshot is not None:
        r = subprocess.run(
            flags + ["--window-size=1280,1600", f"--screenshot={screenshot}", url],
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert screenshot.is_file(), r.stderr[-2000:]
    r = subprocess.run(flags + ["--dump-dom", url], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "<table" in r.stdout, r.stderr[-2000:]
    dom = _Dom()
    dom.feed(r.stdout)
    return dom


def _check_page(page: Path, dom: _Dom, n_trials: int):
    assert dom.body.get("data-images-broken") == "0" and int(dom.body.get("data-images-loaded", 0)) >= 1
    for link in dom.links:
        u = urlparse(link)
        assert not u.scheme and not u.netloc, f"{link}: the page is offline"
        assert (page.parent / u.path).is_file(), f"{link} does not resolve"
    trials = [t for t in dom.tables if "trials" in t["class"]]
    assert sum(len(t["rows"]) - 1 for t in trials) == n_trials
    return trials


@pytest.mark.skipif(CHROMIUM is None, reason="no Chromium: apt-get install -y chromium-headless-shell")
def test_run_page_in_chromium(folders, tmp_path):
    run = folders[0]
    doc = json.loads((run / "results.json").read_text())
    page = report_html.write_run_html(run)
    shot = tmp_path / "run_report.png"
    dom = _browse(page, "#sort=trial:desc", shot)
    trials = _check_page(page, dom, len(doc["trials"]))
    assert [r[0] for r in dom.tables[0]["rows"][1:]] == ["tiny"], "the summary table rendered"
    for t in trials:
        order = [int(r[0]) for r in t["rows"][1:]]
        assert order == sorted(order, reverse=True) and len(order) == 2, "the page's script sorted the table"
    videos = [link for link in dom.links if link.startswith("videos/") and link.endswith(".mp4")]
    assert set(videos) == {f"videos/{p.name}" for p in (run / "videos").glob("*.mp4")}
    dom = _browse(page, "#sort=distance_mm")
    for t in [t for t in dom.tables if "trials" in t["class"]]:
        dist = [float(r[3]) for r in t["rows"][1:]]
        assert dist == sorted(dist)
    assert imageio.imread(shot).std() > 10, "the screenshot shows a page"


@pytest.mark.skipif(CHROMIUM is None, reason="no Chromium: apt-get install -y chromium-headless-shell")
def test_reproduce_page_in_chromium(folders, tmp_path):
    rep = folders[1]
    doc = json.loads((rep / "results.json").read_text())
    video.reproduce_videos(rep, SMALL)
    page = report_html.write_reproduce_html(
        rep, doc["cells"], doc["aggregates"], doc["trials"], doc["figures"], doc["generated"], doc["command"]
    )
    dom = _browse(page, "#sort=status", tmp_path / "reproduce_report.png")
    _check_page(page, dom, len(doc["trials"]))
    summary = dom.tables[0]["rows"]
    assert summary[1][:3] == ["oracle", "exp1", "all"] and summary[1][5] == "1.27 ± 0.51", "beside the paper's"
    linked = {link for link in dom.links if link.endswith(".mp4")}
    assert linked == {f"videos/{p.name}" for p in (rep / "videos").glob("*.mp4")} and linked
