"""Sum-of-exponentials (SOE) approximation of the Caputo kernel, built to a stated tolerance.

In units of the step (u = t / h) the kernel of the Riemann-Liouville integral of order a is

    u^(a-1) / Gamma(a) = sin(pi a) / pi * int_0^inf s^(-a) e^(-s u) ds
                       = 1 / (Gamma(a) Gamma(1-a)) * int_R exp((1-a) x - u e^x) dx,   s = e^x,

and a quadrature in x = log s turns it into ``sum_k w_k exp(-s_k u)``, valid on [L, N + 2] (L the
steps kept exactly, N the horizon in steps). Three errors, each held to a third of the tolerance:

1. **Trapezoid rule in x**, step ``dx``, on the whole line. The integrand is analytic in the strip
   |Im x| < pi/2, and by Poisson summation the relative error is, for every u,
   ``2 sum_k |Gamma(b + 2 pi i k / dx)| / Gamma(b)`` (b = 1 - a): it does not depend on u, so
   ``dx`` follows from the tolerance alone (:func:`trapezoid_step`).
2. **Upper truncation**: nodes whose ``exp(-s_k L)`` is negligible at u = L (where their relative
   share is largest) are dropped; the bound is summed node by node.
3. **Small rates**: the nodes below ``s_0 = c / (N + 2)`` barely decay over the horizon, and for
   a near 1 there are very many of them (their weights fall off only like e^((1-a) x)). Their
   discrete measure (nodes down to where ``exp(-s (N+2))`` is 1 in double precision, the rest as
   an exact geometric sum at s = 0) is replaced by its m-point Gauss rule, which matches
   ``exp(-s u)`` to about ``(c)^(2m) / (2m)!`` for u <= N + 2; m is the least that meets the
   tolerance.

A mode k then enters the PECE weights through integrals of exp(-s_k u) over a step (predictor,
product rectangle) and against the hat function of two steps (corrector, product trapezoid):

    b_m ~ Gamma(a+1) sum_k w_k phi(s_k)   e^(-s_k m),   phi(s) = (1 - e^-s) / s = -expm1(-s) / s
    c_m ~ Gamma(a+2) sum_k w_k phi(s_k)^2 e^(-s_k m),                       for m >= L,

(the Laplace transforms of the box [0, 1] and of the hat on [0, 2]), computed with expm1 so that
the slow modes (s ~ 1e-20) lose nothing. Because every weight is a positive integral of the
kernel, the relative weight error is at most the relative kernel error; fomc still measures it on
every weight the run uses (:attr:`SoeKernel.max_weight_error`).

a = 1 is exact with one mode (s = 0, w = 1): the kernel is the constant 1.
"""

from __future__ import annotations

import cmath
import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from fomc.engine.weights import corrector_weights, predictor_weights

#: Steps kept exactly that fomc chooses among (the cheapest design meeting the tolerance wins).
EXACT_STEPS_CANDIDATES = (4, 8, 16, 32, 64)
#: s_0 (N + 2): where the small-rate nodes start (the Gauss rule for them needs ~5 points here).
SMALL_RATE_SPAN = 2.0
#: Tolerances fomc accepts: below 1e-13 double-precision rounding of the weights dominates.
TOLERANCE_RANGE = (1e-13, 1e-3)
_MAX_GAUSS_POINTS = 16


def _log_abs_gamma(z: complex) -> float:
    """log |Gamma(z)| for Re z > 0 (Stirling's series after shifting Re z above 10)."""
    shift = 0.0
    while z.real < 10.0:
        shift += math.log(abs(z))
        z += 1.0
    series = (z - 0.5) * cmath.log(z) - z + 0.5 * math.log(2.0 * math.pi)
    series += 1.0 / (12.0 * z) - 1.0 / (360.0 * z**3) + 1.0 / (1260.0 * z**5)
    return series.real - shift


def trapezoid_error(beta: float, step: float) -> float:
    """Relative error of the trapezoid rule in x of ``step`` for ``u^(-beta)``, any u (Poisson)."""
    log_gamma_beta = math.lgamma(beta)
    total = 0.0
    for k in range(1, 200):
        term = math.exp(_log_abs_gamma(complex(beta, 2.0 * math.pi * k / step)) - log_gamma_beta)
        total += 2.0 * term
        if term < 1e-30:
            break
    return total


def trapezoid_step(beta: float, tolerance: float) -> float:
    """The largest step (on a grid of 0.005) whose trapezoid error is at most ``tolerance``."""
    step = 2.0
    while step > 0.01 and trapezoid_error(beta, step) > tolerance:
        step -= 0.005
    return step


