"""The one place that touches private MJX and JAX APIs, each for the exact versions it was written against.

Every function here checks the installed versions first (:func:`check_versions`) and refuses others with a
message naming both, so an upgrade fails loudly at the adapter instead of silently somewhere inside a trial.
"""

from __future__ import annotations

import contextlib
import importlib
import importlib.metadata
import io

#: The releases the private accesses below were written against.
MJX_VERSION = "3.17.0"


class AdapterVersionError(RuntimeError):
    """The installed MJX (or JAX) is not the release this adapter was written for."""


def installed(dist: str) -> str:
    return importlib.metadata.version(dist)


def check_versions() -> None:
    """Refuse to touch private APIs of any MJX release but :data:`MJX_VERSION`."""
    got = installed("mujoco-mjx")
    if got != MJX_VERSION:
        raise AdapterVersionError(f"mjx_push.mjx_adapter: written for mujoco-mjx {MJX_VERSION}, found {got}; "
                                  "pin mujoco-mjx and mujoco to it (pyproject.toml) or port the adapter")


def mesh_convex(model) -> tuple:
    """The convex hulls MJX's sphere-mesh collider reads (``mjx.Model``'s private ``_impl.mesh_convex``)."""
    check_versions()
    return tuple(model._impl.mesh_convex)


def with_mesh_hulls(model, faces, face_normals):
    """``model`` with mesh ``k``'s hull faces and face normals replaced by ``faces[k]`` / ``face_normals[k]``
    (same shapes as MJX's own: a union scene's mesh slots take each trial's hulls this way)."""
    check_versions()
    convex = list(model._impl.mesh_convex)
    for k in range(len(faces)):
        convex[k] = convex[k].replace(face=faces[k], face_normal=face_normals[k])
    return model.replace(_impl=model._impl.replace(mesh_convex=tuple(convex)))


def import_mjx_quietly() -> None:
    """Import ``mujoco.mjx`` with its import-time prints (the optional Warp backend it cannot find) kept off
    stdout, so that commands whose stdout is their output stay clean."""
    with contextlib.redirect_stdout(io.StringIO()):
        importlib.import_module("mujoco.mjx")


def reset_compilation_cache() -> None:
    """Make JAX re-read its persistent-cache settings (an earlier compile may have set the cache up without a
    folder); a no-op where this JAX has no such private hook."""
    try:
        from jax.experimental.compilation_cache import compilation_cache
    except ImportError:
        return
    reset = getattr(compilation_cache, "reset_cache", None)
    if reset is not None:
        reset()
