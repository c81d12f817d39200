"""Headless OpenGL for MuJoCo's renderer: EGL on a GPU machine, OSMesa on a CPU one, in a process of its own.

MuJoCo picks its GL back end (``MUJOCO_GL``) once, when ``mujoco`` is first imported. OSMesa's software
rasteriser brings Mesa's own LLVM, which PyOpenGL loads into the process's global symbol scope beside XLA's
CPU compiler (LLVM too), and no simulating process needs GL. So GL never loads where JAX simulates:
:func:`keep_out` (run before ``mujoco`` is imported by every simulating entry point) turns a headless back
end off for the process and keeps the choice for the rendering child, whose environment :func:`render_env`
gives and which calls :func:`select_backend` first thing. An unusable back end is one :class:`GLUnavailable`
line naming the package.
"""

from __future__ import annotations

import os

#: The Debian package that gives MuJoCo's OSMesa back end its library (the CPU path).
OSMESA_PACKAGE = "libosmesa6"
#: Where :func:`keep_out` keeps a headless ``MUJOCO_GL`` it turned off, for the rendering child.
RENDER_GL_ENV = "MJX_PUSH_RENDER_GL"
#: The back ends that load a GL library at ``import mujoco`` (GLFW loads nothing until a window opens).
HEADLESS = ("osmesa", "egl")
#: Set in the rendering child's environment: there :func:`keep_out` leaves GL on.
RENDER_CHILD_ENV = "MJX_PUSH_RENDER_CHILD"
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


def keep_out() -> None:
    """Keep GL out of this (simulating) process: a headless ``MUJOCO_GL`` set by the user moves to
    :data:`RENDER_GL_ENV` and ``mujoco`` loads with GL disabled. Call before ``mujoco`` is first imported."""
    backend = os.environ.get("MUJOCO_GL", "").strip().lower()
    if backend in HEADLESS and not os.environ.get(RENDER_CHILD_ENV):
        os.environ.setdefault(RENDER_GL_ENV, backend)
        os.environ["MUJOCO_GL"] = "disable"


def render_env() -> dict[str, str]:
    """The environment of a rendering child: the user's headless choice (kept by :func:`keep_out`), else
    MuJoCo's own default where a desktop is, else :func:`default_backend`; :func:`select_backend` fills in the
    rest in the child."""
    env = dict(os.environ, **{RENDER_CHILD_ENV: "1"})
    kept = env.pop(RENDER_GL_ENV, None)
    if kept:
        env["MUJOCO_GL"] = kept
    elif env.get("MUJOCO_GL", "").strip().lower() == "disable":
        env.pop("MUJOCO_GL")
    return env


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


def renderer_name(model) -> str:
    """The OpenGL renderer string of the context MuJoCo renders in (the GPU's name, or llvmpipe)."""
    from OpenGL import GL  # noqa: PLC0415 - PyOpenGL loads only in the rendering child, after select_backend

    r = make_renderer(model, 16, 16)
    try:
        return GL.glGetString(GL.GL_RENDERER).decode()
    finally:
        r.close()
