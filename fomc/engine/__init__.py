"""The batched Caputo PECE engine: problem -> solve -> Solution.

Public face: :func:`solve`, :class:`FractionalProblem`, :func:`past_value`, :class:`Solution`,
:class:`Status`, :func:`memory_strategy`, and :func:`solve_reference` (the NumPy cross-check).
"""

from fomc.engine.memory import MemoryStrategy, memory_strategy
from fomc.engine.pece import solve, validate_grid
from fomc.engine.problem import FractionalProblem, is_finite, past_value
from fomc.engine.reference import solve_reference
from fomc.engine.runtime import ensure_runtime
from fomc.engine.solution import Solution
from fomc.engine.status import Status

__all__ = [
    "FractionalProblem",
    "MemoryStrategy",
    "Solution",
    "Status",
    "ensure_runtime",
    "is_finite",
    "memory_strategy",
    "past_value",
    "solve",
    "solve_reference",
    "validate_grid",
]
