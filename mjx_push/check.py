"""``mjx-push check [--kind scenario|gains|spec] FILE...``: validate input files without simulating.

One line per file, ``PATH: ok`` or ``PATH: error: FIELD: message``; exit 0 when every file is valid, 2
otherwise. Without ``--kind`` the kind is told from the file's keys. The checks are the ones ``mjx-push run``,
``reproduce``, ``tune`` and ``deploy`` make before they start (:mod:`mjx_push.validation`).
"""

from __future__ import annotations

import argparse
import sys

from mjx_push import quiet, schedule, validation
from mjx_push.scenario import load_scenario

KINDS = ("scenario", "gains", "spec")
#: Keys only a file of that kind has at its top level.
GAINS_KEYS = {"kp", "ki", "kd", "align_kp", "near", "far", "schedule", "gains"}
SPEC_KEYS = {"train", "heldout", "free", "estimator", "optimizer", "steps", "extends", "base_gains"}


def kind_of(path) -> str:
    """The kind of input file ``path`` by its top-level keys (``InputError`` when it cannot tell)."""
    d = validation.read_yaml(path, validation.InputError, "file")
    if not isinstance(d, dict):
        raise validation.InputError(f"top level: expected a mapping, got {validation.show(d)}")
    keys = set(d)
    if keys & SPEC_KEYS:
        return "spec"
    if "object" in keys:
        return "scenario"
    if keys & GAINS_KEYS:
        return "gains"
    raise validation.InputError(
        f"top level: cannot tell the kind from the keys {validation.show(sorted(keys))}; "
        f"pass --kind ({'|'.join(KINDS)})"
    )


def check_file(path, kind: str | None = None) -> None:
    """Validate ``path`` as ``kind`` (None: :func:`kind_of`); raises ``InputError`` naming the field."""
    kind = kind or kind_of(path)
    if kind == "scenario":
        load_scenario(path)
    elif kind == "gains":
        schedule.load_controller(path)
    elif kind == "spec":
        from mjx_push.tuning import spec  # noqa: PLC0415 - the tuner's modules load only for a spec

        spec.load_spec(path)
    else:
        raise validation.InputError(f"--kind: {kind!r} is not one of {list(KINDS)}")


def _message(e: Exception, path: str) -> str:
    msg = str(e).replace("\n", " ")
    for prefix in (f"{path}: ", f"scenario file {path}: ", f"gains file {path}: ", f"spec file {path}: "):
        if msg.startswith(prefix):
            msg = msg[len(prefix) :]
    return validation.show(msg) if len(msg) > 500 else msg


def main(argv=None) -> int:
    p = argparse.ArgumentParser(
        prog="mjx-push check",
        description="validate scenario, gains and tuning spec "
        "files without simulating: one line per file, exit 2 if any is invalid",
    )
    p.add_argument("files", nargs="+", metavar="FILE")
    p.add_argument("--kind", choices=KINDS, default=None, help="the files' kind (default: told from the keys)")
    args = p.parse_args(sys.argv[1:] if argv is None else argv)
    quiet.import_mjx()
    bad = 0
    for f in args.files:
        try:
            check_file(f, args.kind)
            print(f"{f}: ok")
        except (ValueError, OSError, RecursionError, MemoryError) as e:
            bad += 1
            print(f"{f}: error: {_message(e, f)}")
    return 2 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
