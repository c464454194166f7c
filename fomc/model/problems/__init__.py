"""Reference problems of the engine, by name: exact-solution tests (the relaxation; the forced
linear fractional oscillator, whose frequency response is exact), the open-loop FO Duffing
oscillator, and a 9-state delayed system the benchmark uses.

Adding a problem: one module defining a :class:`~fomc.engine.problem.FractionalProblem`, and one
entry in ``_REGISTRY`` below, or an entry point of your own package in the group
``fomc.problems`` (:mod:`fomc.model.registry`).
"""

from __future__ import annotations

from fomc.engine.problem import FractionalProblem
from fomc.model.registry import Registry

_REGISTRY = {
    "relaxation": "fomc.model.problems.relaxation:RELAXATION",
    "duffing_open_loop": "fomc.model.problems.duffing:DUFFING_OPEN_LOOP",
    "delayed_duffing9": "fomc.model.problems.delayed_duffing9:DELAYED_DUFFING9",
    "fractional_oscillator": "fomc.model.problems.fractional_oscillator:FRACTIONAL_OSCILLATOR",
}

PROBLEMS = Registry(
    group="fomc.problems", field="problem", kind="problem", builtins=_REGISTRY,
    accepts=lambda obj: isinstance(obj, FractionalProblem),
    expected="a fomc.engine.problem.FractionalProblem",
)  # fmt: skip


def problem_names() -> list[str]:
    return PROBLEMS.names()


def get_problem(name: str) -> FractionalProblem:
    return PROBLEMS.get(name)
