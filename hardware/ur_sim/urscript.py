"""The URScript subset the simulated controller runs for programs other than ur_rtde's control script.

``ScriptProgram`` runs the plain top-level statements of a program (register
writes, movel/movej, stopl/stopj, sleep, set_tcp, textmsg); control flow,
threads and other built-ins are skipped and logged (``UnsupportedStatement``).
A supported statement that cannot run (a register address outside the real
controller's range, an integer outside int32, a non-finite number, a division
by zero, an expression too long or too deep) raises ``ScriptRuntimeError``,
which ends the program with a runtime error as on a real controller.
"""

from __future__ import annotations

import ast
import math
import operator
import re
from collections.abc import Callable
from typing import NamedTuple

from .controller import UrController
from .program import Program, ScriptRuntimeError, Waiter

DEFAULT_STOP_DECELERATION = 10.0
#: Register counts of a PolyScope 5 (e-Series) controller, whose URScript manual gives the addresses
#: 0-47 for integer and float registers and 0-127 for boolean ones (older CB3 manuals: 0-23 and 0-63;
#: ur_rtde 1.6.5's upper-range registers need the larger ranges).
N_INT_REGISTERS = 48
N_FLOAT_REGISTERS = 48
N_BOOL_REGISTERS = 128
INT32_MIN, INT32_MAX = -(2**31), 2**31 - 1
#: Longest expression (characters) and deepest nesting the evaluator accepts; far above any plain
#: statement ur_rtde sends, far below what would exhaust memory or the Python stack.
MAX_EXPRESSION_CHARS = 4096
MAX_EXPRESSION_DEPTH = 100


class UnsupportedStatement(ValueError):
    """Syntax or a function outside the emulated subset: the statement is skipped and logged."""


_BINOPS = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul, ast.Div: operator.truediv}


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def register_address(fn: str, value, count: int) -> int:
    """``value`` as a register address of ``fn``, refused unless an integer in ``[0, count)``."""
    if isinstance(value, float) and value.is_integer():
        value = int(value)
    if not isinstance(value, int) or isinstance(value, bool) or not 0 <= value < count:
        raise ScriptRuntimeError(f"{fn}: register address {_short(value)} is outside 0-{count - 1}")
    return value


def int32_value(fn: str, value) -> int:
    """``value`` as an integer register value of ``fn``: an integer (or integral float) in int32."""
    if isinstance(value, float) and value.is_integer():
        value = int(value)
    if not isinstance(value, int) or isinstance(value, bool) or not INT32_MIN <= value <= INT32_MAX:
        raise ScriptRuntimeError(f"{fn}: value {_short(value)} is not an integer in [{INT32_MIN}, {INT32_MAX}]")
    return value


def finite_number(fn: str, what: str, value, positive: bool = False) -> float:
    """``value`` as a finite float (``> 0`` with ``positive``), else a :class:`ScriptRuntimeError`."""
    if not _is_number(value) or not math.isfinite(value) or (positive and not value > 0):
        need = "a finite number > 0" if positive else "a finite number"
        raise ScriptRuntimeError(f"{fn}: {what} must be {need}, got {_short(value)}")
    return float(value)


def number_list(fn: str, what: str, value, n: int = 6) -> list[float]:
    """``value`` as a list of ``n`` finite floats (a pose or joint vector)."""
    if not isinstance(value, list) or len(value) != n:
        raise ScriptRuntimeError(f"{fn}: {what} must be a list of {n} numbers, got {_short(value)}")
    return [finite_number(fn, what, v) for v in value]


def _short(value) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


