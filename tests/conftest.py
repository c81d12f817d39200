"""Shared test set-up: quiet MJX's optional-backend import warnings, cache compiles."""

import logging
import os

os.environ.setdefault("JAX_PLATFORMS", "cpu")
from mjx_push import gl  # noqa: E402

gl.select_backend()  # headless GL for MuJoCo's renderer, chosen before any test imports mujoco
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
    from mjx_push import runner
    from mjx_push.scenes import objects

    return runner.build_scene(objects.BUILTIN_OBJECTS["blue_square"])
