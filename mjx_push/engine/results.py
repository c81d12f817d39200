"""What a run of trials gives, whichever backend ran it."""

from __future__ import annotations

import dataclasses

from mjx_push import results as results_mod
from mjx_push import trial


@dataclasses.dataclass
class Results:
    """What a run gives: per-trial ``results`` (``trial.TrialResult`` fields), per-move ``records``
    (``trial.MoveRecord`` fields, ``(trials, max_moves, ...)``; empty without ``keep_records``) and ``stats``
    (the layout, where the program came from, seconds to compile and run, and a pool's statistics)."""

    results: dict
    records: dict
    stats: dict

    @property
    def n(self) -> int:
        return int(len(self.results["status"]))

    @property
    def status_names(self) -> list[str]:
        return [trial.STATUS_NAMES[int(s)] for s in self.results["status"]]

    def summary(self) -> dict:
        """Mean and sd of y_targ over reached trials, success rate and counts by status."""
        return results_mod.summarize(self.results)
