"""Memory strategies: how the engine keeps and sums the history of the right-hand side.

The PECE step to ``t_{n+1}`` needs two convolutions of the past right-hand side values
``f_0 .. f_n`` (vectors of n_state components):

    predictor sum  P = sum_{j=0..n} b_{n-j} f_j
    corrector sum  C = s_n f_0 + sum_{j=1..n} c_{n-j} f_j

(weights in :mod:`fomc.engine.weights`). A strategy owns the storage that makes these sums possible
and gives the engine two Taichi functions over it; the engine never looks inside.

A strategy provides (see :class:`MemoryStrategy`):

1. ``prepare(alpha, n_steps, batch, n_state)`` -> ``(state, coefficients)``: a zeroed float64
   array of ``state_ndim`` dimensions holding every trajectory's storage (``full``: shape
   ``(batch, n_state, N + 1)``) and a float64 array of shape ``(K,)`` (shared coefficients), in
   layouts of the strategy's choosing;
2. ``functions(n_state)`` -> ``(convolve, record)``, two ``@ti.func`` for that state size:
   ``convolve(state, local, coefficients, traj, n) -> (P, C)`` (two ``ti.Vector`` of n_state)
   and ``record(state, local, coefficients, traj, n, f)`` storing the vector ``f_n``; the engine
   calls ``record`` for n = 0, 1, ... in order, after the step to ``t_n`` is accepted, n = 0 as
   the Python int 0 (so that ``n: ti.template()`` can compile that first call apart) and later
   n as a kernel value. ``local``
   is the trajectory's own storage inside its task (``local_storage(n_state)``, a ``@ti.func``
   the engine calls once per trajectory, before its first step; by default one unused number):
   values kept there stay in registers and the task's stack for the whole march, where the
   compiler can vectorise and schedule their arithmetic, which it cannot do for values it must
   load from and store to the arrays (it cannot tell the arrays apart, so each store makes it
   load the arrays' addresses again);
3. ``describe()`` -> a dict for the run's manifest, and ``kernel_key()`` -> a string that names
   the compiled functions (strategies whose functions depend on what ``prepare`` chose, such as
   the compressed memory's L and K, say so here).

All components are summed in one pass over the past (not one pass per component) because every
component shares the weights: one weight load serves n_state products.

"full" keeps every past value (exact sums, O(N) memory and O(N) work per step). "compressed" keeps
the last L values exactly and the far past as K exponential modes fitted to a stated tolerance
(O(L + K) memory and work per step; :mod:`fomc.engine.memory.compressed`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import Any

import numpy as np
import taichi as ti

from fomc.errors import FomcInputError


@ti.func
def _no_local_storage():
    return ti.Vector([0.0], dt=ti.f64)


class MemoryStrategy(ABC):
    """Base class of memory strategies; see the module docstring for the contract."""

    #: Name used in study files and manifests.
    name: str
    #: Dimensions of the per-trajectory storage array ``prepare`` returns.
    state_ndim: int = 3

    @abstractmethod
    def prepare(
        self, alpha: float, n_steps: int, batch: int, n_state: int
    ) -> tuple[np.ndarray, np.ndarray]:
        """Allocate the per-trajectory storage and compute the shared coefficients."""

    @abstractmethod
    def functions(self, n_state: int) -> tuple[Callable, Callable]:
        """``(convolve, record)`` as Taichi functions for states of ``n_state`` components."""

    def local_storage(self, n_state: int) -> Callable:
        """A ``@ti.func`` returning a trajectory's local storage (item 2 above): none needed."""
        return _no_local_storage

    def bytes_per_trajectory(self, n_steps: int, n_state: int) -> int:
        """Storage one trajectory needs (for memory planning and reports)."""
        raise NotImplementedError

    def describe(self) -> dict[str, Any]:
        return {"kind": self.name}

    def kernel_key(self) -> str:
        """Names the compiled code ``functions`` gives (after ``prepare``): one kernel per key."""
        return self.name


def memory_strategy(spec: str | dict | MemoryStrategy) -> MemoryStrategy:
    """The strategy ``spec`` names: ``"full"``, ``"compressed"`` (default tolerance), a table such
    as ``{"kind": "compressed", "tolerance": 1e-10}``, or a strategy object (returned as is)."""
    if isinstance(spec, MemoryStrategy):
        return spec
    from fomc.engine.memory.compressed import CompressedMemory
    from fomc.engine.memory.full import FullMemory

    strategies: dict[str, Callable[..., MemoryStrategy]] = {
        "full": FullMemory,
        "compressed": CompressedMemory,
    }
    options: dict[str, Any] = {}
    kind = spec
    if isinstance(spec, dict):
        options = dict(spec)
        kind = options.pop("kind", None)
    if not isinstance(kind, str) or kind not in strategies:
        raise FomcInputError("memory.kind", kind, " or ".join(repr(k) for k in strategies))
    allowed = {"full": set(), "compressed": {"tolerance"}}[kind]
    for key in options:
        if key not in allowed:
            raise FomcInputError(
                f"memory.{key}", options[key], f"one of {sorted(allowed)} for kind {kind!r}"
            )
    return strategies[kind](**options)
