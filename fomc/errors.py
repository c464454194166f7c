"""Errors fomc raises for mistakes in what it was given (as opposed to bugs)."""

from __future__ import annotations


class FomcInputError(ValueError):
    """Bad input from the user: names the argument (or dotted field) and what is allowed.

    The command line prints the message on one line and exits with status 2, without a traceback.
    """

    def __init__(self, field: str, given: object, allowed: str) -> None:
        if not field.isprintable():  # a key read from a file may hold a newline: keep one line
            field = repr(field)
        self.field = field
        self.given = given
        self.allowed = allowed
        super().__init__(f"{field}: got {given!r}; allowed: {allowed}")
