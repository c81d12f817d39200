"""The report's tables as text: CSV (round-tripping) and Markdown, and the number formats they share."""

from __future__ import annotations

import csv
import io
from pathlib import Path

from mjx_push import results
from mjx_push.reproduce.stats import OUTCOMES, THRESHOLDS_MM


def csv_text(rows: list[dict], columns) -> str:
    """CSV with a header; ``None`` as an empty field, floats at full precision (``repr``), so it round-trips."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for r in rows:
        w.writerow(["" if r[c] is None else (repr(r[c]) if isinstance(r[c], float) else r[c]) for c in columns])
    return buf.getvalue()


def write_csv(path, rows, columns) -> None:
    results._atomic_write_bytes(Path(path), csv_text(rows, columns).encode())


def read_csv(path) -> list[dict]:
    """Rows of a CSV written by :func:`write_csv`, numbers parsed, empty fields ``None``."""

    def parse(v):
        if v == "":
            return None
        if v in ("True", "False"):
            return v == "True"
        try:
            return int(v)
        except ValueError:
            pass
        try:
            return float(v)
        except ValueError:
            return v

    with open(path, newline="") as fh:
        return [{k: parse(v) for k, v in r.items()} for r in csv.DictReader(fh)]


def fmt_mm(m, s=None, digits=2) -> str:
    if m is None:
        return "n/a"
    return f"{m:.{digits}f} ± {s:.{digits}f}" if s is not None else f"{m:.{digits}f}"


def pct(x) -> str:
    return "n/a" if x is None else f"{100 * x:.0f} %"


def status_text(row: dict, skip=("reached",)) -> str:
    parts = [f"{s} {row[f'n_{s}']}" for s in OUTCOMES if s not in skip and row[f"n_{s}"]]
    return ", ".join(parts) if parts else "none"


def md_table(header, rows) -> str:
    out = ["| " + " | ".join(header) + " |", "| " + " | ".join("---" for _ in header) + " |"]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(out)


#: The summary table's columns beside the paper, in report.md and report.html alike.
SUMMARY_BESIDE_PAPER = (
    "perception",
    "experiment",
    "group",
    "reached",
    "y_targ mm (ours)",
    "y_targ mm (paper)",
    "success 20 / 40 / 50 mm",
    "moves",
    "other outcomes",
)


def summary_cells(row: dict) -> list[str]:
    return [
        f"{row['reached']}/{row['trials']}",
        fmt_mm(row["y_targ_mean_mm"], row["y_targ_sd_mm"]),
        " / ".join(pct(row[f"success_{int(r)}mm"]) for r in THRESHOLDS_MM),
        "n/a" if row["moves_mean"] is None else f"{row['moves_mean']:.0f}",
        status_text(row),
    ]


SUMMARY_HEADER = ["reached", "y_targ mm (reached)", "success 20 / 40 / 50 mm", "moves", "other outcomes"]


def fmt_n(x, unit=" mm", digits=0):
    return "n/a" if x is None else f"{x:.{digits}f}{unit}"