def _gauss_rule(nodes: np.ndarray, weights: np.ndarray, points: int) -> tuple[np.ndarray, ...]:
    """Gauss rule of ``points`` nodes for the discrete measure sum_j weights_j delta(nodes_j).

    Stieltjes procedure for the recurrence coefficients, then Golub-Welsch (eigenvalues of the
    Jacobi matrix). ``nodes`` lie in [0, 1].
    """
    previous = np.zeros_like(nodes)
    current = np.ones_like(nodes)
    diagonal, off_diagonal = [], []
    norm_previous = 1.0
    for k in range(points):
        norm = float(np.sum(weights * current * current))
        diagonal.append(float(np.sum(weights * nodes * current * current)) / norm)
        coupling = norm / norm_previous if k > 0 else 0.0
        if k > 0:
            off_diagonal.append(coupling)
        previous, current = current, (nodes - diagonal[-1]) * current - coupling * previous
        norm_previous = norm
    root = np.sqrt(off_diagonal)
    jacobi = np.diag(diagonal) + np.diag(root, 1) + np.diag(root, -1)
    gauss_nodes, vectors = np.linalg.eigh(jacobi)
    return np.clip(gauss_nodes, 0.0, None), float(np.sum(weights)) * vectors[0] ** 2


@dataclass(frozen=True)
class SoeKernel:
    """u^(a-1)/Gamma(a) ~ sum_k amplitudes_k exp(-rates_k u) on u in [exact_steps, n_steps + 2].

    ``rates`` are per step (s_k h in time units), shape (K,); ``amplitudes`` shape (K,).
    ``max_weight_error`` is the measured max relative error of every predictor and corrector weight
    of index exact_steps .. n_steps (the ones the compressed memory replaces).
    """

    alpha: float
    n_steps: int
    tolerance: float
    exact_steps: int
    rates: np.ndarray
    amplitudes: np.ndarray
    trapezoid_step: float
    gauss_points: int
    predictor_error: float = 0.0
    corrector_error: float = 0.0

    @property
    def modes(self) -> int:
        return int(self.rates.size)

    @property
    def max_weight_error(self) -> float:
        return max(self.predictor_error, self.corrector_error)

    def _box(self) -> np.ndarray:
        rates = self.rates
        return np.where(rates > 0, -np.expm1(-rates) / np.where(rates > 0, rates, 1.0), 1.0)

    def predictor_amplitudes(self) -> np.ndarray:
        """Gamma(a+1) w_k phi(s_k): b_m ~ sum_k of these times exp(-s_k m)."""
        return math.gamma(self.alpha + 1.0) * self.amplitudes * self._box()

    def corrector_amplitudes(self) -> np.ndarray:
        """Gamma(a+2) w_k phi(s_k)^2: c_m ~ sum_k of these times exp(-s_k m)."""
        return math.gamma(self.alpha + 2.0) * self.amplitudes * self._box() ** 2

    def kernel(self, u: np.ndarray) -> np.ndarray:
        """The approximation of u^(a-1)/Gamma(a) at ``u`` (steps)."""
        u = np.asarray(u, dtype=np.float64)
        return np.exp(-np.multiply.outer(u, self.rates)) @ self.amplitudes

    def weights(self, first: int, count: int) -> tuple[np.ndarray, np.ndarray]:
        """(b_m, c_m) of the approximation for m = first .. first + count - 1."""
        m = np.arange(first, first + count, dtype=np.float64)
        decay = np.exp(-np.multiply.outer(m, self.rates))
        return decay @ self.predictor_amplitudes(), decay @ self.corrector_amplitudes()

    def describe(self) -> dict:
        return {
            "tolerance": self.tolerance,
            "exact_steps": self.exact_steps,
            "modes": self.modes,
            "max_relative_weight_error": self.max_weight_error,
            "predictor_weight_error": self.predictor_error,
            "corrector_weight_error": self.corrector_error,
            "trapezoid_step": self.trapezoid_step,
            "gauss_points": self.gauss_points,
        }


def _sample_points(exact_steps: int, n_steps: int) -> np.ndarray:
    last = n_steps + 2
    near = np.arange(exact_steps, min(last, exact_steps + 256) + 1, dtype=np.float64)
    return np.unique(np.concatenate([near, np.geomspace(exact_steps, last, 4000)]))


