"""Errors fomc raises for mistakes in what it was given (as opposed to bugs)."""

from __future__ import annotations

import math
import os
import reprlib

#: The longest ``given`` (and field) a message shows, in characters; longer ones are cut with "...".
MAX_SHOWN = 80
#: A given text (a path, a name) is shown longer: a path cut at 80 characters may hide the very
#: part the user has to fix.
MAX_SHOWN_TEXT = 240


class _ShortRepr(reprlib.Repr):
    """reprlib with a few items per container and no repr of a huge integer: ``repr`` of an
    integer of more than 4300 digits raises (Python's guard against quadratic conversions), and
    one of 400 digits is no help to a reader."""

    def __init__(self) -> None:
        super().__init__()
        self.maxlevel = 3
        self.maxlist = self.maxtuple = self.maxdict = self.maxset = 4
        self.maxstring = MAX_SHOWN
        self.maxother = MAX_SHOWN

    def repr_int(self, value: int, level: int) -> str:
        if value.bit_length() > 64:
            digits = int(value.bit_length() * math.log10(2)) + 1
            return f"<an integer of about {digits} digits>"
        return repr(value)

    def repr_bool(self, value: bool, level: int) -> str:
        return repr(value)


_short = _ShortRepr()


def shown(value: object, limit: int = MAX_SHOWN) -> str:
    """``repr(value)`` for a message: at most ``limit`` characters, a few items per container,
    never raising (deep nesting, huge integers and odd objects included)."""
    if isinstance(value, (str, os.PathLike)):
        value, limit = str(value), max(limit, MAX_SHOWN_TEXT)
        text = repr(value)
        return text if len(text) <= limit else text[: limit - 3] + "..."
    try:
        text = _short.repr(value)
    except Exception:  # an object whose repr fails must not turn a user error into a crash
        text = f"<a {type(value).__name__}>"
    if len(text) > limit:
        text = text[: limit - 3] + "..."
    return text


class FomcInputError(ValueError):
    """Bad input from the user: names the argument (or dotted field) and what is allowed.

    The command line prints the message on one line and exits with status 2, without a traceback.
    The message shows ``given`` cut to :data:`MAX_SHOWN` characters; ``given`` itself is kept.
    """

    def __init__(self, field: str, given: object, allowed: str) -> None:
        if not field.isprintable():  # a key read from a file may hold a newline: keep one line
            field = repr(field)
        if len(field) > 2 * MAX_SHOWN:
            field = field[: 2 * MAX_SHOWN - 3] + "..."
        self.field = field
        self.given = given
        self.allowed = allowed
        super().__init__(f"{field}: got {shown(given)}; allowed: {allowed}")
