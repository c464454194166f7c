"""Compressed memory: the last L steps exactly, the far past through K exponential modes.

The two PECE sums of the step to t_{n+1} (see :mod:`fomc.engine.memory`) are split by the age
m = n - j of a value f_j:

* m < L (and j >= 1): exact weights b_m, c_m from a ring of the last L values;
* m >= L: the SOE kernel of :mod:`fomc.engine.memory.soe`, b_m ~ sum_k B_k e^(-s_k m) and
  c_m ~ sum_k C_k e^(-s_k m), so that both sums reduce to the same K running modes

      H_k(n) = sum_{j=1..n-L} e^(-s_k (n - L - j)) f_j,     H_k(n) = e^(-s_k) H_k(n-1) + f_{n-L},

  predictor part sum_k B_k e^(-s_k L) H_k, corrector part sum_k C_k e^(-s_k L) H_k;
* j = 0: exact weights b_n and s_n (f_0 is kept; the tables are shared by all trajectories).

Per trajectory and state component: 2 L + K + 3 numbers (O(K) memory, no far history) and about
2 L + 3 K multiply-adds per step, independent of n.

Storage: one flat float64 array, ``2 L + K + 3`` rows of n_state numbers per trajectory (the
components of one row adjacent, which is what lets the loops over L and K run over all components at
once with one load of each weight): the ring, written twice (rows q and q + L,
q = L - 1 - n mod L) so that the last L values are always one ascending run starting at row q;
then the K modes; then f_0 and the predictor and corrector parts of the modes (updated in
``record``, read by ``convolve``). Flat, because indexing a 1-D array costs the least address
arithmetic inside these short loops (``fomc bench`` reports the resulting rate).

Coefficients (float64, shared): ``[L, K, b_0..b_{L-1}, c_0..c_{L-1}, e^(-s_k), B_k e^(-s_k L),
C_k e^(-s_k L), b_0..b_N, s_0..s_N]``.
"""

from collections.abc import Callable
from functools import cache
from typing import Any

import numpy as np
import taichi as ti

from fomc.engine.memory import MemoryStrategy
from fomc.engine.memory.soe import TOLERANCE_RANGE, SoeKernel, compress_kernel
from fomc.engine.weights import corrector_start_weights, corrector_weights, predictor_weights
from fomc.errors import FomcInputError

HEADER = 2  # L and K, stored as floats (exact small integers)


@cache
def _functions(n_state: int) -> tuple[Callable, Callable]:
    vector = ti.types.vector(n_state, ti.f64)

    @ti.func
    def sizes(coefficients: ti.template()):
        exact = ti.i32(coefficients[0])
        modes = ti.i32(coefficients[1])
        return exact, modes, (2 * exact + modes + 3) * n_state

    @ti.func
    def record(state: ti.template(), coefficients: ti.template(), traj, n, f):
        exact, modes, width = sizes(coefficients)
        base = traj * width
        extra = base + (2 * exact + modes) * n_state  # f_0, predictor part, corrector part
        if n == 0:
            for i in ti.static(range(n_state)):
                state[extra + i] = f[i]
        else:
            ring = base + (exact - 1 - n % exact) * n_state
            # the value leaving the ring (f_{n-L}, or 0 while n <= L) enters the modes
            leaving = vector(0.0)
            for i in ti.static(range(n_state)):
                leaving[i] = state[ring + i]
            predictor_part = vector(0.0)
            corrector_part = vector(0.0)
            decay_at = HEADER + 2 * exact
            for k in range(modes):
                decay = coefficients[decay_at + k]
                to_predictor = coefficients[decay_at + modes + k]
                to_corrector = coefficients[decay_at + 2 * modes + k]
                at = base + (2 * exact + k) * n_state
                for i in ti.static(range(n_state)):
                    mode = decay * state[at + i] + leaving[i]
                    state[at + i] = mode
                    predictor_part[i] += to_predictor * mode
                    corrector_part[i] += to_corrector * mode
            for i in ti.static(range(n_state)):
                state[extra + n_state + i] = predictor_part[i]
                state[extra + 2 * n_state + i] = corrector_part[i]
                state[ring + i] = f[i]
                state[ring + exact * n_state + i] = f[i]

    @ti.func
    def convolve(state: ti.template(), coefficients: ti.template(), traj, n):
        exact, modes, width = sizes(coefficients)
        base = traj * width
        extra = base + (2 * exact + modes) * n_state
        start = base + (exact - 1 - n % exact) * n_state
        tables_at = HEADER + 2 * exact + 3 * modes
        horizon = (coefficients.shape[0] - tables_at) // 2
        b_n = coefficients[tables_at + n]
        s_n = coefficients[tables_at + horizon + n]
        predictor_sum = vector(0.0)
        corrector_sum = vector(0.0)
        for i in ti.static(range(n_state)):
            f_0 = state[extra + i]
            predictor_sum[i] = state[extra + n_state + i] + b_n * f_0
            corrector_sum[i] = state[extra + 2 * n_state + i] + s_n * f_0
        for m in range(exact):
            b_m = coefficients[HEADER + m]
            c_m = coefficients[HEADER + exact + m]
            at = start + m * n_state
            for i in ti.static(range(n_state)):
                f = state[at + i]
                predictor_sum[i] += b_m * f
                corrector_sum[i] += c_m * f
        return predictor_sum, corrector_sum

    return convolve, record


