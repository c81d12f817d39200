"""mjx_push.engine.store: stored executables load without tracing, give the same results, and a stale one is caught.

The store is off on the CPU backend (a deserialized executable of the pool crashes in another process, jax 0.10);
in the process that stored it, loading works, so these tests store and load in one process with the CPU allowed.
"""

import gc
import warnings

import numpy as np
import pytest

from mjx_push import randomize
from mjx_push.engine import cache as compile_cache
from mjx_push.engine import store as program_store


@pytest.fixture
def store(tmp_path, monkeypatch):
    """A fresh compile cache with the store allowed on the CPU; the session's cache settings come back after."""
    import jax

    before = jax.config.jax_compilation_cache_dir, jax.config.jax_enable_compilation_cache
    monkeypatch.delenv(program_store.ENV, raising=False)
    monkeypatch.setattr(program_store, "SUPPORTED_BACKENDS", ("cpu",))
    compile_cache.enable(tmp_path / "cache", min_compile_time_s=0)
    try:
        yield tmp_path / "cache" / program_store.SUBDIR
    finally:
        compile_cache.disable()
        jax.config.update("jax_compilation_cache_dir", before[0])
        jax.config.update("jax_enable_compilation_cache", before[1])


def _program(scale):
    import jax
    import jax.numpy as jnp

    @jax.jit
    def f(x, y):
        def body(c, _):
            return jnp.sin(c) * scale + y, None

        return jax.lax.scan(body, x, None, length=20)[0]

    return f


def _args():
    import jax.numpy as jnp

    return jnp.linspace(0.0, 1.0, 64), jnp.float32(0.5)


def test_store_then_load_gives_the_same_program(store):
    f, args = _program(1.01), _args()
    first = program_store.load_or_compile("test.f", {"scale": 1.01}, args, lambda: f.lower(*args))
    assert first.source == "compiled" and first.confirmed()
    assert first.path.exists() and first.path.parent == store
    again = program_store.load_or_compile("test.f", {"scale": 1.01}, args, lambda: f.lower(*args))
    assert again.source == "stored" and again.path == first.path
    assert again.check is None  # nothing traced until the caller starts the check (or asks for the verdict)
    np.testing.assert_array_equal(np.asarray(again.compiled(*args)), np.asarray(f(*args)))
    assert again.confirmed()  # the background check traced the same program
    assert again.path.exists()
    assert again.check_seconds > 0 and gc.isenabled()  # the collector, paused for the check, runs again


def test_the_check_after_the_run_and_a_bad_mode(store, monkeypatch):
    f, args = _program(1.03), _args()
    program_store.load_or_compile("test.f", "mode", args, lambda: f.lower(*args))
    monkeypatch.setenv(program_store.CHECK_ENV, "after")
    loaded = program_store.load_or_compile("test.f", "mode", args, lambda: f.lower(*args))
    loaded.start_check()
    assert loaded.source == "stored" and loaded.check is None  # "after": not beside the run
    assert loaded.confirmed() and loaded.check is not None
    monkeypatch.setenv(program_store.CHECK_ENV, "sometimes")
    with pytest.raises(ValueError, match=r"MJX_PUSH_PROGRAM_STORE_CHECK.*\['beside', 'after'\].*'sometimes'"):
        program_store.load_or_compile("test.f", "mode", args, lambda: f.lower(*args))


def test_a_stale_program_is_caught_and_removed(store):
    """The key says nothing of the closure's constant, so a changed one loads the old executable: the check,
    which traces the program as it is now, rejects it."""
    args = _args()
    old, new = _program(1.01), _program(0.99)
    program_store.load_or_compile("test.f", "same key", args, lambda: old.lower(*args))
    stale = program_store.load_or_compile("test.f", "same key", args, lambda: new.lower(*args))
    assert stale.source == "stored"
    assert not np.allclose(np.asarray(stale.compiled(*args)), np.asarray(new(*args)))  # it is the old program
    assert not stale.confirmed()
    assert not stale.path.exists()
    fresh = program_store.load_or_compile("test.f", "same key", args, lambda: new.lower(*args))
    assert fresh.source == "compiled"
    np.testing.assert_array_equal(np.asarray(fresh.compiled(*args)), np.asarray(new(*args)))


def test_keys_follow_shapes_static_values_and_array_contents(store):
    import jax.numpy as jnp

    a, b = _args()
    key = program_store.program_key
    base = key("f", {"gain": 1}, (a, b))
    assert base == key("f", {"gain": 1}, (a, b))
    assert base != key("f", {"gain": 2}, (a, b))
    assert base != key("g", {"gain": 1}, (a, b))
    assert base != key("f", {"gain": 1}, (jnp.zeros(65), b))
    assert base != key("f", {"gain": 1}, (a.astype(jnp.float16), b))
    assert program_store.stable_text(np.arange(3)) != program_store.stable_text(np.arange(1, 4))
    assert " at 0x" not in program_store.stable_text(object())


