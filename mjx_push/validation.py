"""One validation layer for every input: strict pydantic models, their error messages, and a bounded YAML reader.

Each config type declares its fields once, with their types, defaults and ranges, on a :class:`Strict` model:
numbers must be finite and representable in float32 (the simulator's precision), no quoted numbers or bools
stand in for numbers, no unknown keys. :func:`validate` turns pydantic's errors into one line naming the field,
what is wrong and the value (shown truncated). :func:`read_yaml` reads a file with bounded size, nesting and
alias expansion, string keys only, so no input file can hang or exhaust memory.
"""

from __future__ import annotations

import errno
import math
import reprlib
from pathlib import Path
from typing import Annotated, Any

import yaml
from pydantic import AfterValidator, BaseModel, BeforeValidator, ConfigDict, Field, ValidationError

#: The largest finite float32.
FLOAT32_MAX = 3.4028234663852886e38
#: Bounds on what an input file may hold.
MAX_FILE_BYTES = 1 << 20
MAX_DEPTH = 32
MAX_NODES = 100_000
#: A seed is drawn into NumPy's and JAX's generators: 32 bits.
SEED_MAX = 2**32 - 1

_SHOW = reprlib.Repr()
_SHOW.maxlevel, _SHOW.maxtuple, _SHOW.maxlist, _SHOW.maxdict = 2, 4, 4, 4
_SHOW.maxstring, _SHOW.maxother, _SHOW.maxlong = 40, 40, 40


class InputError(ValueError):
    """An input (file, mapping, option) is invalid; the message names the field and what is allowed."""


def show(value: Any) -> str:
    """``value`` for an error message: a bounded repr, however large or nested the value."""
    return _SHOW.repr(value)


def _float32(x: float) -> float:
    if abs(x) > FLOAT32_MAX:
        raise ValueError(f"must be within float32's range (|x| <= {FLOAT32_MAX:.4g})")
    return x


def _as_tuple(v: Any) -> Any:
    return tuple(v) if isinstance(v, list) else v


#: A finite number representable in float32 (ints accepted; bools, strings and None are not).
F32 = Annotated[float, AfterValidator(_float32)]
#: A sequence of them, given as a YAML list.
Vec = Annotated[tuple[F32, ...], BeforeValidator(_as_tuple)]
Vec6 = Annotated[tuple[F32, F32, F32, F32, F32, F32], BeforeValidator(_as_tuple)]
Seed = Annotated[int, Field(ge=0, le=SEED_MAX)]


def seq(item) -> Any:
    """A tuple of ``item`` given as a YAML list."""
    return Annotated[tuple[item, ...], BeforeValidator(_as_tuple)]


class Strict(BaseModel):
    """Base of every config model: exact types, finite numbers, no unknown keys, immutable and hashable."""

    model_config = ConfigDict(strict=True, frozen=True, extra="forbid", allow_inf_nan=False,
                              hide_input_in_errors=True)


def _where(prefix: str, loc) -> str:
    out = prefix
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif part in ("function-after", "function-before", "function-wrap") or str(part).startswith("tagged-union"):
            continue
        else:
            out = f"{out}.{part}" if out else str(part)
    return out or "input"


def describe(e: ValidationError, prefix: str = "") -> str:
    """The first of pydantic's errors as ``FIELD: message (got VALUE)``."""
    err = e.errors(include_url=False, include_context=False)[0]
    where = _where(prefix, err["loc"])
    msg = err["msg"]
    if msg.startswith("Value error, "):
        msg = msg[len("Value error, "):]
    if err["type"] == "extra_forbidden":
        return f"{where}: unknown key"
    if err["type"] == "missing":
        return f"{where}: required"
    if not err["loc"] and err["type"] == "value_error":  # a check across fields names its own fields
        return f"{prefix}.{msg}" if prefix else msg
    return f"{where}: {msg} (got {show(err.get('input'))})"


def validate(model: type[BaseModel], data: Any, prefix: str = "", error: type[Exception] = InputError):
    """``model`` validated from ``data`` (a mapping); a bad field raises ``error`` naming it."""
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise error(f"{prefix or 'input'}: expected a mapping, got {show(data)}")
    try:
        return model.model_validate(data)
    except ValidationError as e:
        raise error(describe(e, prefix)) from None


def field_names(model: type[BaseModel]) -> list[str]:
    return list(model.model_fields)


# --- files --------------------------------------------------------------------------------------------------