class _Evaluator:
    """Evaluates URScript literals and arithmetic (numbers, lists, p[...] poses, register reads)."""

    def __init__(self, ctrl: UrController):
        self.ctrl = ctrl

    def __call__(self, text: str):
        text = re.sub(r"\bp\[", "[", text.strip())
        if len(text) > MAX_EXPRESSION_CHARS:
            raise ScriptRuntimeError(f"expression of {len(text)} characters is longer than {MAX_EXPRESSION_CHARS}")
        try:
            tree = ast.parse(text, mode="eval")
        except SyntaxError:
            raise UnsupportedStatement("unsupported syntax") from None
        except (ValueError, RecursionError, MemoryError) as exc:
            raise ScriptRuntimeError(f"expression cannot be parsed: {type(exc).__name__}") from None
        return self._eval(tree.body, 0)

    def _eval(self, node, depth: int):
        if depth > MAX_EXPRESSION_DEPTH:
            raise ScriptRuntimeError(f"expression nested deeper than {MAX_EXPRESSION_DEPTH}")
        depth += 1
        if isinstance(node, ast.Constant) and isinstance(node.value, (int, float, bool)):
            return node.value
        if isinstance(node, ast.List):
            return [self._eval(e, depth) for e in node.elts]
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
            value = self._number(node.operand, depth)
            return -value if isinstance(node.op, ast.USub) else value
        if isinstance(node, ast.BinOp) and type(node.op) in _BINOPS:
            left, right = self._number(node.left, depth), self._number(node.right, depth)
            try:
                return _BINOPS[type(node.op)](left, right)
            except (ZeroDivisionError, OverflowError) as exc:
                raise ScriptRuntimeError(f"arithmetic error: {exc}") from None
        if isinstance(node, ast.Name) and node.id == "pi":
            return math.pi
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and len(node.args) == 1:
            reads = {
                "read_output_integer_register": self.ctrl.output_int,
                "read_output_float_register": self.ctrl.output_double,
                "read_input_integer_register": self.ctrl.input_int,
                "read_input_float_register": self.ctrl.input_double,
            }
            if node.func.id in reads:
                registers = reads[node.func.id]
                return registers[register_address(node.func.id, self._eval(node.args[0], depth), len(registers))]
        raise UnsupportedStatement("unsupported expression")

    def _number(self, node, depth: int):
        value = self._eval(node, depth)
        if not _is_number(value):
            raise ScriptRuntimeError(f"arithmetic needs numbers, got {_short(value)}")
        return value


_CALL_RE = re.compile(r"^(\w+)\((.*)\)$")


def _split_args(text: str) -> tuple[list[str], dict[str, str]]:
    """Split a call's argument text at top-level commas into positional and keyword parts."""
    parts, depth, current = [], 0, ""
    for ch in text:
        if ch in "([":
            depth += 1
        elif ch in ")]":
            depth -= 1
        if ch == "," and depth == 0:
            parts.append(current)
            current = ""
        else:
            current += ch
    if current.strip():
        parts.append(current)
    positional, keywords = [], {}
    for part in parts:
        match = re.match(r"^\s*(\w+)\s*=(?!=)(.*)$", part)
        if match:
            keywords[match.group(1)] = match.group(2)
        else:
            positional.append(part)
    return positional, keywords


class ScriptProgram(Program):
    """Runs the plain top-level statements of a URScript program, one per cycle or motion."""

    def __init__(self, name: str, body: list[str]):
        self.name = name
        self.statements = _top_level_statements(body)
        self._index = 0
        self._waiter: Waiter | None = None

    def step(self, ctrl: UrController, dt: float) -> bool:
        """Run statements until one blocks; a :class:`ScriptRuntimeError` ends the program (controller)."""
        if self._waiter is not None:
            if not self._waiter():
                return True
            self._waiter = None
        while self._index < len(self.statements):
            statement = self.statements[self._index]
            self._index += 1
            try:
                self._waiter = execute_statement(ctrl, statement, dt)
            except UnsupportedStatement:
                ctrl.log(f"{self.name}: skipped unsupported statement {_short(statement)}")
                continue
            if self._waiter is not None:
                return True
        return False


def _top_level_statements(body: list[str]) -> list[str]:
    """Statements of a program body outside nested blocks (def/thread/if/while/...)."""
    statements, depth = [], 0
    for raw in body:
        line = raw.split("#", 1)[0].strip()
        if not line or line.startswith("$"):
            continue
        if re.match(r"^(def|thread|if|while|for|sec)\b", line) and line.endswith(":"):
            depth += 1
            continue
        if line == "end":
            depth = max(0, depth - 1)
            continue
        if depth == 0:
            statements.append(line)
    return statements


def execute_statement(ctrl: UrController, statement: str, dt: float = 0.0) -> Waiter | None:
    """Run one URScript statement on the controller; returns a waiter for blocking ones.

    Raises :class:`UnsupportedStatement` for what the subset does not emulate and
    :class:`ScriptRuntimeError` (or another exception) for what a real controller
    would stop the program for.
    """
    match = _CALL_RE.match(statement)
    if not match:
        raise UnsupportedStatement("not a call")
    fn, arg_text = match.groups()
    handler = _STATEMENTS.get(fn)
    if handler is None:
        raise UnsupportedStatement(f"unsupported function {fn}")
    args, kwargs = _split_args(arg_text)
    return handler(ctrl, _Call(fn, arg_text, args, kwargs, _Evaluator(ctrl)))