def test_a_damaged_entry_is_a_miss(store):
    f, args = _program(1.01), _args()
    first = program_store.load_or_compile("test.f", 1, args, lambda: f.lower(*args))
    first.path.write_bytes(b"not a pickle")
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        again = program_store.load_or_compile("test.f", 1, args, lambda: f.lower(*args))
    assert again.source == "compiled" and any("cannot load" in str(x.message) for x in w)
    np.testing.assert_array_equal(np.asarray(again.compiled(*args)), np.asarray(f(*args)))


def test_off_on_the_cpu_by_default_and_by_env(tmp_path, monkeypatch):
    import jax

    before = jax.config.jax_compilation_cache_dir, jax.config.jax_enable_compilation_cache
    try:
        compile_cache.enable(tmp_path / "c", min_compile_time_s=0)
        assert jax.default_backend() == "cpu" and program_store.store_dir() is None
        assert program_store.store_dir(("cpu",)) == tmp_path / "c" / program_store.SUBDIR
        monkeypatch.setenv(program_store.ENV, "off")
        assert program_store.store_dir(("cpu",)) is None
    finally:
        compile_cache.disable()
        jax.config.update("jax_compilation_cache_dir", before[0])
        jax.config.update("jax_enable_compilation_cache", before[1])
    assert program_store.store_dir(("cpu",)) is None or before[0]  # no cache folder: no store


def test_a_stored_pool_runs_its_trials_as_compiled(store, blue_scene):
    """The closed-loop pool (two programs, the second compiled for the first's output) through the store."""
    import dataclasses

    from mjx_push import control, experiments, trial
    from mjx_push.engine import pool
    from mjx_push.placement import Placement
    from mjx_push.scenario import Randomization

    start = experiments.STARTS_W["start1"]
    specs = [randomize.TrialSpec("planar", start, experiments.TARGET_W, Placement("face", o, 0)) for o in (0, 15, -15)]
    params = randomize.draw_params(blue_scene, specs, control.Gains.paper(), Randomization(), 5)
    cfg = dataclasses.replace(trial.TrialConfig(), max_moves=6)
    p = pool.Pool(blue_scene.static, cfg, slots=2, chunk_moves=3)
    args = (blue_scene.mjx_model, blue_scene.prisms, params)
    compiled = p.compile(*args)
    assert compiled.source == "compiled" and len(list(store.glob("*.pkl"))) == 2
    loaded = p.compile(*args)
    assert loaded.source == "stored"
    res_c, rec_c, stats_c = pool.run(compiled, *args, progress=False)
    assert all(prog.check is None for prog in loaded.programs)
    res_l, rec_l, stats_l = pool.run(loaded, *args, progress=False)
    assert all(prog.check is not None for prog in loaded.programs)  # started by the run, beside its chunks
    assert loaded.confirmed()
    for k in res_c:
        np.testing.assert_array_equal(res_l[k], res_c[k], err_msg=k)
    np.testing.assert_array_equal(rec_l["object_pos_w"], rec_c["object_pos_w"])
    timing = {"chunk_s"}
    assert {k: v for k, v in stats_l.items() if k not in timing} == {
        k: v for k, v in stats_c.items() if k not in timing
    }
    assert stats_c["trial_moves"] == int(res_c["moves"].sum())


def test_prune_drops_the_least_recently_used_entries(tmp_path, monkeypatch):
    import os

    files = []
    for k in range(4):
        f = tmp_path / f"e{k}.pkl"
        f.write_bytes(b"x" * 100)
        os.utime(f, (1000 + k, 1000 + k))
        files.append(f)
    os.utime(files[0], (2000, 2000))  # the oldest entry was loaded last
    removed = program_store.prune(tmp_path, limit=250, keep=files[1])  # e1 is the one just stored
    assert removed == [files[2], files[3]]
    assert [f.exists() for f in files] == [True, True, False, False]
    assert program_store.prune(tmp_path, limit=250) == []
    monkeypatch.setenv(program_store.MAX_GB_ENV, "0")
    with pytest.raises(ValueError, match="MJX_PUSH_PROGRAM_STORE_MAX_GB: must be a number of GB > 0, got '0'"):
        program_store.max_bytes()
    monkeypatch.setenv(program_store.MAX_GB_ENV, "0.5")
    assert program_store.max_bytes() == 2**29
