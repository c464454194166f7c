"""Requirement and failure expressions, parsed without ``eval``.

Grammar (words are metric names of the model, ``diverged`` is a run that stopped)::

    expression := term ("or" term)*
    term       := factor ("and" factor)*
    factor     := "(" expression ")" | "diverged" | NAME OP NUMBER | NUMBER OP NAME
    OP         := ">" | ">=" | "<" | "<="

``steady_state_error > 0.1``, ``convergence_time > 20 or control_peak >= 5``,
``(state_peak > 2 and control_peak > 4) or diverged``.

Evaluated on a table of metrics it gives, per row, whether it holds (:meth:`Expression.holds`)
and a continuous *margin* (:meth:`Expression.margin`), positive where it holds and negative where
it does not, which subset simulation uses for its intermediate levels and the falsifier climbs:
``m > c`` has margin (m - c) / s, ``m < c`` (c - m) / s, s = |c| (1 where c = 0); ``and`` is the
smallest margin, ``or`` the largest. A run that stopped (status not OK) satisfies every
expression, with margin +inf: a diverged run is a failure, not a crash; a metric that is NaN in a
run that did not stop (a time that never came) counts as +infinity, as the reports read it.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np
import pandas as pd

from fomc.errors import FomcInputError

#: The longest expression read, in characters.
MAX_LENGTH = 1000
_TOKEN = re.compile(
    r"\s*(?:(?P<number>[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)|"
    r"(?P<op>>=|<=|>|<)|(?P<paren>[()])|(?P<word>[A-Za-z_][A-Za-z0-9_]*))"
)


@dataclass(frozen=True)
class Comparison:
    metric: str
    op: str
    threshold: float

    def text(self) -> str:
        return f"{self.metric} {self.op} {self.threshold:g}"


@dataclass(frozen=True)
class Node:
    kind: str  # "and", "or", "compare", "diverged"
    parts: tuple = ()
    comparison: Comparison | None = None


class Expression:
    """A parsed expression (:func:`parse`): ``text``, the metrics it reads (``metrics``)."""

    def __init__(self, text: str, root: Node) -> None:
        self.text = text
        self.root = root

    def __repr__(self) -> str:
        return f"<Expression {self.text!r}>"

    @property
    def metrics(self) -> list[str]:
        out: list[str] = []

        def walk(node: Node) -> None:
            if node.kind == "compare":
                out.append(node.comparison.metric)
            for part in node.parts:
                walk(part)

        walk(self.root)
        return list(dict.fromkeys(out))

    def margin(self, rows: pd.DataFrame) -> np.ndarray:
        """The margin of every row (see the module docstring): > 0 where the expression holds."""
        stopped = _stopped(rows)
        value = self._margin(self.root, rows)
        return np.where(stopped, math.inf, value)

    def holds(self, rows: pd.DataFrame) -> np.ndarray:
        """Whether the expression holds in each row (a stopped run: always)."""
        return _stopped(rows) | self._holds(self.root, rows)

    def _margin(self, node: Node, rows) -> np.ndarray:
        if node.kind == "diverged":
            return np.where(_stopped(rows), math.inf, -math.inf)
        if node.kind == "compare":
            c = node.comparison
            value = _values(rows, c.metric)
            scale = abs(c.threshold) or 1.0
            with np.errstate(invalid="ignore"):
                out = (value - c.threshold if c.op[0] == ">" else c.threshold - value) / scale
            return out
        parts = np.array([self._margin(part, rows) for part in node.parts])
        return parts.min(axis=0) if node.kind == "and" else parts.max(axis=0)

    def _holds(self, node: Node, rows) -> np.ndarray:
        if node.kind == "diverged":
            return _stopped(rows)
        if node.kind == "compare":
            c = node.comparison
            value = _values(rows, c.metric)
            return {
                ">": value > c.threshold,
                ">=": value >= c.threshold,
                "<": value < c.threshold,
                "<=": value <= c.threshold,
            }[c.op]
        parts = np.array([self._holds(part, rows) for part in node.parts])
        return parts.all(axis=0) if node.kind == "and" else parts.any(axis=0)


def _stopped(rows: pd.DataFrame) -> np.ndarray:
    if "status" not in rows:
        return np.zeros(len(rows), dtype=bool)
    return (rows["status"].astype(str) != "OK").to_numpy()


def _values(rows: pd.DataFrame, metric: str) -> np.ndarray:
    """A metric's values, NaN as +inf (a time that never came; a stopped run is handled apart)."""
    value = pd.to_numeric(rows[metric], errors="coerce").to_numpy(dtype=np.float64)
    return np.where(np.isnan(value), math.inf, value)


