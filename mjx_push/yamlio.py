"""Reading YAML input files with errors that name the file: one helper for scenarios, specs and configs."""

from __future__ import annotations

from pathlib import Path

import yaml


def read_yaml(path, error: type[Exception], what: str, missing: type[Exception] | None = None):
    """The parsed contents of the YAML file ``path``.

    A missing file raises ``missing`` (default ``error``) as "``what`` not found:
    PATH"; malformed YAML raises ``error`` as "PATH: not valid YAML: ...".
    """
    path = Path(path)
    if not path.is_file():
        raise (missing or error)(f"{what} not found: {path}")
    try:
        return yaml.safe_load(path.read_text())
    except yaml.YAMLError as e:
        raise error(f"{path}: not valid YAML: {e}") from None
