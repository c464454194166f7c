"""Full memory: every past right-hand side value is kept and the sums are exact."""

from collections.abc import Callable
from functools import lru_cache
from typing import Any

import numpy as np
import taichi as ti

from fomc.engine.memory import MemoryStrategy
from fomc.engine.weights import corrector_start_weights, corrector_weights, predictor_weights


@lru_cache(maxsize=None)
def _functions(n_state: int) -> tuple[Callable, Callable]:
    vector = ti.types.vector(n_state, ti.f64)

    @ti.func
    def convolve(state: ti.template(), coefficients: ti.template(), traj, n):
        # state[traj, i, P - j] holds f_{j,i} (time reversed), so that the history and the weights
        # are both read forwards in k = n - j and LLVM vectorises the loop over k.
        last = state.shape[2] - 1
        start = last - n
        count = coefficients.shape[0] // 3
        predictor_sum = vector(0.0)
        corrector_sum = vector(0.0)
        for k in range(n):  # j = n - k runs over 1..n
            b_k = coefficients[k]
            c_k = coefficients[count + k]
            for i in ti.static(range(n_state)):
                f = state[traj, i, start + k]
                predictor_sum[i] += b_k * f
                corrector_sum[i] += c_k * f
        b_n = coefficients[n]
        s_n = coefficients[2 * count + n]
        for i in ti.static(range(n_state)):
            f_0 = state[traj, i, last]
            predictor_sum[i] += b_n * f_0
            corrector_sum[i] += s_n * f_0
        return predictor_sum, corrector_sum

    @ti.func
    def record(state: ti.template(), coefficients: ti.template(), traj, n, f):
        for i in ti.static(range(n_state)):
            state[traj, i, state.shape[2] - 1 - n] = f[i]

    return convolve, record


def full_coefficients(alpha: float, n_steps: int) -> np.ndarray:
    """``[b_0..b_N, c_0..c_N, s_0..s_N]``: predictor, corrector and corrector-start weights."""
    count = n_steps + 1
    return np.concatenate(
        [
            predictor_weights(alpha, count),
            corrector_weights(alpha, count),
            corrector_start_weights(alpha, count),
        ]
    )


class FullMemory(MemoryStrategy):
    """Keeps ``f_0 .. f_N`` for each trajectory and state: ``(B, n_state, N + 1)`` float64.

    Layout: one trajectory's history of one state component is contiguous (and stored time
    reversed); ``fomc bench`` compares it with the time-major layout. Coefficients: see
    :func:`full_coefficients`.
    """

    name = "full"

    def functions(self, n_state: int) -> tuple[Callable, Callable]:
        return _functions(n_state)

    def prepare(
        self, alpha: float, n_steps: int, batch: int, n_state: int
    ) -> tuple[np.ndarray, np.ndarray]:
        return np.zeros((batch, n_state, n_steps + 1)), full_coefficients(alpha, n_steps)

    def bytes_per_trajectory(self, n_steps: int, n_state: int) -> int:
        return 8 * n_state * (n_steps + 1)

    def describe(self) -> dict[str, Any]:
        return {"kind": self.name}
