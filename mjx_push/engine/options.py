"""How the engine runs a set of trials: perception, layout (fixed batches or a refilling pool) and outputs."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from mjx_push.validation import Strict

PERCEPTIONS = ("oracle", "cnn")
LAYOUTS = ("auto", "batch", "pool")


class RunOptions(Strict):
    """Options of :func:`mjx_push.engine.run_trials`, each validated on construction.

    * ``perception``: ``oracle`` (true contact pose + the paper's CNN error) or ``cnn`` (rendered frame ->
      the shipped tactile CNN, in the loop).
    * ``layout``: ``batch`` (fixed chunks of ``chunk`` trials side by side, every trial played for
      ``max_moves``), ``pool`` (``slots`` trials side by side, a slot refilled as its trial ends: trials cost
      the moves they take) or ``auto`` (the engine chooses for the device: :mod:`mjx_push.engine.layout`).
    * ``chunk`` / ``slots``: the width of a batch or a pool (``None``: chosen for the device's memory).
    * ``chunk_moves``: pool moves between the host's progress checks.
    * ``keep_records``: return the per-move records (``trial.MoveRecord``) as well as the results.
    * ``store``: load and keep compiled programs in the program store (accelerators only).
    """

    perception: Literal["oracle", "cnn"] = "oracle"
    layout: Literal["auto", "batch", "pool"] = "auto"
    chunk: int | None = Field(None, ge=1, le=1_000_000)
    slots: int | None = Field(None, ge=1, le=1_000_000)
    chunk_moves: int = Field(25, ge=1, le=10_000)
    keep_records: bool = True
    progress: bool = True
    desc: str = "trials"
    store: bool = True

    @model_validator(mode="after")
    def _one_width(self):
        if self.chunk is not None and self.slots is not None:
            raise ValueError("chunk sets fixed batches and slots a pool: give one of them")
        if self.chunk is not None and self.layout == "pool":
            raise ValueError("chunk: a pool's width is slots, not chunk")
        if self.slots is not None and self.layout == "batch":
            raise ValueError("slots: a batch's width is chunk, not slots")
        return self

    def replace(self, **changes) -> "RunOptions":
        return RunOptions.model_validate({**self.model_dump(), **changes})
