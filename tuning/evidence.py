"""What ``estimator: auto`` tries first: measured sample efficiency, not a fixed order.

``benchmarks/sample_efficiency.py`` tunes one problem with each estimator and a random search on the same trial
budget and writes a results file whose ``ranking`` lists the gradient estimators from the fewest simulated trials
to reach the random search's held-out loss to the most (ties and misses by their final held-out loss). ``auto``
tries them in that order (:mod:`mjx_push.tuning.check`); ``estimator.prefer: [...]`` gives the order in the spec
instead, ``estimator.evidence: FILE`` another results file, ``default`` the one shipped in ``tuning/evidence/``.
"""

from __future__ import annotations

import json
from pathlib import Path

from mjx_push import validation

from .settings import AUTO_CANDIDATES, DEFAULT_EVIDENCE


def evidence_path(es) -> Path | None:
    if es.evidence is None:
        return None
    return DEFAULT_EVIDENCE if es.evidence == "default" else Path(es.evidence)


def read_ranking(path) -> tuple[list[str], dict]:
    """``(ranking, summary)`` of a sample-efficiency results file; ``InputError`` names the file and the key."""
    text = validation.read_text(path, validation.InputError, "sample-efficiency results file")
    try:
        d = json.loads(text)
    except json.JSONDecodeError as e:
        msg = f"sample-efficiency results file {path}: not JSON ({e.msg}, line {e.lineno})"
        raise validation.InputError(msg) from None
    ranking = d.get("ranking") if isinstance(d, dict) else None
    if not isinstance(ranking, list) or not ranking:
        raise validation.InputError(
            f"sample-efficiency results file {path}: ranking: expected a non-empty list of "
            f"estimators, got {validation.show(ranking)}"
        )
    unknown = [x for x in ranking if x not in AUTO_CANDIDATES]
    if unknown:
        raise validation.InputError(
            f"sample-efficiency results file {path}: ranking: {unknown} not among {list(AUTO_CANDIDATES)}"
        )
    keys = ("winner", "device", "date", "command", "target_loss", "trials_to_target", "note")
    summary = {k: d.get(k) for k in keys}
    return list(dict.fromkeys(ranking)), summary


def candidate_order(es) -> tuple[list[str], str]:
    """``(the estimators auto tries, in order; where the order comes from)`` for an ``EstimatorSpec``."""
    if es.prefer is not None:
        return list(es.prefer), "the spec's estimator.prefer"
    path = evidence_path(es)
    if path is None:
        raise validation.InputError(
            "estimator.evidence: auto chooses by measured evidence; give a "
            "sample-efficiency results file, 'default', or estimator.prefer"
        )
    ranking, s = read_ranking(path)
    rest = [x for x in AUTO_CANDIDATES if x not in ranking]  # not measured there: after the measured ones
    if not s.get("command"):  # a file no benchmark run wrote: an order, not evidence
        return ranking + rest, f"not measured: {path}" + (f" ({s['note']})" if s.get("note") else "")
    where = (
        f"measured: {path}"
        + (f", {s['device']}" if s.get("device") else "")
        + (f", {s['date']}" if s.get("date") else "")
    )
    return ranking + rest, where
