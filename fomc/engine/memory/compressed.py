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

Where they live: the ring and f_0 in one flat float64 array, ``2 L + 1`` rows of n_state
numbers per trajectory (the components of one row adjacent, which lets
the loop over L run over all components at once with one load of each weight): the ring, written
twice (rows q and q + L, q = L - 1 - n mod L) so that the last L values are always one ascending
run starting at row q; then f_0. The K modes and the predictor and corrector
parts (updated in ``record``, read by ``convolve``) are the trajectory's own storage in its task
(``local_storage``: a K + 2 by n_state matrix of the kernel, K a compile-time constant, rounded
up to a multiple of :data:`MODE_BLOCK` with modes that contribute exact zeros, so that a few
kernels serve every K). With K known when the kernel is compiled, each mode's update is
straight-line code on values the compiler keeps in registers and vectorises; in the array, every
store made LLVM load every array's address again (Taichi tells it nothing about aliasing) and
the recursion stayed scalar (``scripts/modes_microbench.py`` times both layouts side by side;
README, "Speed"). The update runs in groups of :data:`MODE_GROUP` modes, each after the first
under a test that always holds but that the compiler cannot decide (``first < K'``, K' read from
the coefficients), so that it is a basic block of its own; within a group the two parts are
summed over blocks of :data:`MODE_BLOCK` modes and the blocks' sums as a balanced tree. With the
whole update one basic block and each part one chain of K' additions, LLVM's SLP vectoriser left
about half of the update scalar at K' = 32 and nearly all of it from K' = 36 on (README,
"Speed": the bare adaptive loop at K' = 36 ran at 0.4 times its rate now).

Coefficients (float64, shared): ``[L, K', e^(-s_k), B_k e^(-s_k L), C_k e^(-s_k L), b_0..b_{L-1},
c_0..c_{L-1}, b_0..b_N, s_0..s_N]``, K' the compiled modes (the padding's decay and amplitudes
0): the modes' coefficients first, at places the kernel knows when it is compiled (after the
run-time L, every one of their loads computed its own address).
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


#: The compiled number of modes is K rounded up to a multiple of this (a kernel per K' only).
MODE_BLOCK = 4

#: The modes' update runs in groups of this many modes: the first in the step's own basic block,
#: each further one in a block of its own.
MODE_GROUP = 32


