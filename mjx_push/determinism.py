"""Bit-for-bit reproducible GPU runs, at a price: XLA's deterministic GPU ops.

On the CPU a seed gives the same trials bit for bit. On a GPU, XLA's
scatter-adds and reductions sum in no fixed order, and a contact-rich push
amplifies the last-bit differences: two runs of one command part by
millimetres trial by trial. XLA's ``--xla_gpu_deterministic_ops=true`` fixes
the order, at a price in speed (``benchmarks/RESULTS.md`` has both figures).

Turn it on with ``mjx-push --deterministic COMMAND ...`` or
``MJX_PUSH_DETERMINISTIC=1``; call :func:`enable` before jax creates its
backend (before the first array or compilation). It changes nothing on the
CPU, whose runs are deterministic already.
"""

from __future__ import annotations

import os
import sys

from mjx_push import validation

ENV = "MJX_PUSH_DETERMINISTIC"
FLAG = "--xla_gpu_deterministic_ops=true"
_ON = {"1", "true", "yes", "on"}
_OFF = {"0", "false", "no", "off", ""}


class DeterminismError(RuntimeError):
    """The deterministic mode was asked for after JAX created its backend."""


def requested() -> bool:
    """Whether ``$MJX_PUSH_DETERMINISTIC`` asks for deterministic GPU ops; a value that is neither on nor off is an
    error naming the variable and the allowed values."""
    v = os.environ.get(ENV, "").strip().lower()
    if v in _ON:
        return True
    if v in _OFF:
        return False
    raise validation.InputError(
        f"{ENV}={os.environ[ENV]!r}: allowed values are {sorted(_ON)} (on) or {sorted(_OFF - {''})} (off)"
    )


def active() -> bool:
    """Whether ``XLA_FLAGS`` holds the deterministic-ops flag (as the last word on it)."""
    words = [w for w in os.environ.get("XLA_FLAGS", "").split() if w.startswith("--xla_gpu_deterministic_ops")]
    return bool(words) and words[-1].split("=", 1)[-1].lower() in ("true", "1")


def enable() -> None:
    """Add the flag to ``XLA_FLAGS``; refuses once jax has a backend, since XLA reads its flags only then."""
    if active():
        return
    if _backend_started():
        raise DeterminismError(
            "mjx_push.determinism.enable() must run before jax creates its backend "
            "(set MJX_PUSH_DETERMINISTIC=1 or XLA_FLAGS=--xla_gpu_deterministic_ops=true instead)"
        )
    os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " " + FLAG).strip()


def _backend_started() -> bool:
    if "jax" not in sys.modules:  # no backend without jax, and nothing here imports it
        return False
    from mjx_push import mjx_adapter  # noqa: PLC0415 - only where jax is imported already

    return mjx_adapter.backends_started()
