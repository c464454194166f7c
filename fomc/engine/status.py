"""Per-trajectory outcome codes written by the kernels (integers) and decoded for people (enum)."""

from __future__ import annotations

import enum


class Status(enum.IntEnum):
    """Why a trajectory stopped. The kernel stores the integer; the table shows the name.

    Codes 0..15 are the engine's; a problem's own ``state_check`` may return codes from 16 on
    (see :class:`fomc.engine.problem.FractionalProblem`).
    """

    OK = 0
    NON_FINITE = 1
    OUT_OF_BOUNDS = 2
    SINGULAR = 16

    @property
    def message(self) -> str:
        return _MESSAGES[self]


_MESSAGES = {
    Status.OK: "reached the final time",
    Status.NON_FINITE: "the state became NaN or infinite",
    Status.OUT_OF_BOUNDS: "a state component left the bound |y_i| <= state_bound",
    Status.SINGULAR: "the state reached a singularity of the model",
}


def describe(code: int) -> str:
    """Name of a status code, including problem-specific codes the enum does not list."""
    try:
        return Status(code).name
    except ValueError:
        return f"PROBLEM_{code}"
