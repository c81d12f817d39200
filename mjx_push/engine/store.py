"""Compiled programs kept on disk beside JAX's compilation cache, so that a warm run skips tracing and lowering.

JAX's persistent cache (:mod:`mjx_push.engine.cache`) is keyed by the lowered program, so a warm run still
traces and lowers it before it can look the executable up. This store keys a serialized executable instead by
what can be known without tracing (the program's name and static configuration, its argument tree with static
fields, shapes and dtypes, the source of every mjx_push module, the jax/jaxlib/mujoco versions, the device and
``XLA_FLAGS``) and loads it in seconds (``benchmarks/RESULTS.md`` has the figures).

A key cannot see everything a trace would (a constant captured by a closure, say), so every stored program is
**checked**: beside the run (from :meth:`Program.start_check`, once the device is busy), a background thread
traces and lowers the program as usual and compares the digest of its StableHLO text with the digest stored
with the executable. Callers wait for :meth:`Program.confirmed` before they keep any result; a mismatch removes
the stale executable, and the engine compiles the program again and reruns it.
``MJX_PUSH_PROGRAM_STORE_CHECK=after`` runs the check once the run is over instead (:data:`CHECK_MODES`).

The store is for accelerators: on the CPU backend a deserialized executable of the closed-loop pool ran in the
process that compiled it but crashed in another one, so there it stays off (the CPU keeps JAX's cache). It
lives in ``<compile cache>/programs/``, is on wherever the compile cache is (``MJX_PUSH_CACHE_DIR``), and
``MJX_PUSH_PROGRAM_STORE=off`` turns it off alone. It keeps at most ``MJX_PUSH_PROGRAM_STORE_MAX_GB`` (default
2) GB, dropping the least recently used entries. ``benchmarks/program_store.py`` measures it.
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import gc
import hashlib
import importlib
import os
import pickle
import re
import sys
import threading
import time
import warnings
from collections.abc import Callable
from pathlib import Path

import jax
import jaxlib
import mujoco
import numpy as np
from jax.experimental import serialize_executable

from mjx_push.engine import cache as compile_cache

ENV = "MJX_PUSH_PROGRAM_STORE"
MAX_GB_ENV = "MJX_PUSH_PROGRAM_STORE_MAX_GB"
CHECK_ENV = "MJX_PUSH_PROGRAM_STORE_CHECK"
#: When a stored program's check runs: ``beside`` the run (from :meth:`Program.start_check`) or ``after`` it (in
#: :meth:`Program.confirmed`: the run has the host to itself, and the check's tracing is added to the wall time).
CHECK_MODES = ("beside", "after")
#: Size limit of the store (GB): the least recently used entries go first.
DEFAULT_MAX_GB = 2.0
SUBDIR = "programs"
FORMAT = 3  # 3: the executable alone, loaded through JAX's public serialize_executable
_OFF = compile_cache.OFF_WORDS - {""}  # the cache's "off" words; unset (empty) is on here


#: Backends whose serialized executables load in another process (see the module's docstring).
SUPPORTED_BACKENDS = ("gpu", "cuda", "rocm", "tpu")


def store_dir(backends=None) -> Path | None:
    """The store's folder: ``programs/`` in JAX's active compilation-cache folder; None when either is off or
    the default backend is not one of ``backends`` (default :data:`SUPPORTED_BACKENDS`)."""
    backends = SUPPORTED_BACKENDS if backends is None else backends
    if os.environ.get(ENV, "").strip().lower() in _OFF or jax.default_backend() not in backends:
        return None
    if not jax.config.jax_enable_compilation_cache or not jax.config.jax_compilation_cache_dir:
        return None
    return Path(jax.config.jax_compilation_cache_dir) / SUBDIR


# --- keys ---------------------------------------------------------------------------------------------------

_ADDRESS = re.compile(r" at 0x[0-9a-fA-F]+")


def stable_text(x) -> str:
    """A text of ``x`` that is the same in every process (arrays by content, no object addresses)."""
    if isinstance(x, np.ndarray):
        return f"nd{x.dtype}{x.shape}:{hashlib.sha256(np.ascontiguousarray(x).tobytes()).hexdigest()[:16]}"
    if isinstance(getattr(x, "array", None), np.ndarray):  # mjx's hashable wrapper of a static array
        return stable_text(x.array)
    if isinstance(x, (tuple, list)):
        return "(" + ",".join(stable_text(v) for v in x) + ")"
    if isinstance(x, dict):
        items = sorted(x.items(), key=lambda kv: repr(kv[0]))
        return "{" + ",".join(f"{stable_text(k)}:{stable_text(v)}" for k, v in items) + "}"
    if isinstance(x, type):
        return f"{x.__module__}.{x.__qualname__}"
    return _ADDRESS.sub("", repr(x))


def _tree_text(treedef) -> str:
    """The argument tree's structure with every node's static data, stably (:func:`_stable`)."""
    data = treedef.node_data()
    if data is None:
        return "*"
    typ, aux = data
    return f"{stable_text(typ)}[{stable_text(aux)}]({','.join(_tree_text(c) for c in treedef.children())})"


def _leaf_text(x) -> str:
    shape, dtype = getattr(x, "shape", None), getattr(x, "dtype", None)
    if shape is None:
        return f"py:{type(x).__name__}:{x!r}"
    weak = getattr(x, "weak_type", False)
    return f"{dtype}{tuple(shape)}{'w' if weak else ''}"


_SOURCE_DIGEST: str | None = None


def source_digest() -> str:
    """Digest of every ``.py`` file of the installed mjx_push packages (the code a program is traced from)."""
    global _SOURCE_DIGEST
    if _SOURCE_DIGEST is None:
        h = hashlib.sha256()
        for name in ("mjx_push", "mjx_push.scenes", "mjx_push.tuning", "mjx_push.hardware"):
            for folder in importlib.import_module(name).__path__:
                for f in sorted(Path(folder).rglob("*.py")):
                    h.update(f"{name}/{f.relative_to(folder)}".encode())
                    h.update(f.read_bytes())
        _SOURCE_DIGEST = h.hexdigest()
    return _SOURCE_DIGEST


def _environment() -> str:
    d = jax.devices()[0]
    return "|".join(
        [
            jax.__version__,
            jaxlib.__version__,
            mujoco.__version__,
            d.platform,
            d.device_kind,
            str(getattr(d.client, "platform_version", "")),
            str(jax.device_count()),
            os.environ.get("XLA_FLAGS", ""),
            str(jax.config.jax_enable_x64),
            sys.version.split()[0],
        ]
    )


def program_key(name: str, static, args) -> str:
    """The store key of program ``name`` with static configuration ``static`` called on ``args`` (arrays or
    ``jax.ShapeDtypeStruct``s)."""
    leaves, treedef = jax.tree.flatten(args)
    h = hashlib.sha256()
    for part in (
        f"format {FORMAT}",
        name,
        stable_text(static),
        _tree_text(treedef),
        ";".join(map(_leaf_text, leaves)),
        source_digest(),
        _environment(),
    ):
        h.update(part.encode())
        h.update(b"\0")
    return h.hexdigest()[:40]


def lowered_digest(lowered) -> str:
    """Digest of a lowered program's StableHLO text: what the check compares."""
    return hashlib.sha256(lowered.as_text().encode()).hexdigest()