def read_text(path, error: type[Exception], what: str, max_bytes: int = MAX_FILE_BYTES) -> str:
    """The UTF-8 text of ``path``; a missing, unreadable, oversized or binary file raises ``error`` naming it."""
    path = Path(path)
    try:
        if path.is_dir():
            raise error(f"{what} {path}: is a folder, not a file")
        size = path.stat().st_size
        if size > max_bytes:
            raise error(f"{what} {path}: {size} bytes, more than the {max_bytes} an input file may have")
        raw = path.read_bytes()
    except FileNotFoundError:
        raise error(f"{what} not found: {path}") from None
    except PermissionError:
        raise error(f"{what} {path}: not readable (permission denied)") from None
    except OSError as e:
        why = "name too long" if e.errno == errno.ENAMETOOLONG else (e.strerror or type(e).__name__)
        raise error(f"{what} {show(str(path))}: cannot be read ({why})") from None
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        raise error(f"{what} {path}: not UTF-8 text (a binary file?)") from None


def _check_events(text: str) -> None:
    """Nesting depth from the event stream (iterative, so a deep document cannot exhaust the stack)."""
    depth = 0
    for ev in yaml.parse(text, Loader=yaml.SafeLoader):
        if isinstance(ev, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
            depth += 1
            if depth > MAX_DEPTH:
                mark = ev.start_mark
                raise ValueError(f"nested deeper than {MAX_DEPTH} levels (line {mark.line + 1})")
        elif isinstance(ev, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
            depth -= 1


def _expanded_size(node, memo: dict) -> int:
    """Values ``node`` expands to with every alias followed (memoised: linear in the document's size)."""
    got = memo.get(id(node))
    if got is not None:
        return got
    if isinstance(node, yaml.MappingNode):
        n = 1 + sum(_expanded_size(k, memo) + _expanded_size(v, memo) for k, v in node.value)
    elif isinstance(node, yaml.SequenceNode):
        n = 1 + sum(_expanded_size(v, memo) for v in node.value)
    else:
        n = 1
    memo[id(node)] = min(n, MAX_NODES + 1)
    return memo[id(node)]


def _check_keys(data, where: str = "") -> None:
    if isinstance(data, dict):
        for k, v in data.items():
            if not isinstance(k, str):
                raise ValueError(f"{where or 'top level'}: key {show(k)} is not a string (keys are field names)")
            _check_keys(v, f"{where}.{k}" if where else k)
    elif isinstance(data, list):
        for i, v in enumerate(data):
            _check_keys(v, f"{where}[{i}]")


def _reject_non_finite_floats(data, where: str = "") -> None:
    if isinstance(data, float) and not math.isfinite(data):
        raise ValueError(f"{where or 'value'}: {data!r} is not a finite number")
    if isinstance(data, dict):
        for k, v in data.items():
            _reject_non_finite_floats(v, f"{where}.{k}" if where else str(k))
    elif isinstance(data, list):
        for i, v in enumerate(data):
            _reject_non_finite_floats(v, f"{where}[{i}]")


def parse_yaml(text: str):
    """Parsed YAML with bounded depth and alias expansion and string keys; ``ValueError`` says what is wrong."""
    _check_events(text)
    node = yaml.compose(text, Loader=yaml.SafeLoader)
    if node is None:
        return None
    if _expanded_size(node, {}) > MAX_NODES:
        raise ValueError(f"expands to more than {MAX_NODES} values (nested aliases?)")
    loader = yaml.SafeLoader("")
    try:
        data = loader.construct_document(node)
    finally:
        loader.dispose()
    _check_keys(data)
    _reject_non_finite_floats(data)
    return data


def read_yaml(path, error: type[Exception], what: str, missing: type[Exception] | None = None):
    """The contents of the YAML file ``path``, read within the bounds above.

    A missing file raises ``missing`` (default ``error``) as "``what`` not found: PATH"; anything else wrong
    (unreadable, a folder, too large, binary, malformed, too deep, too many aliases, a non-string key, a value
    Python cannot hold) raises ``error`` naming the file.
    """
    path = Path(path)
    if missing is not None and not path.exists():
        raise missing(f"{what} not found: {path}")
    text = read_text(path, error, what)
    try:
        return parse_yaml(text)
    except yaml.YAMLError as e:
        raise error(f"{path}: not valid YAML: {show(str(e))}") from None
    except (ValueError, OverflowError, RecursionError, TypeError) as e:
        raise error(f"{path}: {e}") from None
