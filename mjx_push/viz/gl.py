"""Headless OpenGL for MuJoCo's renderer: EGL on a GPU machine, OSMesa on a CPU one.

MuJoCo picks its GL back end (``MUJOCO_GL``) once, when ``mujoco`` is first imported, so
:func:`select_backend` must run before that import: the ``mjx-push video`` command calls it first
thing. An unusable back end is reported as one :class:`GLUnavailable` line naming the package to install.
"""

from __future__ import annotations

import os

#: The Debian package that gives MuJoCo's OSMesa back end its library (the CPU path).
OSMESA_PACKAGE = "libosmesa6"
OSMESA_FIX = f"install OSMesa (apt-get install -y {OSMESA_PACKAGE}) and set MUJOCO_GL=osmesa"
EGL_FIX = "on a GPU machine install the NVIDIA driver's EGL (libegl1) and set MUJOCO_GL=egl"


class GLUnavailable(RuntimeError):
    """No OpenGL context can be made for MuJoCo's renderer; the message names the cause and the fix."""


def default_backend() -> str:
    """``egl`` where an NVIDIA device is present, else ``osmesa`` (software rendering, any CPU)."""
    return "egl" if os.path.exists("/dev/nvidiactl") else "osmesa"


def select_backend() -> str:
    """Set ``MUJOCO_GL`` (and PyOpenGL's platform for OSMesa / EGL) unless the user set it; returns it.

    A desktop session (``DISPLAY`` or ``WAYLAND_DISPLAY`` set) keeps MuJoCo's own default (GLFW), which the
    interactive viewer needs, unless ``MUJOCO_GL`` says otherwise.
    """
    desktop = os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    if "MUJOCO_GL" not in os.environ and not desktop:
        os.environ["MUJOCO_GL"] = default_backend()
    backend = os.environ.get("MUJOCO_GL", "glfw").lower()
    if backend in ("osmesa", "egl"):
        os.environ.setdefault("PYOPENGL_PLATFORM", backend)
    return backend


def _fix(backend: str) -> str:
    if backend == "egl":
        return f"{EGL_FIX}, or {OSMESA_FIX}"
    if backend == "osmesa":
        return OSMESA_FIX
    return f"without a display, {OSMESA_FIX} (or MUJOCO_GL=egl on a GPU machine)"


def make_renderer(model, height: int, width: int):
    """A ``mujoco.Renderer`` of ``height x width`` pixels, or :class:`GLUnavailable` saying why and what to do."""
    import mujoco  # noqa: PLC0415 - select_backend must be able to run before mujoco is imported

    backend = os.environ.get("MUJOCO_GL", "glfw").lower()
    if not hasattr(mujoco, "Renderer"):  # the back end's GL library failed to load when mujoco was imported
        platform = os.environ.get("PYOPENGL_PLATFORM", "unset")
        raise GLUnavailable(
            f"no OpenGL for MuJoCo's renderer (MUJOCO_GL={backend}, PYOPENGL_PLATFORM={platform}: "
            f"its library did not load); {_fix(backend)}"
        )
    try:
        return mujoco.Renderer(model, height, width)
    except Exception as e:  # noqa: BLE001  (GLFW, EGL and OSMesa each fail in their own way)
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise GLUnavailable(
            f"no OpenGL context for MuJoCo's renderer (MUJOCO_GL={backend}: {first}); {_fix(backend)}"
        ) from None
