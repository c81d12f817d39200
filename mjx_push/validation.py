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
import re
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


def as_tuple(v: Any) -> Any:
    """A YAML list as a tuple (the form frozen configs hold); anything else as it is."""
    return tuple(v) if isinstance(v, list) else v


#: A finite number representable in float32 (ints accepted; bools, strings and None are not).
F32 = Annotated[float, AfterValidator(_float32)]
#: A sequence of them, given as a YAML list.
Vec = Annotated[tuple[F32, ...], BeforeValidator(as_tuple)]
Vec6 = Annotated[tuple[F32, F32, F32, F32, F32, F32], BeforeValidator(as_tuple)]
Seed = Annotated[int, Field(ge=0, le=SEED_MAX)]


def seq(item) -> Any:
    """A tuple of ``item`` given as a YAML list."""
    return Annotated[tuple[item, ...], BeforeValidator(as_tuple)]


class Strict(BaseModel):
    """Base of every config model: exact types, finite numbers, no unknown keys, immutable and hashable."""

    model_config = ConfigDict(strict=True, frozen=True, extra="forbid", allow_inf_nan=False, hide_input_in_errors=True)


_WRAPPERS = ("function-after", "function-before", "function-wrap")


def _clean_loc(loc) -> tuple:
    return tuple(p for p in loc if p not in _WRAPPERS and not str(p).startswith(("tagged-union", "union[")))


def _where(prefix: str, loc) -> str:
    out = prefix
    for part in _clean_loc(loc):
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out = f"{out}.{part}" if out else str(part)
    return out or "input"


def _submodel(model, loc):
    """The model class (or None) whose field ``loc`` names, walking nested models and sequences."""
    field = None
    for part in _clean_loc(loc):
        if isinstance(part, int) or model is None:
            continue
        field = model.model_fields.get(part) if hasattr(model, "model_fields") else None
        if field is None:
            return None, None
        ann = field.annotation
        nxt = None
        for t in (ann, *getattr(ann, "__args__", ())):
            if isinstance(t, type) and issubclass(t, BaseModel):
                nxt = t
        model = nxt
    return model, field


def _bounds(field) -> tuple:
    lo = hi = None
    lo_open = hi_open = False
    for m in getattr(field, "metadata", ()):
        for name, attr, is_lo, is_open in (
            ("Ge", "ge", True, False),
            ("Gt", "gt", True, True),
            ("Le", "le", False, False),
            ("Lt", "lt", False, True),
        ):
            if type(m).__name__ == name:
                if is_lo:
                    lo, lo_open = getattr(m, attr), is_open
                else:
                    hi, hi_open = getattr(m, attr), is_open
    return lo, lo_open, hi, hi_open


def _num(x) -> str:
    return str(x) if isinstance(x, int) else f"{x:g}"


def _range_text(field, fallback: str) -> str:
    lo, lo_open, hi, hi_open = _bounds(field)
    if lo is not None and hi is not None:
        return f"must be in {'(' if lo_open else '['}{_num(lo)}, {_num(hi)}{')' if hi_open else ']'}"
    return fallback


def _choices(expected: str) -> list:
    quoted = re.findall(r"'((?:[^'\\]|\\.)*)'", expected)
    return quoted or [int(x) for x in re.findall(r"-?\d+", expected)]


