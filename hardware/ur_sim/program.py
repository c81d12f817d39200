"""What the simulated controller runs: the :class:`Program` interface and its runtime errors.

A program (ur_rtde's emulated control script, or the URScript subset) is
stepped once per control cycle under the controller's lock; a statement that
cannot run raises :class:`ScriptRuntimeError` and ends the program, as a
URScript runtime error does.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .controller import UrController

#: Longest error text kept or logged: a message may quote a whole malformed statement.
MAX_ERROR_CHARS = 300


class ScriptRuntimeError(Exception):
    """A program statement that cannot run (a register address out of range, ...): the program ends with it."""


def describe_error(exc: BaseException) -> str:
    """The message of a :class:`ScriptRuntimeError`, ``Type: message`` of anything else, cut to
    :data:`MAX_ERROR_CHARS`."""
    text = str(exc) if isinstance(exc, ScriptRuntimeError) else f"{type(exc).__name__}: {exc}"
    return text if len(text) <= MAX_ERROR_CHARS else text[: MAX_ERROR_CHARS - 3] + "..."


#: A blocking statement's poll: called once per cycle, True once it has finished.
Waiter = Callable[[], bool]


class Program:
    """A running URScript program; ``step`` returns False once the program has ended."""

    name = "<unnamed>"

    def start(self, ctrl: UrController) -> None:
        """Called once, under the lock, when the program starts playing."""

    def step(self, ctrl: UrController, dt: float) -> bool:
        raise NotImplementedError
