"""MJX's import-time prints (the optional Warp backend it cannot find) kept off stdout, so that commands whose
stdout is their output (``mjx-push check``) stay clean. Importing this module imports MJX quietly, so a command
imports it before any module that imports MJX."""

from __future__ import annotations

import contextlib
import importlib
import io

from mjx_push.viz import gl


def import_mjx() -> None:
    """Import ``mujoco.mjx`` with its prints swallowed (a later import is then silent); GL is kept out of the
    process first (:func:`gl.keep_out`), since MuJoCo reads its back end once, at its first import."""
    gl.keep_out()
    with contextlib.redirect_stdout(io.StringIO()):
        importlib.import_module("mujoco.mjx")


import_mjx()
