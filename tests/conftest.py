"""Shared test set-up: the CPU, no GL, one compile cache for the run, a worker crash run again, shared fixtures."""

import logging
import os
import shutil
import tempfile

os.environ.setdefault("JAX_PLATFORMS", "cpu")
#: The run's own compilation cache, made by the controller (its workers and their commands inherit it): tests
#: build the same programs again and again (a scene per test), and the cache turns each repeat into a load.
OWN_CACHE_ENV = "MJX_PUSH_TESTS_OWN_CACHE"
if "MJX_PUSH_CACHE_DIR" not in os.environ:
    os.environ["MJX_PUSH_CACHE_DIR"] = tempfile.mkdtemp(prefix="mjx_push_tests_cache_")
    os.environ[OWN_CACHE_ENV] = "1"
from mjx_push.viz import gl  # noqa: E402

gl.keep_out()  # no GL where JAX simulates (videos render in a child process), before any test imports mujoco
from mjx_push.engine import cache as compile_cache  # noqa: E402

compile_cache.enable()
from mjx_push.scenes import catalog  # noqa: E402

logging.getLogger("absl").setLevel(logging.ERROR)

import dataclasses  # noqa: E402

import pytest  # noqa: E402

#: Tests that crashed their worker and were run again (in the controller process; see below).
_CRASHED: set[str] = set()


@pytest.hookimpl(optionalhook=True)
def pytest_handlecrashitem(crashitem, report, sched):
    """A test whose worker died (a signal, not a failed assertion) runs once more on a fresh worker.

    XLA's CPU compiler crashed a worker about once per full run, at random places and tests (segfaults and aborts
    in compiling or serializing programs; ``benchmarks/RESULTS.md``, *CI and tests*). A test that crashes twice
    fails; every re-run is listed in the summary."""
    if crashitem not in _CRASHED:
        _CRASHED.add(crashitem)
        sched.mark_test_pending(crashitem)
        report.outcome = "rerun"


def pytest_unconfigure(config):
    if os.environ.get(OWN_CACHE_ENV) and not os.environ.get("PYTEST_XDIST_WORKER"):
        shutil.rmtree(os.environ["MJX_PUSH_CACHE_DIR"], ignore_errors=True)


def pytest_terminal_summary(terminalreporter):
    if _CRASHED:
        terminalreporter.write_line(f"run again after crashing their worker: {', '.join(sorted(_CRASHED))}")


#: One small trial configuration shared by every MJX trial test, so the batch
#: function compiles once per test session (tests use 4-trial batches).
SMALL_MAX_MOVES = 80
SMALL_BATCH = 4


@pytest.fixture(scope="session")
def small_cfg():
    from mjx_push import trial

    return dataclasses.replace(trial.TrialConfig(), max_moves=SMALL_MAX_MOVES)


@pytest.fixture(scope="session")
def blue_scene():
    from mjx_push import engine

    return engine.build_scene(catalog.BUILTIN_OBJECTS["blue_square"])


#: Every randomisation off: a trial is its nominal set-up.
def no_randomization():
    from mjx_push.scenario import Randomization

    return Randomization(
        friction_rel_sd=0,
        mass_rel_sd=0,
        com_offset_sd_mm=0,
        offset_jitter_mm=0,
        angle_jitter_deg=0,
        perception_noise_scale=0,
    )


def run_batch(scene, params, cfg, chunk=None, perception="oracle"):
    """``params`` through the engine as fixed batches (of ``chunk``): NumPy ``(results, records)``."""
    from mjx_push import engine

    out = engine.run_trials(
        scene, params, cfg, engine.RunOptions(layout="batch", chunk=chunk, progress=False, perception=perception)
    )
    return out.results, out.records
