"""mjx_push: a differentiable MJX batch simulator of goal-driven tactile pushing.

Lloyd & Lepora, "Goal-Driven Robotic Pushing Using Tactile and Proprioceptive Feedback". Poses at the
controller boundary are (x, y, z [mm], alpha, beta, gamma [deg]) in extrinsic-xyz Euler; MuJoCo works in
metres and radians. The Python API (:mod:`mjx_push.api`): ``scenarios``, ``load``, ``make_scenario``, ``run``;
its names load on first use, so that ``import mjx_push`` stays light for commands that never simulate.
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"
_API = ("scenarios", "load", "make_scenario", "run")


def __getattr__(name: str):
    if name in _API:
        return getattr(importlib.import_module("mjx_push.api"), name)
    raise AttributeError(f"module 'mjx_push' has no attribute {name!r}")
