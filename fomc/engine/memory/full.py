"""Full memory: every past right-hand side value is kept and the sums are exact."""


from typing import Any

import numpy as np
import taichi as ti

from fomc.engine.memory import MemoryStrategy
from fomc.engine.weights import corrector_start_weights, corrector_weights, predictor_weights


@ti.func
def _convolve(state: ti.template(), coefficients: ti.template(), traj, i, n):
    # state[traj, i, P - j] holds f_j (time reversed), so that both the history and the weights
    # are read forwards in k = n - j and LLVM vectorises the loop.
    last = state.shape[2] - 1
    start = last - n
    count = coefficients.shape[0] // 3
    predictor_sum = 0.0
    corrector_sum = 0.0
    for k in range(n):  # j = n - k runs over 1..n
        f = state[traj, i, start + k]
        predictor_sum += coefficients[k] * f
        corrector_sum += coefficients[count + k] * f
    f_0 = state[traj, i, last]
    predictor_sum += coefficients[n] * f_0
    corrector_sum += coefficients[2 * count + n] * f_0
    return predictor_sum, corrector_sum


@ti.func
def _record(state: ti.template(), coefficients: ti.template(), traj, i, n, f):
    state[traj, i, state.shape[2] - 1 - n] = f


class FullMemory(MemoryStrategy):
    """Keeps ``f_0 .. f_N`` for each trajectory and state: ``(B, n_state, N + 1)`` float64.

    Layout: one trajectory's history of one state component is contiguous (and stored time
    reversed); ``fomc bench`` measures this layout. Coefficients: ``[b_0..b_N, c_0..c_N,
    s_0..s_N]`` (the predictor, corrector and corrector-start weights).
    """

    name = "full"
    convolve = staticmethod(_convolve)
    record = staticmethod(_record)

    def prepare(
        self, alpha: float, n_steps: int, batch: int, n_state: int
    ) -> tuple[np.ndarray, np.ndarray]:
        count = n_steps + 1
        coefficients = np.concatenate(
            [
                predictor_weights(alpha, count),
                corrector_weights(alpha, count),
                corrector_start_weights(alpha, count),
            ]
        )
        state = np.zeros((batch, n_state, count))
        return state, coefficients

    def bytes_per_trajectory(self, n_steps: int, n_state: int) -> int:
        return 8 * n_state * (n_steps + 1)

    def describe(self) -> dict[str, Any]:
        return {"kind": self.name}