# --- the store ----------------------------------------------------------------------------------------------

_checker: cf.ThreadPoolExecutor | None = None


def _check_pool() -> cf.ThreadPoolExecutor:
    global _checker
    if _checker is None:
        _checker = cf.ThreadPoolExecutor(1, thread_name_prefix="program-check")
    return _checker


@dataclasses.dataclass
class Program:
    """A compiled program, fresh or from the store; ``source`` says which (``compiled``, ``stored``)."""

    compiled: object  # jax.stages.Compiled
    source: str
    path: Path | None = None  # the store's entry (named by the program's key)
    lower: Callable[[], object] | None = None  # a stored program's check traces and lowers it with this
    digest: str | None = None  # the digest stored with it
    seconds: float = 0.0  # to load (stored) or trace, lower and compile (compiled)
    check: cf.Future | None = None  # the running check: the digest of the program traced now
    check_seconds: float | None = None  # how long the check traced and lowered

    def start_check(self, now: bool = False) -> None:
        """Start checking a stored program in the background (:meth:`confirmed` starts it where nobody did).
        Callers start it once the device is busy: the check's tracing holds the interpreter for seconds. With
        ``$MJX_PUSH_PROGRAM_STORE_CHECK=after`` only ``now=True`` (what :meth:`confirmed` passes) starts it."""
        if self.lower is not None and self.check is None and (now or check_mode() == "beside"):
            self.check = _check_pool().submit(self._digest_now)

    def _digest_now(self) -> str:
        """The digest of the program traced and lowered now, with the cyclic garbage collector paused: tracing a
        large program makes the collector sweep the whole heap several times, each sweep holding the
        interpreter; its garbage is collected after."""
        t0 = time.perf_counter()
        was = gc.isenabled()
        gc.disable()
        try:
            return lowered_digest(self.lower())
        finally:
            if was:
                gc.enable()
            self.check_seconds = time.perf_counter() - t0

    def confirmed(self) -> bool:
        """Whether the program is the one tracing gives now (always, when it was compiled here); waits for the
        check. A stale stored program is removed from the store."""
        if self.lower is None:
            return True
        self.start_check(now=True)
        try:
            ok = self.check.result() == self.digest
        except Exception as e:  # noqa: BLE001 - a check that cannot trace rejects the program; the caller recompiles
            warnings.warn(f"program_store: checking {self.path} failed ({e!r}); compiling it again", stacklevel=2)
            ok = False
        if not ok and self.path is not None:
            self.path.unlink(missing_ok=True)
        return ok


