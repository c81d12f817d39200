"""JAX's persistent compilation cache, on by default for the ``mjx-push`` command and the benchmarks.

Compiling one closed-loop trial batch takes tens of seconds (three copies of
``mjx.step`` inside the trial's scans); the cache stores the compiled
executables on disk, keyed by the program, its shapes, the device and the
jax/XLA versions, so a second run of the same command skips compilation.

Location: ``$MJX_PUSH_CACHE_DIR`` if set, else ``~/.cache/mjx_push/jax``;
``MJX_PUSH_CACHE_DIR=off`` (or ``0``, ``false``, ``none``, empty) disables it.
Call :func:`enable` before the first compilation.
"""

from __future__ import annotations

import os
import sys
import warnings
from pathlib import Path

#: The cache's size bound: JAX evicts the least recently used programs beyond it.
MAX_SIZE_BYTES = 8 * 1024**3
ENV = "MJX_PUSH_CACHE_DIR"
DEFAULT_DIR = Path("~/.cache/mjx_push/jax")
OFF_WORDS = frozenset({"off", "0", "false", "no", "none", ""})


def cache_dir(path=None) -> Path | None:
    """Where the cache goes: ``path``, else ``$MJX_PUSH_CACHE_DIR``, else the default; ``None`` when disabled."""
    if path is None:
        env = os.environ.get(ENV)
        if env is not None:
            if env.strip().lower() in OFF_WORDS:
                return None
            path = env
        else:
            path = DEFAULT_DIR
    elif str(path).strip().lower() in OFF_WORDS:
        return None
    return Path(path).expanduser()


def enable(path=None, min_compile_time_s: float = 1.0) -> Path | None:
    """Turn the persistent cache on at ``cache_dir(path)``; returns the folder (``None``: disabled, nothing changed).

    Only programs that took at least ``min_compile_time_s`` to compile are
    stored. If jax is not imported yet, this only sets the ``JAX_*``
    environment variables jax reads at import (so commands that never use
    jax do not pay for importing it); otherwise it updates ``jax.config``.
    With neither ``path`` nor ``$MJX_PUSH_CACHE_DIR`` given, a
    ``$JAX_COMPILATION_CACHE_DIR`` set by the user is kept. A folder that
    cannot be created disables the cache with a warning instead of failing.
    """
    if path is None and ENV not in os.environ and os.environ.get("JAX_COMPILATION_CACHE_DIR"):
        path = os.environ["JAX_COMPILATION_CACHE_DIR"]
    d = cache_dir(path)
    if d is None:
        return None
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        warnings.warn(
            f"mjx_push.engine.cache: cannot create {d} ({e}); running without the compilation cache", stacklevel=2
        )
        return None
    settings = {
        "jax_enable_compilation_cache": True,
        "jax_compilation_cache_dir": str(d),
        "jax_persistent_cache_min_compile_time_secs": float(min_compile_time_s),
        "jax_persistent_cache_min_entry_size_bytes": 0,
        # A size bound turns on JAX's file lock, so that concurrent processes never read a half-written entry.
        "jax_compilation_cache_max_size": MAX_SIZE_BYTES,
    }
    if "jax" not in sys.modules:
        for k, v in settings.items():
            os.environ[k.upper()] = str(v).lower() if isinstance(v, bool) else str(v)
        return d
    import jax  # noqa: PLC0415 - only once the caller imported it (above): the cache imports no JAX itself

    for k, v in settings.items():
        jax.config.update(k, v)
    _reset()  # an earlier compilation may have set the cache up without a folder
    return d


def disable() -> None:
    """Turn the persistent cache off for the rest of the process."""
    import jax  # noqa: PLC0415 - lazily, as in enable()

    jax.config.update("jax_compilation_cache_dir", None)
    _reset()


def _reset() -> None:
    """Make JAX re-read its cache settings (``jax.experimental.compilation_cache``'s reset, where it exists)."""
    from jax.experimental.compilation_cache import compilation_cache  # noqa: PLC0415 - only once jax is imported

    reset = getattr(compilation_cache, "reset_cache", None)
    if reset is not None:
        reset()