def compiled_modes(modes: int) -> int:
    """K' = K rounded up to a multiple of :data:`MODE_BLOCK`: the modes a kernel is compiled for."""
    return -(-modes // MODE_BLOCK) * MODE_BLOCK


@cache
def _functions(n_state: int, modes: int) -> tuple[Callable, Callable, Callable]:
    vector = ti.types.vector(n_state, ti.f64)
    rows = modes + 2  # the modes, then the predictor and corrector parts

    @ti.func
    def local_storage():
        return ti.Matrix.zero(ti.f64, rows, n_state)

    @ti.func
    def sizes(coefficients: ti.template()):
        exact = ti.i32(coefficients[0])
        return exact, (2 * exact + 1) * n_state

    @ti.func
    def store_first(state: ti.template(), coefficients: ti.template(), traj, f):
        exact, width = sizes(coefficients)
        extra = traj * width + 2 * exact * n_state  # f_0
        for i in ti.static(range(n_state)):
            state[extra + i] = f[i]

    @ti.func
    def update_modes(
        local: ti.template(), coefficients: ti.template(), leaving,
        first: ti.template(), count: ti.template(),
    ):  # fmt: skip
        # modes first .. first + count - 1 (count a multiple of MODE_BLOCK) and their two parts,
        # summed over blocks of MODE_BLOCK modes and the blocks' sums as a balanced tree
        predictor = vector(0.0)
        corrector = vector(0.0)
        if ti.static(count <= MODE_BLOCK):
            for k in ti.static(range(first, first + count)):
                decay = coefficients[HEADER + k]
                to_predictor = coefficients[HEADER + modes + k]
                to_corrector = coefficients[HEADER + 2 * modes + k]
                for i in ti.static(range(n_state)):
                    mode = decay * local[k, i] + leaving[i]
                    local[k, i] = mode
                    predictor[i] += to_predictor * mode
                    corrector[i] += to_corrector * mode
        else:
            half = ti.static(count // (2 * MODE_BLOCK) * MODE_BLOCK)
            predictor_low, corrector_low = update_modes(local, coefficients, leaving, first, half)
            predictor_high, corrector_high = update_modes(
                local, coefficients, leaving, first + half, count - half
            )
            predictor = predictor_low + predictor_high
            corrector = corrector_low + corrector_high
        return predictor, corrector

    @ti.func
    def record(
        state: ti.template(), local: ti.template(), coefficients: ti.template(), traj,
        n: ti.template(), f,
    ):  # fmt: skip
        if ti.static(isinstance(n, int) and n == 0):
            # the engine's step 0 (a compile-time 0): without the modes' unrolled update, of
            # which the kernel then holds one copy, not two (compile time: fomc bench section 7)
            store_first(state, coefficients, traj, f)
        elif n == 0:
            store_first(state, coefficients, traj, f)
        else:
            exact, width = sizes(coefficients)
            base = traj * width
            ring = base + (exact - 1 - (n & (exact - 1))) * n_state  # n mod L (L = 2^j)
            # the value leaving the ring (f_{n-L}, or 0 while n <= L) enters the modes
            leaving = vector(0.0)
            for i in ti.static(range(n_state)):
                leaving[i] = state[ring + i]
            predictor_part = vector(0.0)
            corrector_part = vector(0.0)
            compiled = ti.i32(coefficients[1])  # K', the modes this kernel is compiled for
            for first in ti.static(range(0, modes, MODE_GROUP)):
                # after the first group, a test that always holds but that the compiler cannot
                # decide: each further group a basic block of its own (module docstring)
                if ti.static(first == 0) or first < compiled:
                    count = ti.static(min(MODE_GROUP, modes - first))
                    group_predictor, group_corrector = update_modes(
                        local, coefficients, leaving, first, count
                    )
                    predictor_part += group_predictor
                    corrector_part += group_corrector
            for i in ti.static(range(n_state)):
                local[modes, i] = predictor_part[i]
                local[modes + 1, i] = corrector_part[i]
                state[ring + i] = f[i]
                state[ring + exact * n_state + i] = f[i]

    @ti.func
    def convolve(state: ti.template(), local: ti.template(), coefficients: ti.template(), traj, n):
        exact, width = sizes(coefficients)
        base = traj * width
        extra = base + 2 * exact * n_state
        start = base + (exact - 1 - (n & (exact - 1))) * n_state
        weights_at = HEADER + 3 * modes  # the exact window's weights
        tables_at = weights_at + 2 * exact
        horizon = (coefficients.shape[0] - tables_at) // 2
        b_n = coefficients[tables_at + n]
        s_n = coefficients[tables_at + horizon + n]
        predictor_sum = vector(0.0)
        corrector_sum = vector(0.0)
        for i in ti.static(range(n_state)):
            f_0 = state[extra + i]
            predictor_sum[i] = local[modes, i] + b_n * f_0
            corrector_sum[i] = local[modes + 1, i] + s_n * f_0
        for m in range(exact):
            b_m = coefficients[weights_at + m]
            c_m = coefficients[weights_at + exact + m]
            at = start + m * n_state
            for i in ti.static(range(n_state)):
                f = state[at + i]
                predictor_sum[i] += b_m * f
                corrector_sum[i] += c_m * f
        return predictor_sum, corrector_sum

    return convolve, record, local_storage


def compressed_coefficients(kernel: SoeKernel) -> np.ndarray:
    """The shared coefficient array (layout in the module docstring) for ``kernel``."""
    exact, count = kernel.exact_steps, kernel.n_steps + 1
    if exact < 1 or exact & (exact - 1):
        # the kernels take n mod L as a bit mask: an integer division per step less
        raise ValueError(f"the exact window L = {exact} must be a power of two")
    shift = np.exp(-kernel.rates * exact)
    padding = np.zeros(compiled_modes(kernel.modes) - kernel.modes)
    return np.concatenate(
        [
            [float(exact), float(kernel.modes + padding.size)],
            np.exp(-kernel.rates),
            padding,
            kernel.predictor_amplitudes() * shift,
            padding,
            kernel.corrector_amplitudes() * shift,
            padding,
            predictor_weights(kernel.alpha, max(exact, count))[:exact],
            corrector_weights(kernel.alpha, max(exact, count))[:exact],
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
        convolve, record, _ = _functions(n_state, compiled_modes(self._prepared().modes))
        return convolve, record

    def local_storage(self, n_state: int) -> Callable:
        return _functions(n_state, compiled_modes(self._prepared().modes))[2]

    def kernel_key(self) -> str:
        # K' is a compile-time constant of the code (the modes live in the task's registers)
        return f"compressed-K{compiled_modes(self._prepared().modes)}"

    def _prepared(self) -> SoeKernel:
        if self.kernel is None:
            raise RuntimeError("the compressed memory is sized by prepare() first")
        return self.kernel

    def prepare(
        self, alpha: float, n_steps: int, batch: int, n_state: int
    ) -> tuple[np.ndarray, np.ndarray]:
        self.kernel = compress_kernel(alpha, n_steps, self.tolerance)
        width = 2 * self.kernel.exact_steps + 1  # the ring and f_0 (the modes: the task's own)
        return np.zeros(batch * width * n_state), compressed_coefficients(self.kernel)

    def bytes_per_trajectory(self, n_steps: int, n_state: int) -> int:
        kernel = self._prepared()
        return 8 * n_state * (2 * kernel.exact_steps + kernel.modes + 3)

    def describe(self) -> dict[str, Any]:
        description: dict[str, Any] = {"kind": "compressed", "tolerance": self.tolerance}
        if self.kernel is not None:
            description.update(self.kernel.describe())
        return description
