"""Full memory: every past right-hand side value is kept and the sums are exact."""

from collections.abc import Callable
from functools import cache
from typing import Any

import numpy as np
import taichi as ti

from fomc.engine.memory import MemoryStrategy
from fomc.engine.weights import corrector_start_weights, corrector_weights, predictor_weights


@cache
def _functions(n_state: int, time_major: bool) -> tuple[Callable, Callable]:
    vector = ti.types.vector(n_state, ti.f64)
    time_axis = 1 if time_major else 2

    @ti.func
    def at(state: ti.template(), traj, i, position):
        value = 0.0
        if ti.static(time_major):
            value = state[traj, position, i]
        else:
            value = state[traj, i, position]
        return value

    @ti.func
    def convolve(state: ti.template(), local: ti.template(), coefficients: ti.template(), traj, n):
        # position P - j holds f_j (time reversed), so that the history and the weights are both
        # read forwards in k = n - j and LLVM vectorises the loop over k.
        last = state.shape[time_axis] - 1
        start = last - n
        count = coefficients.shape[0] // 3
        predictor_sum = vector(0.0)
        corrector_sum = vector(0.0)
        for k in range(n):  # j = n - k runs over 1..n
            b_k = coefficients[k]
            c_k = coefficients[count + k]
            for i in ti.static(range(n_state)):
                f = at(state, traj, i, start + k)
                predictor_sum[i] += b_k * f
                corrector_sum[i] += c_k * f
        b_n = coefficients[n]
        s_n = coefficients[2 * count + n]
        for i in ti.static(range(n_state)):
            f_0 = at(state, traj, i, last)
            predictor_sum[i] += b_n * f_0
            corrector_sum[i] += s_n * f_0
        return predictor_sum, corrector_sum

    @ti.func
    def record(state: ti.template(), local: ti.template(), coefficients: ti.template(), traj, n, f):
        position = state.shape[time_axis] - 1 - n
        for i in ti.static(range(n_state)):
            if ti.static(time_major):
                state[traj, position, i] = f[i]
            else:
                state[traj, i, position] = f[i]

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
    """Keeps ``f_0 .. f_N`` for each trajectory and state component, float64.

    Layout ``"state_major"`` (the default): ``(B, n_state, N + 1)``, one trajectory's history of one
    component contiguous and stored time reversed. ``"time_major"``: ``(B, N + 1, n_state)``, kept
    so that ``fomc bench`` can measure the choice. Coefficients: see :func:`full_coefficients`.
    """

    name = "full"
    LAYOUTS = ("state_major", "time_major")

    def __init__(self, layout: str = "state_major") -> None:
        if layout not in self.LAYOUTS:
            raise ValueError(f"layout must be one of {self.LAYOUTS}, got {layout!r}")
        self.layout = layout
        if layout != "state_major":
            self.name = f"full_{layout}"  # its own kernel cache entry

    def functions(self, n_state: int) -> tuple[Callable, Callable]:
        return _functions(n_state, self.layout == "time_major")

    def prepare(
        self, alpha: float, n_steps: int, batch: int, n_state: int
    ) -> tuple[np.ndarray, np.ndarray]:
        shape = (batch, n_state, n_steps + 1)
        if self.layout == "time_major":
            shape = (batch, n_steps + 1, n_state)
        return np.zeros(shape), full_coefficients(alpha, n_steps)

    def bytes_per_trajectory(self, n_steps: int, n_state: int) -> int:
        return 8 * n_state * (n_steps + 1)

    def describe(self) -> dict[str, Any]:
        return {"kind": "full", "layout": self.layout}
