"""The URScript subset the simulated controller runs for programs other than ur_rtde's control script.

``ScriptProgram`` runs the plain top-level statements of a program (register
writes, movel/movej, stopl/stopj, sleep, set_tcp, textmsg); control flow,
threads and other built-ins are skipped and logged.
"""

from __future__ import annotations

import ast
import math
import operator
import re
from typing import Optional

from .controller import Program, UrController, Waiter

DEFAULT_STOP_DECELERATION = 10.0

_BINOPS = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul, ast.Div: operator.truediv}


class _Evaluator:
    """Evaluates URScript literals and arithmetic (numbers, lists, p[...] poses, register reads)."""

    def __init__(self, ctrl: UrController):
        self.ctrl = ctrl

    def __call__(self, text: str):
        text = re.sub(r"\bp\[", "[", text.strip())
        return self._eval(ast.parse(text, mode="eval").body)

    def _eval(self, node):
        if isinstance(node, ast.Constant) and isinstance(node.value, (int, float, bool)):
            return node.value
        if isinstance(node, ast.List):
            return [self._eval(e) for e in node.elts]
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
            value = self._eval(node.operand)
            return -value if isinstance(node.op, ast.USub) else value
        if isinstance(node, ast.BinOp) and type(node.op) in _BINOPS:
            return _BINOPS[type(node.op)](self._eval(node.left), self._eval(node.right))
        if isinstance(node, ast.Name) and node.id == "pi":
            return math.pi
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and len(node.args) == 1:
            index = int(self._eval(node.args[0]))
            reads = {
                "read_output_integer_register": self.ctrl.output_int,
                "read_output_float_register": self.ctrl.output_double,
                "read_input_integer_register": self.ctrl.input_int,
                "read_input_float_register": self.ctrl.input_double,
            }
            if node.func.id in reads:
                return reads[node.func.id][index]
        raise ValueError("unsupported expression")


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
        self._waiter: Optional[Waiter] = None

    def step(self, ctrl: UrController, dt: float) -> bool:
        if self._waiter is not None:
            if not self._waiter():
                return True
            self._waiter = None
        while self._index < len(self.statements):
            statement = self.statements[self._index]
            self._index += 1
            try:
                self._waiter = execute_statement(ctrl, statement, dt)
            except (ValueError, SyntaxError, TypeError, IndexError, ZeroDivisionError):
                ctrl.log(f"{self.name}: skipped unsupported statement {statement!r}")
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


def execute_statement(ctrl: UrController, statement: str, dt: float = 0.0) -> Optional[Waiter]:
    """Run one URScript statement on the controller; returns a waiter for blocking ones."""
    evaluate = _Evaluator(ctrl)
    match = _CALL_RE.match(statement)
    if not match:
        raise ValueError("not a call")
    fn, arg_text = match.groups()
    args, kwargs = _split_args(arg_text)
    arm = ctrl.arm
    if fn == "write_output_integer_register":
        ctrl.output_int[int(evaluate(args[0]))] = int(evaluate(args[1]))
    elif fn == "write_output_float_register":
        ctrl.output_double[int(evaluate(args[0]))] = float(evaluate(args[1]))
    elif fn == "write_output_boolean_register":
        index = int(evaluate(args[0]))
        value = args[1].strip() == "True" or bool(evaluate(args[1]))
        ctrl.output_bits = ctrl.output_bits | (1 << index) if value else ctrl.output_bits & ~(1 << index)
    elif fn in ("movel", "movej", "movep"):
        target = evaluate(args[0])
        accel = float(evaluate(kwargs.get("a", args[1] if len(args) > 1 else "1.2")))
        speed = float(evaluate(kwargs.get("v", args[2] if len(args) > 2 else "0.25")))
        is_pose = args[0].strip().startswith("p[")
        if fn == "movej":
            q = target if not is_pose else arm.inverse_kinematics(target)
            if q is None:
                raise ValueError("no inverse kinematics solution")
            arm.move_joint(q, speed, accel)
        else:
            arm.move_linear(target if is_pose else arm.forward_kinematics(target), speed, accel)
        return lambda: not arm.is_moving()
    elif fn in ("stopl", "stopj"):
        arm.stop(float(evaluate(args[0])) if args else DEFAULT_STOP_DECELERATION)
        return lambda: not arm.is_moving()
    elif fn == "sleep":
        remaining = [float(evaluate(args[0]))]

        def sleeping() -> bool:
            remaining[0] -= ctrl.period
            return remaining[0] <= 0.0

        return sleeping
    elif fn == "set_tcp":
        arm.set_tcp(evaluate(args[0]))
    elif fn == "textmsg":
        ctrl.log(arg_text)
    elif fn == "protective_stop":
        ctrl.trigger_protective_stop("protective_stop() called by the program")
    elif fn in ("sync", "set_payload", "set_gravity", "popup"):
        pass
    else:
        raise ValueError(f"unsupported function {fn}")
    return None