def _design(alpha: float, n_steps: int, exact_steps: int, target: float) -> SoeKernel | None:
    """The SOE for one L, each of the three errors held to ``target / 3``; None if not reached."""
    beta = 1.0 - alpha
    scale = -math.lgamma(beta) - math.lgamma(alpha)  # log(sin(pi a) / pi)
    step = trapezoid_step(beta, target / 3.0)
    start = math.log(SMALL_RATE_SPAN / (n_steps + 2.0))

    def log_weight(x: np.ndarray) -> np.ndarray:
        return math.log(step) + beta * x + scale

    # 2. main nodes from x_0 up to where their share at u = L is below target / 3 in total
    count = int(math.ceil((math.log(60.0 / exact_steps) - start) / step)) + 2
    main_x = start + step * np.arange(count)
    share = np.exp(log_weight(main_x) - np.exp(main_x) * exact_steps + math.lgamma(alpha)) * (
        exact_steps**beta
    )
    tail_from_top = np.cumsum(share[::-1])[::-1]  # share of nodes j.. at u = L
    keep = int(np.argmax(tail_from_top <= target / 3.0)) if tail_from_top[-1] <= target / 3 else 0
    if keep == 0:
        return None
    main_x = main_x[:keep]

    # 3. small rates: nodes below x_0 down to where exp(-s (N+2)) == 1, then the rest at s = 0
    floor = math.log(1e-18 / (n_steps + 2.0))
    small_x = start - step * np.arange(1, int(math.ceil((start - floor) / step)) + 1)
    small_w = np.exp(log_weight(small_x))
    rest = math.exp(log_weight(small_x[-1:] - step)[0]) / -math.expm1(-beta * step)
    rate_0 = math.exp(start)
    nodes = np.concatenate([np.exp(small_x) / rate_0, [0.0]])
    masses = np.concatenate([small_w, [rest]])

    u = _sample_points(exact_steps, n_steps)
    exact = np.exp((alpha - 1.0) * np.log(u) - math.lgamma(alpha))
    main_rates, main_amplitudes = np.exp(main_x), np.exp(log_weight(main_x))
    main_part = np.exp(-np.multiply.outer(u, main_rates)) @ main_amplitudes
    for points in range(1, _MAX_GAUSS_POINTS + 1):
        gauss_nodes, gauss_weights = _gauss_rule(nodes, masses, points)
        rates = np.concatenate([gauss_nodes * rate_0, main_rates])
        amplitudes = np.concatenate([gauss_weights, main_amplitudes])
        approx = main_part + np.exp(-np.multiply.outer(u, rates[:points])) @ gauss_weights
        if np.max(np.abs(approx / exact - 1.0)) <= target:
            return SoeKernel(
                alpha=alpha, n_steps=n_steps, tolerance=target, exact_steps=exact_steps,
                rates=rates, amplitudes=amplitudes, trapezoid_step=step, gauss_points=points,
            )  # fmt: skip
    return None


def weight_errors(kernel: SoeKernel, chunk: int = 1 << 16) -> tuple[float, float]:
    """Max relative error of the SOE predictor and corrector weights, m = L .. N, every m."""
    first, last = kernel.exact_steps, kernel.n_steps
    if last < first:
        return 0.0, 0.0
    exact_b = predictor_weights(kernel.alpha, last + 1)
    exact_c = corrector_weights(kernel.alpha, last + 1)
    worst_b = worst_c = 0.0
    for begin in range(first, last + 1, chunk):
        count = min(chunk, last + 1 - begin)
        b, c = kernel.weights(begin, count)
        worst_b = max(worst_b, float(np.max(np.abs(b / exact_b[begin : begin + count] - 1.0))))
        worst_c = max(worst_c, float(np.max(np.abs(c / exact_c[begin : begin + count] - 1.0))))
    return worst_b, worst_c


def _cost(kernel: SoeKernel) -> int:
    """Multiply-adds per state and step: 2 exact sums over L, decay + 2 sums over K."""
    return 2 * kernel.exact_steps + 3 * kernel.modes


@lru_cache(maxsize=64)
def compress_kernel(alpha: float, n_steps: int, tolerance: float) -> SoeKernel:
    """The cheapest SOE (over :data:`EXACT_STEPS_CANDIDATES`) whose measured weight error over the
    whole horizon is at most ``tolerance``; raises ValueError when none is."""
    alpha, n_steps, tolerance = float(alpha), int(n_steps), float(tolerance)
    low, high = TOLERANCE_RANGE
    if not low <= tolerance <= high:
        raise ValueError(f"tolerance must be in [{low:g}, {high:g}], got {tolerance!r}")
    if not 0.0 < alpha <= 1.0:
        raise ValueError(f"alpha must be in (0, 1], got {alpha!r}")
    exact_steps = min(EXACT_STEPS_CANDIDATES)
    if alpha == 1.0 or n_steps <= exact_steps:
        # a = 1: one exact mode; n <= L: the ring holds every value (no modes needed)
        modes = 1 if alpha == 1.0 and n_steps > exact_steps else 0
        return SoeKernel(
            alpha=alpha, n_steps=n_steps, tolerance=tolerance, exact_steps=exact_steps,
            rates=np.zeros(modes), amplitudes=np.ones(modes), trapezoid_step=math.inf,
            gauss_points=0,
        )  # fmt: skip
    for safety in (1.0, 0.3, 0.1, 0.03):
        designs = [
            _design(alpha, n_steps, exact_steps, tolerance * safety)
            for exact_steps in EXACT_STEPS_CANDIDATES
            if exact_steps < n_steps
        ]
        designs = sorted((d for d in designs if d is not None), key=_cost)
        for design in designs[:2]:
            predictor_error, corrector_error = weight_errors(design)
            if max(predictor_error, corrector_error) <= tolerance:
                return SoeKernel(
                    **{**design.__dict__, "tolerance": tolerance,
                       "predictor_error": predictor_error, "corrector_error": corrector_error},
                )  # fmt: skip
    raise ValueError(
        f"no sum-of-exponentials meets tolerance {tolerance:g} at alpha = {alpha}, "
        f"N = {n_steps} steps"
    )
