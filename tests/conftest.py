"""Shared test set-up: the CPU, no GL and no persistent compile cache in the test processes, shared fixtures."""

import logging
import os

os.environ.setdefault("JAX_PLATFORMS", "cpu")
# No persistent compilation cache in the test processes or the commands they start (tests of the cache give it a
# folder of their own): with it, workers crashed now and then serializing or reading executables (XLA CPU).
os.environ.setdefault("MJX_PUSH_CACHE_DIR", "off")
from mjx_push.viz import gl  # noqa: E402

gl.keep_out()  # no GL where JAX simulates (videos render in a child process), before any test imports mujoco
from mjx_push.scenes import catalog  # noqa: E402

logging.getLogger("absl").setLevel(logging.ERROR)

import dataclasses  # noqa: E402

import pytest  # noqa: E402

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