def _message(err: dict, field) -> str:
    kind, ctx, value = err["type"], err.get("ctx") or {}, err.get("input")
    got = f"got {show(value)}"
    if kind == "literal_error":
        return f"{show(value)} is not one of {_choices(str(ctx.get('expected', '')))}"
    if kind in ("greater_than_equal", "greater_than", "less_than_equal", "less_than"):
        op = {"greater_than_equal": ">=", "greater_than": ">", "less_than_equal": "<=", "less_than": "<"}[kind]
        bound = next(iter(ctx.values()), "")
        return f"{_range_text(field, f'must be {op} {_num(bound)}')}, {got}"
    if kind in ("float_type", "float_parsing"):
        return f"expected a number, {got}"
    if kind in ("int_type", "int_parsing", "int_from_float"):
        return f"expected an integer, {got}"
    if kind == "finite_number":
        return f"must be a finite number, {got}"
    if kind in ("bool_type", "bool_parsing"):
        return f"expected true or false, {got}"
    if kind in ("string_type",):
        return f"expected a string, {got}"
    if kind in ("tuple_type", "list_type"):
        return f"expected a list, {got}"
    if kind in ("dict_type", "model_type", "model_attributes_type"):
        return f"expected a mapping, {got}"
    if kind == "too_short":
        n = ctx.get("min_length", 1)
        return "must not be empty" if n == 1 else f"needs at least {n} items, {got}"
    if kind == "string_too_long":
        return f"at most {ctx.get('max_length')} characters, {got}"
    if kind == "too_long":
        return f"at most {ctx.get('max_length')} items, {got}"
    if kind == "string_pattern_mismatch":
        return f"must match {ctx.get('pattern')}, {got}"
    msg = err["msg"].removeprefix("Value error, ").removeprefix("Assertion failed, ")
    if kind == "value_error" and (isinstance(value, (dict, list, tuple)) or str(value) in msg):
        return msg
    return f"{msg} ({got})"


def describe(e: ValidationError, prefix: str = "", model=None, root: str = "input") -> str:
    """The first of pydantic's errors as ``FIELD: message``, in this project's words (ranges, allowed values and
    unknown keys named); ``model``: the validated class, for the allowed keys and a field's whole range;
    ``root``: what an unknown top-level key is reported under."""
    errors = e.errors(include_url=False)
    err = errors[0]
    loc = _clean_loc(err["loc"])
    if err["type"] == "extra_forbidden":
        parent = loc[:-1]
        extra = sorted(
            str(x["loc"][-1]) for x in errors if x["type"] == "extra_forbidden" and _clean_loc(x["loc"])[:-1] == parent
        )
        sub, _ = _submodel(model, parent) if parent else (model, None)
        allowed = f"; allowed: {sorted(sub.model_fields)}" if sub is not None and hasattr(sub, "model_fields") else ""
        return f"{_where(prefix, parent) if parent or prefix else root}: unknown key(s) {extra}{allowed}"
    where = _where(prefix, loc)
    if err["type"] == "missing" and loc and isinstance(loc[-1], int):
        return f"{_where(prefix, loc[:-1])}: too few items (item {loc[-1]} is missing)"
    if err["type"] == "missing":
        return f"{where}: required"
    if not loc and err["type"] == "value_error":  # a check across fields names its own fields
        msg = err["msg"].removeprefix("Value error, ")
        return f"{prefix}.{msg}" if prefix else msg
    sub, field = _submodel(model, loc)
    msg = _message(err, field)
    head = re.match(r"^(\w+): ", msg)
    if err["type"] == "value_error" and head and sub is not None and head.group(1) in sub.model_fields:
        return f"{where}.{msg}"  # a check across the fields of a nested model names one of them
    return f"{where}: {msg}"


def validate(model: type[BaseModel], data: Any, prefix: str = "", error: type[Exception] = InputError):
    """``model`` validated from ``data`` (a mapping); a bad field raises ``error`` naming it."""
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise error(f"{prefix or 'input'}: expected a mapping, got {show(data)}")
    try:
        return model.model_validate(data)
    except ValidationError as e:
        raise error(describe(e, prefix, model)) from None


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
    for ev in yaml.parse(text, Loader=_Loader):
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


class _Loader(yaml.SafeLoader):
    """PyYAML's safe loader reading floats as YAML 1.2 does: ``1e5`` and ``-2E-3`` are numbers, not strings."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(
        r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?|[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
    |\.[0-9_]+(?:[eE][-+][0-9]+)?|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$""",
        re.X,
    ),
    list("-+0123456789."),
)


def parse_yaml(text: str):
    """Parsed YAML with bounded depth and alias expansion and string keys; ``ValueError`` says what is wrong."""
    _check_events(text)
    node = yaml.compose(text, Loader=_Loader)
    if node is None:
        return None
    if _expanded_size(node, {}) > MAX_NODES:
        raise ValueError(f"expands to more than {MAX_NODES} values (nested aliases?)")
    loader = _Loader("")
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
