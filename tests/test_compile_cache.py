"""mjx_push.engine.cache: where the cache goes, that enabling it sets jax's config, and that it stores programs."""

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from mjx_push.engine import cache as compile_cache

ROOT = Path(__file__).resolve().parents[1]


def test_cache_dir_from_argument_env_and_default(monkeypatch, tmp_path):
    monkeypatch.delenv(compile_cache.ENV, raising=False)
    assert compile_cache.cache_dir() == Path("~/.cache/mjx_push/jax").expanduser()
    assert compile_cache.cache_dir(tmp_path / "x") == tmp_path / "x"
    monkeypatch.setenv(compile_cache.ENV, str(tmp_path / "env"))
    assert compile_cache.cache_dir() == tmp_path / "env"
    for off in ("off", "OFF", "0", "false", "none", ""):
        monkeypatch.setenv(compile_cache.ENV, off)
        assert compile_cache.cache_dir() is None
        assert compile_cache.enable() is None
    assert compile_cache.cache_dir("off") is None


def test_enable_sets_the_jax_config(monkeypatch, tmp_path):
    import jax

    monkeypatch.delenv(compile_cache.ENV, raising=False)
    before = jax.config.jax_compilation_cache_dir
    try:
        d = compile_cache.enable(tmp_path / "cache", min_compile_time_s=0.5)
        assert d == tmp_path / "cache" and d.is_dir()
        assert jax.config.jax_compilation_cache_dir == str(d)
        assert jax.config.jax_persistent_cache_min_compile_time_secs == pytest.approx(0.5)
        assert jax.config.jax_enable_compilation_cache
        # the size bound that turns on JAX's file lock, and the lock itself: concurrent processes never read a
        # half-written entry (an unlocked cache crashed a test run deserializing one)
        assert jax.config.jax_compilation_cache_max_size == compile_cache.MAX_SIZE_BYTES > 0
        from jax._src import lru_cache  # noqa: PLC0415 - the test looks at the class JAX's cache uses

        assert lru_cache.filelock is not None
        assert lru_cache.LRUCache(str(d), max_size=compile_cache.MAX_SIZE_BYTES).eviction_enabled
    finally:
        compile_cache.disable()
        jax.config.update("jax_compilation_cache_dir", before)
    assert jax.config.jax_compilation_cache_dir == before


def test_env_var_before_import_caches_compiled_programs(tmp_path):
    """Enabled before jax is imported (as in ``mjx-push``), a compiled program lands in the folder."""
    code = textwrap.dedent(
        """
        import sys
        from mjx_push.engine import cache as compile_cache
        d = compile_cache.enable(min_compile_time_s=0)
        assert "jax" not in sys.modules, "enable() must not import jax"
        import jax, jax.numpy as jnp
        assert jax.config.jax_compilation_cache_dir == str(d), jax.config.jax_compilation_cache_dir
        jax.jit(lambda x: jnp.cos(x) * 3 + 1)(jnp.arange(4.0)).block_until_ready()
        print("OK", d)
        """
    )
    env = dict(os.environ, MJX_PUSH_CACHE_DIR=str(tmp_path / "c"), JAX_PLATFORMS="cpu")
    for k in [k for k in env if k.startswith("JAX_COMPILATION_CACHE") or k.startswith("JAX_PERSISTENT_CACHE")]:
        env.pop(k)
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "OK" in r.stdout, r.stdout + r.stderr
    assert any(p.name.endswith("-cache") for p in (tmp_path / "c").iterdir()), list((tmp_path / "c").iterdir())


def test_cli_main_enables_the_cache_first():
    import inspect

    from mjx_push import cli

    src = inspect.getsource(cli.main)
    assert src.index("compile_cache.enable()") < src.index("_dispatch(argv)")