def parse(text, names, field: str = "failure") -> Expression:
    """``text`` as an :class:`Expression` over the metric ``names``; a mistake is one
    :class:`FomcInputError` naming ``field``, the place and what was expected."""
    allowed = (
        "comparisons 'METRIC > NUMBER' (>, >=, <, <=) joined by 'and' / 'or', with "
        "parentheses and 'diverged'"
    )
    if not isinstance(text, str) or not text.strip():
        raise FomcInputError(field, text, allowed)
    if len(text) > MAX_LENGTH:
        raise FomcInputError(field, f"{len(text)} characters", f"at most {MAX_LENGTH}")
    tokens = _tokens(text, field, allowed)
    parser = _Parser(tokens, set(names), field, text, allowed)
    root = parser.expression(0)
    if parser.at < len(tokens):
        parser.fail(f"unexpected {tokens[parser.at][1]!r}")
    return Expression(text.strip(), root)


def _tokens(text: str, field: str, allowed: str) -> list[tuple[str, str]]:
    out, at = [], 0
    while at < len(text):
        if text[at:].strip() == "":
            break
        match = _TOKEN.match(text, at)
        if match is None or match.end() == at:
            raise FomcInputError(field, text, f"{allowed} (cannot read {text[at:].strip()[:20]!r})")
        kind = match.lastgroup
        out.append((kind, match.group(kind)))
        at = match.end()
    return out


#: Nesting deeper than this is refused (a parenthesis bomb must not exhaust the stack).
MAX_DEPTH = 50


class _Parser:
    def __init__(self, tokens, names, field, text, allowed) -> None:
        self.tokens, self.names, self.field = tokens, names, field
        self.text, self.allowed, self.at = text, allowed, 0

    def fail(self, why: str):
        raise FomcInputError(self.field, self.text, f"{self.allowed} (here {why})")

    def peek(self):
        return self.tokens[self.at] if self.at < len(self.tokens) else (None, None)

    def take(self):
        token = self.peek()
        self.at += 1
        return token

    def expression(self, depth: int) -> Node:
        if depth > MAX_DEPTH:
            self.fail(f"nested more than {MAX_DEPTH} deep")
        parts = [self.term(depth)]
        while self.peek() == ("word", "or"):
            self.take()
            parts.append(self.term(depth))
        return parts[0] if len(parts) == 1 else Node("or", tuple(parts))

    def term(self, depth: int) -> Node:
        parts = [self.factor(depth)]
        while self.peek() == ("word", "and"):
            self.take()
            parts.append(self.factor(depth))
        return parts[0] if len(parts) == 1 else Node("and", tuple(parts))

    def factor(self, depth: int) -> Node:
        kind, value = self.take()
        if kind is None:
            self.fail("it ends too early")
        if (kind, value) == ("paren", "("):
            node = self.expression(depth + 1)
            if self.take() != ("paren", ")"):
                self.fail("a '(' is not closed")
            return node
        if (kind, value) == ("word", "diverged"):
            return Node("diverged")
        if kind == "word" and value not in ("and", "or"):
            metric = self.metric(value)
            op = self.op()
            return Node("compare", comparison=Comparison(metric, op, self.number()))
        if kind == "number":
            threshold = self.finite(value)
            op = self.op()
            metric_kind, metric = self.take()
            if metric_kind != "word":
                self.fail("a metric name after the comparison")
            flipped = {">": "<", ">=": "<=", "<": ">", "<=": ">="}[op]
            return Node("compare", comparison=Comparison(self.metric(metric), flipped, threshold))
        self.fail(f"unexpected {value!r}")

    def metric(self, name: str) -> str:
        if name not in self.names:
            self.fail(f"{name!r} is not a metric; metrics: {', '.join(sorted(self.names))}")
        return name

    def op(self) -> str:
        kind, value = self.take()
        if kind != "op":
            self.fail("a comparison (>, >=, <, <=) after a metric")
        return value

    def number(self) -> float:
        kind, value = self.take()
        if kind != "number":
            self.fail("a number after the comparison")
        return self.finite(value)

    def finite(self, text: str) -> float:
        value = float(text)
        if not math.isfinite(value):
            self.fail(f"{text} is not a finite number")
        return value
