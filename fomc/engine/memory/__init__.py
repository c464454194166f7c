"""Memory strategies: how the engine keeps and sums the history of the right-hand side.

The PECE step to ``t_{n+1}`` needs, for each state component i, two convolutions of the past
right-hand side values ``f_0 .. f_n``:

    predictor sum  P_i = sum_{j=0..n} b_{n-j} f_{j,i}
    corrector sum  C_i = s_n f_{0,i} + sum_{j=1..n} c_{n-j} f_{j,i}

(weights in :mod:`fomc.engine.weights`). A strategy owns the storage that makes these sums possible
and gives the engine two Taichi functions over it; the engine never looks inside.

A strategy provides (see :class:`MemoryStrategy`):

1. ``prepare(alpha, n_steps, batch, n_state)`` -> ``(state, coefficients)``: a float64 array of
   shape ``(batch, n_state, M)`` (per-trajectory storage, zeroed) and a float64 array of shape
   ``(K,)`` (shared coefficients), M and K of the strategy's choosing;
2. ``convolve(state, coefficients, traj, i, n) -> (P_i, C_i)`` as a ``@ti.func``;
3. ``record(state, coefficients, traj, i, n, f)`` as a ``@ti.func`` storing ``f_{n,i}``; the engine
   calls it for n = 0, 1, ... in order, after the step to ``t_n`` is accepted;
4. ``describe()`` -> a dict for the run's manifest.

"full" keeps every past value (exact sums, O(N) memory and O(N) work per step). A compressed
strategy (sum of exponentials) plugs in here without any change to the engine.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import Any

import numpy as np

from fomc.errors import FomcInputError


class MemoryStrategy(ABC):
    """Base class of memory strategies; see the module docstring for the contract."""

    #: Name used in study files and manifests.
    name: str
    #: ``@ti.func (state, coefficients, traj, i, n) -> (predictor_sum, corrector_sum)``
    convolve: Callable
    #: ``@ti.func (state, coefficients, traj, i, n, f) -> None``
    record: Callable

    @abstractmethod
    def prepare(
        self, alpha: float, n_steps: int, batch: int, n_state: int
    ) -> tuple[np.ndarray, np.ndarray]:
        """Allocate the per-trajectory storage and compute the shared coefficients."""

    def bytes_per_trajectory(self, n_steps: int, n_state: int) -> int:
        """Storage one trajectory needs (for memory planning and reports)."""
        raise NotImplementedError

    def describe(self) -> dict[str, Any]:
        return {"kind": self.name}


def memory_strategy(spec: str | MemoryStrategy) -> MemoryStrategy:
    """The strategy named by ``spec`` (or ``spec`` itself when it already is one)."""
    if isinstance(spec, MemoryStrategy):
        return spec
    from fomc.engine.memory.full import FullMemory

    strategies: dict[str, Callable[[], MemoryStrategy]] = {"full": FullMemory}
    if spec not in strategies:
        raise FomcInputError("memory", spec, " or ".join(repr(k) for k in strategies))
    return strategies[spec]()
