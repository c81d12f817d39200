"""``mjx-push reproduce``: the paper's Experiments 1-3 and a robustness map, and a report beside the paper's.

    mjx-push reproduce [--experiment 1 2 3 map | all] [--perception oracle|cnn] [--trials N] [--quick]
                       [--seed S] --out DIR

Experiment 1: the blue square on planar foam from start 1, contact offsets (-30 .. 30 mm) x angles (-20, 0,
20 deg) x N trials. Experiment 2: five prisms x three starts x three surfaces x N, an external corner centred
on the tip. Experiment 3: five irregular objects x N random orientations, start 2, planar, beta servo gains
zeroed as in the paper. ``map``: Experiment 1's push over a dense grid of contact offsets x angles, one trial a
point (:mod:`mjx_push.experiments`).

The modules, by job: :mod:`.config` (what a run does, validated), :mod:`.cli` (flags), :mod:`.plan` (trials and
their randomised draws), :mod:`.simulate` (the engine's programs, run), :mod:`.units` (saved results),
:mod:`.stats` (diagnostics and statistics), :mod:`.tables` (CSV and Markdown), :mod:`.explain` (generated
prose), :mod:`.figures` and :mod:`.write` (the report), :mod:`.run` (end to end).
"""

from __future__ import annotations


def main(argv=None) -> int:
    """``mjx-push reproduce``'s entry point (:func:`mjx_push.reproduce.cli.main`)."""
    from mjx_push.reproduce import cli  # noqa: PLC0415 - the package's modules load on first use

    return cli.main(argv)
