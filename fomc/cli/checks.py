"""Checks of command-line values, shared by ``fomc simulate``, ``upo``, ``chaos``, ``example`` and
``bench``: every value is checked (and the output folder claimed) before the engine starts, so a
refused argument costs no kernel compile and writes nothing.

A refusal is a :class:`~fomc.errors.FomcInputError` naming the option (``--t-end``, ``--set
adaptive.mu``) and its allowed range; the bounds are a study's (:mod:`fomc.study.config`), where a
study has the same setting.
"""

from __future__ import annotations

import argparse
import math
import re
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from typing import Any

from fomc.errors import FomcInputError, shown


class UsageError(Exception):
    """argparse refused the command line (an unknown option, a missing value, a word where a
    number belongs): its message, one line, as ``OPTION: what is wrong``."""


class Parser(argparse.ArgumentParser):
    """An ArgumentParser that raises :class:`UsageError` instead of printing the usage and
    exiting: :func:`fomc.cli.main` prints one ``fomc: error:`` line and returns 2."""

    def error(self, message: str):  # noqa: D102 (argparse's hook)
        message = re.sub(r"^argument ([^:]+): ", r"\1: ", message)
        raise UsageError(" ".join(message.split()))


def real(text: str) -> float:
    """argparse ``type`` of a number option: any float syntax (the range is checked later, with
    the option's own bounds)."""
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"got {shown(text)}; allowed: a number") from None


def whole(text: str) -> int:
    """argparse ``type`` of an integer option (``12``, not ``12.0`` or ``1e3``)."""
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"got {shown(text)}; allowed: an integer") from None


def number(option: str, value: float, *, low: float = -math.inf, high: float = math.inf,
           low_open: bool = False) -> float:  # fmt: skip
    """``value`` if it is a finite number in [low, high] ((low, high] with ``low_open``); -0.0
    is 0.0. Else a FomcInputError naming ``option`` and the range."""
    below = value <= low if low_open else value < low
    if not (math.isfinite(value) and not below and value <= high):
        bracket = "(" if low_open else "["
        if math.isinf(high):
            allowed = f"a number {'>' if low_open else '>='} {low:g}"
        else:
            allowed = f"a number in {bracket}{low:g}, {high:g}]"
        raise FomcInputError(option, value, allowed)
    return value + 0.0


def integer(option: str, value: int, low: int, high: int) -> int:
    """``value`` if ``low <= value <= high``, else a FomcInputError naming ``option``."""
    if not low <= value <= high:
        raise FomcInputError(option, value, f"an integer in [{low}, {high:.8g}]")
    return value


@contextmanager
def named_as_options(options: Mapping[str, str]) -> Iterator[None]:
    """Re-raise a library's FomcInputError under the option that set the field: ``{"t_end":
    "--t-end", "constants": "--set constants"}`` turns ``t_end`` into ``--t-end`` and
    ``constants.omega`` into ``--set constants.omega`` (a field named exactly wins over its
    head; an argument named in backquotes in the allowed text, `force`, becomes its option too).
    Errors of other fields, and every error about a file or folder (a
    :class:`~fomc.io.files.StoreError`, whose field is its path), pass unchanged."""
    from fomc.io.files import StoreError

    try:
        yield
    except StoreError:
        raise
    except FomcInputError as error:
        head, dot, rest = error.field.partition(".")
        allowed = error.allowed
        for name, option in options.items():  # a remedy's `argument` is the option here
            allowed = allowed.replace(f"`{name}`", option)
        if error.field in options:
            field = options[error.field]
        elif head in options:
            field = options[head] + dot + rest
        elif allowed != error.allowed:
            field = error.field
        else:
            raise
        raise FomcInputError(field, error.given, allowed) from None


def finite_values(option: str, text: str, count: int, bound: float) -> tuple[float, ...]:
    """``"0.1,0.2"`` as ``count`` finite numbers of magnitude <= ``bound``."""
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != count or not all(math.isfinite(v) and abs(v) <= bound for v in values):
        raise FomcInputError(option, text, f"{count} comma-separated numbers of magnitude <= "
                             f"{bound:g}")  # fmt: skip
    return tuple(v + 0.0 for v in values)


def lookup(option: str, find: Any, name: str):
    """``find(name)`` (a registry lookup: a plant, a scenario, a controller class), with its
    error naming ``option``."""
    try:
        return find(name)
    except FomcInputError as error:
        raise FomcInputError(option, error.given, error.allowed) from None