def check_mode() -> str:
    """``$MJX_PUSH_PROGRAM_STORE_CHECK`` (default ``beside``), one of :data:`CHECK_MODES`."""
    raw = os.environ.get(CHECK_ENV, "beside").strip().lower() or "beside"
    if raw not in CHECK_MODES:
        raise ValueError(f"{CHECK_ENV}: must be one of {list(CHECK_MODES)}, got {raw!r}")
    return raw


def _load(path: Path):
    """``(compiled, digest)`` from a stored file, or None (missing, or unreadable: then removed)."""
    if not path.exists():
        return None
    try:
        doc = pickle.loads(path.read_bytes())
        if doc.get("format") != FORMAT:
            raise ValueError(f"format {doc.get('format')!r}")
        compiled = serialize_executable.deserialize_and_load(doc["executable"], doc["in_tree"], doc["out_tree"])
        os.utime(path)  # recently used: pruned last
        return compiled, doc["digest"]
    except Exception as e:  # noqa: BLE001 - a damaged or incompatible entry is a miss, never an error
        warnings.warn(f"program_store: cannot load {path} ({e!r}); compiling instead", stacklevel=2)
        path.unlink(missing_ok=True)
        return None


def _save(path: Path, compiled, digest: str, name: str) -> bool:
    """Store ``compiled`` atomically (a temporary file renamed into place); False where it cannot be serialized."""
    try:
        blob, in_tree, out_tree = serialize_executable.serialize(compiled)
        doc = pickle.dumps(
            {
                "format": FORMAT,
                "name": name,
                "digest": digest,
                "executable": blob,
                "in_tree": in_tree,
                "out_tree": out_tree,
                "saved": time.strftime("%Y-%m-%d %H:%M:%S"),
            }
        )
    except Exception as e:  # noqa: BLE001 - e.g. host callbacks or captured constants: run without the store
        warnings.warn(f"program_store: {name} cannot be stored ({e!r}); it will be traced on every run", stacklevel=2)
        return False
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f"{path.name}.{os.getpid()}.{threading.get_ident()}.tmp")
    tmp.write_bytes(doc)
    os.replace(tmp, path)
    prune(path.parent, keep=path)
    return True


def max_bytes() -> int:
    """The store's size limit: ``$MJX_PUSH_PROGRAM_STORE_MAX_GB`` (default :data:`DEFAULT_MAX_GB`) in bytes."""
    raw = os.environ.get(MAX_GB_ENV, str(DEFAULT_MAX_GB))
    try:
        gb = float(raw)
        if not gb > 0:
            raise ValueError
    except ValueError:
        raise ValueError(f"{MAX_GB_ENV}: must be a number of GB > 0, got {raw!r}") from None
    return int(gb * 2**30)


def prune(folder: Path, limit: int | None = None, keep: Path | None = None) -> list[Path]:
    """Remove the least recently used entries (by modification time: a load touches its entry) until the
    folder's entries fit ``limit`` bytes (default :func:`max_bytes`); never ``keep``. Returns what was removed."""
    limit = max_bytes() if limit is None else limit
    entries = sorted(folder.glob("*.pkl"), key=lambda f: f.stat().st_mtime)
    total = sum(f.stat().st_size for f in entries)
    removed = []
    for f in entries:
        if total <= limit:
            break
        if f == keep:
            continue
        total -= f.stat().st_size
        f.unlink(missing_ok=True)
        removed.append(f)
    return removed


def load_or_compile(
    name: str, static, args, lower: Callable[[], object], use_store: bool = True, backends=None
) -> Program:
    """Program ``name`` (static configuration ``static``) for ``args``: loaded from the store and checked in the
    background (:meth:`Program.start_check`), or traced, lowered (``lower()`` returns a ``jax.stages.Lowered``),
    compiled and stored.
    ``backends``: where the store is used (tests pass the CPU, loading in the process that stored)."""
    t0 = time.perf_counter()
    folder = store_dir(backends) if use_store else None
    if folder is None:
        return Program(lower().compile(), "compiled", seconds=time.perf_counter() - t0)
    max_bytes()  # a bad size limit or check mode fails here, before anything is compiled
    check_mode()
    path = folder / f"{program_key(name, static, args)}.pkl"
    got = _load(path)
    if got is not None:
        compiled, digest = got
        return Program(compiled, "stored", path, lower, digest, time.perf_counter() - t0)
    lowered = lower()
    digest = lowered_digest(lowered)
    # fresh, or from JAX's cache (the first run after the store came): stored either way
    compiled = lowered.compile()
    _save(path, compiled, digest, name)
    return Program(compiled, "compiled", path, seconds=time.perf_counter() - t0)
