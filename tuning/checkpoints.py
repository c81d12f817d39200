"""Orbax checkpoints of the training state, one per completed step (the last two kept), committed atomically."""

from __future__ import annotations

from pathlib import Path

import orbax.checkpoint as ocp


class Checkpoints:
    """The checkpoints of a job folder's ``checkpoints/``."""

    def __init__(self, directory):
        self.mngr = ocp.CheckpointManager(
            Path(directory).absolute(),
            options=ocp.CheckpointManagerOptions(max_to_keep=2, create=True, enable_async_checkpointing=False),
        )

    def latest(self):
        return self.mngr.latest_step()

    def save(self, step: int, state) -> None:
        self.mngr.save(step, args=ocp.args.StandardSave(state))
        self.mngr.wait_until_finished()

    def restore(self, step: int, like):
        return self.mngr.restore(step, args=ocp.args.StandardRestore(like))

    def close(self):
        self.mngr.close()