class _Call(NamedTuple):
    """One parsed call statement: function name, raw argument text, split arguments, their evaluator."""

    fn: str
    text: str
    args: list[str]
    kwargs: dict[str, str]
    evaluate: _Evaluator

    def arg(self, i: int, keyword: str = "", default: str | None = None):
        """The value of positional argument ``i`` (or ``keyword=``, or ``default``); missing: runtime error."""
        if keyword in self.kwargs:
            return self.evaluate(self.kwargs[keyword])
        if i < len(self.args):
            return self.evaluate(self.args[i])
        if default is None:
            raise ScriptRuntimeError(f"{self.fn}: missing argument {i + 1}")
        return self.evaluate(default)


def _write_int(ctrl: UrController, call: _Call) -> None:
    address = register_address(call.fn, call.arg(0), N_INT_REGISTERS)
    ctrl.output_int[address] = int32_value(call.fn, call.arg(1))


def _write_float(ctrl: UrController, call: _Call) -> None:
    address = register_address(call.fn, call.arg(0), N_FLOAT_REGISTERS)
    ctrl.output_double[address] = finite_number(call.fn, "value", call.arg(1))


def _write_bool(ctrl: UrController, call: _Call) -> None:
    address = register_address(call.fn, call.arg(0), N_BOOL_REGISTERS)
    value = call.arg(1)
    if not isinstance(value, bool):
        raise ScriptRuntimeError(f"{call.fn}: value must be True or False, got {_short(value)}")
    ctrl.output_bits = ctrl.output_bits | (1 << address) if value else ctrl.output_bits & ~(1 << address)


def _move(ctrl: UrController, call: _Call) -> Waiter:
    fn, arm = call.fn, ctrl.arm
    target = number_list(fn, "target", call.arg(0))
    accel = finite_number(fn, "a", call.arg(1, "a", "1.2"), positive=True)
    speed = finite_number(fn, "v", call.arg(2, "v", "0.25"), positive=True)
    is_pose = call.args[0].strip().startswith("p[")
    if fn == "movej":
        q = target if not is_pose else arm.inverse_kinematics(target)
        if q is None:
            raise ScriptRuntimeError(f"{fn}: no inverse kinematics solution for {_short(target)}")
        arm.move_joint(q, speed, accel)
    else:
        arm.move_linear(target if is_pose else arm.forward_kinematics(target), speed, accel)
    return lambda: not arm.is_moving()


def _stop(ctrl: UrController, call: _Call) -> Waiter:
    ctrl.arm.stop(finite_number(call.fn, "a", call.arg(0, "a", str(DEFAULT_STOP_DECELERATION)), positive=True))
    return lambda: not ctrl.arm.is_moving()


def _sleep(ctrl: UrController, call: _Call) -> Waiter:
    remaining = [finite_number(call.fn, "time", call.arg(0))]
    if remaining[0] < 0:
        raise ScriptRuntimeError(f"{call.fn}: time must be >= 0, got {remaining[0]:g}")

    def sleeping() -> bool:
        remaining[0] -= ctrl.period
        return remaining[0] <= 0.0

    return sleeping


def _set_tcp(ctrl: UrController, call: _Call) -> None:
    ctrl.arm.set_tcp(number_list(call.fn, "pose", call.arg(0)))


def _textmsg(ctrl: UrController, call: _Call) -> None:
    ctrl.log(call.text)


def _protective_stop(ctrl: UrController, call: _Call) -> None:
    ctrl.trigger_protective_stop("protective_stop() called by the program")


def _ignored(ctrl: UrController, call: _Call) -> None:
    return None


_STATEMENTS: dict[str, Callable] = {
    "write_output_integer_register": _write_int,
    "write_output_float_register": _write_float,
    "write_output_boolean_register": _write_bool,
    "movel": _move,
    "movej": _move,
    "movep": _move,
    "stopl": _stop,
    "stopj": _stop,
    "sleep": _sleep,
    "set_tcp": _set_tcp,
    "textmsg": _textmsg,
    "protective_stop": _protective_stop,
    "sync": _ignored,
    "set_payload": _ignored,
    "set_gravity": _ignored,
    "popup": _ignored,
}