def compressed_coefficients(kernel: SoeKernel) -> np.ndarray:
    """The shared coefficient array (layout in the module docstring) for ``kernel``."""
    exact, count = kernel.exact_steps, kernel.n_steps + 1
    shift = np.exp(-kernel.rates * exact)
    return np.concatenate(
        [
            [float(exact), float(kernel.modes)],
            predictor_weights(kernel.alpha, max(exact, count))[:exact],
            corrector_weights(kernel.alpha, max(exact, count))[:exact],
            np.exp(-kernel.rates),
            kernel.predictor_amplitudes() * shift,
            kernel.corrector_amplitudes() * shift,
            predictor_weights(kernel.alpha, count),
            corrector_start_weights(kernel.alpha, count),
        ]
    )


class CompressedMemory(MemoryStrategy):
    """Exact last L steps plus a K-mode SOE of the far past, to a relative weight ``tolerance``.

    fomc picks L and K for the run's (alpha, N) (:func:`fomc.engine.memory.soe.compress_kernel`)
    and :meth:`describe` reports them with the achieved maximum relative weight error.
    """

    name = "compressed"

    def __init__(self, tolerance: float = 1e-10) -> None:
        low, high = TOLERANCE_RANGE
        if not isinstance(tolerance, (int, float)) or not low <= tolerance <= high:
            raise FomcInputError("memory.tolerance", tolerance, f"{low:g} <= tolerance <= {high:g}")
        self.tolerance = float(tolerance)
        self.kernel: SoeKernel | None = None

    state_ndim = 1

    def functions(self, n_state: int) -> tuple[Callable, Callable]:
        return _functions(n_state)

    def _prepared(self) -> SoeKernel:
        if self.kernel is None:
            raise RuntimeError("the compressed memory is sized by prepare() first")
        return self.kernel

    def prepare(
        self, alpha: float, n_steps: int, batch: int, n_state: int
    ) -> tuple[np.ndarray, np.ndarray]:
        self.kernel = compress_kernel(alpha, n_steps, self.tolerance)
        width = 2 * self.kernel.exact_steps + self.kernel.modes + 3
        return np.zeros(batch * width * n_state), compressed_coefficients(self.kernel)

    def bytes_per_trajectory(self, n_steps: int, n_state: int) -> int:
        kernel = self._prepared()
        return 8 * n_state * (2 * kernel.exact_steps + kernel.modes + 3)

    def describe(self) -> dict[str, Any]:
        description: dict[str, Any] = {"kind": "compressed", "tolerance": self.tolerance}
        if self.kernel is not None:
            description.update(self.kernel.describe())
        return description
