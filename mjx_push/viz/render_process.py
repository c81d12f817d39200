"""Videos render in a child process of their own, so that GL (OSMesa's LLVM) never loads where JAX compiles.

The parent does everything that needs JAX (the recorded trials, the TacTip frames and CNN inputs) and hands the
child a pickled list of :class:`Job`; the child (``python -m mjx_push.viz.render_process JOBS``) chooses MuJoCo's
headless GL back end before it imports ``mujoco``, renders and encodes each video, and writes a JSON report
beside the jobs. A GL that cannot be had comes back as :class:`gl.GLUnavailable` with the child's one line.
"""

from __future__ import annotations

import dataclasses
import json
import pickle
import subprocess
import sys
import tempfile
from pathlib import Path

from mjx_push.viz import gl

#: The child's exit status for "no GL" (its one-line reason is the last line of its stderr).
NO_GL = 3


@dataclasses.dataclass(frozen=True)
class Job:
    """One video: a recorded trial, the folder it goes to, and its TacTip frames and CNN inputs per move."""

    trial: object  # mjx_push.viz.record.RecordedTrial
    out_dir: Path
    tactile: tuple  # (frames (n, 480, 640) uint8, CNN inputs (n, size, size) float)


def run(jobs: list[Job], options) -> dict:
    """Render ``jobs`` with ``options`` (``video.VideoOptions``) in one child; its report: ``paths`` written,
    ``frames``, ``render_s`` and the GL back end and renderer it used."""
    if not jobs:
        return {"paths": [], "frames": 0, "render_s": 0.0}
    with tempfile.TemporaryDirectory(prefix="mjx_push_render_") as tmp:
        job_file = Path(tmp) / "jobs.pkl"
        job_file.write_bytes(pickle.dumps((jobs, options)))
        r = subprocess.run(
            [sys.executable, "-m", "mjx_push.viz.render_process", str(job_file)],
            env=gl.render_env(),
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        lines = [line for line in r.stderr.strip().splitlines() if line.strip()]
        if r.returncode == NO_GL:
            raise gl.GLUnavailable(lines[-1] if lines else "no OpenGL for MuJoCo's renderer")
        if r.returncode != 0:
            raise RuntimeError(f"the video renderer failed (exit {r.returncode}): {lines[-1] if lines else ''}")
        report = json.loads((Path(tmp) / "report.json").read_text())
    report["paths"] = [Path(p) for p in report["paths"]]
    return report


def main(argv=None) -> int:
    """The child: GL first, then ``mujoco`` and the renderer."""
    argv = sys.argv[1:] if argv is None else argv
    backend = gl.select_backend()
    from mjx_push.viz import video  # noqa: PLC0415 - imports mujoco, which fixes its GL back end on import

    job_file = Path(argv[0])
    jobs, options = pickle.loads(job_file.read_bytes())
    try:
        report = video.render_jobs(jobs, options)
    except gl.GLUnavailable as e:
        print(str(e), file=sys.stderr)
        return NO_GL
    report.update(mujoco_gl=backend, paths=[str(p) for p in report["paths"]])
    (job_file.parent / "report.json").write_text(json.dumps(report))
    return 0


if __name__ == "__main__":
    sys.exit(main())
