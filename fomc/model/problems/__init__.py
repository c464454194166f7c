"""Reference problems of the engine, by name: exact-solution tests, the open-loop FO Duffing
oscillator, and a 9-state delayed system the benchmark uses.

Adding a problem: one module defining a :class:`~fomc.engine.problem.FractionalProblem`, and one
entry in ``_REGISTRY`` below.
"""

from __future__ import annotations

from importlib import import_module

from fomc.engine.problem import FractionalProblem
from fomc.errors import FomcInputError

_REGISTRY = {
    "relaxation": "fomc.model.problems.relaxation:RELAXATION",
    "duffing_open_loop": "fomc.model.problems.duffing:DUFFING_OPEN_LOOP",
    "delayed_duffing9": "fomc.model.problems.delayed_duffing9:DELAYED_DUFFING9",
}


def problem_names() -> list[str]:
    return sorted(_REGISTRY)


def get_problem(name: str) -> FractionalProblem:
    if name not in _REGISTRY:
        raise FomcInputError("problem", name, ", ".join(problem_names()))
    module, attribute = _REGISTRY[name].split(":")
    return getattr(import_module(module), attribute)
