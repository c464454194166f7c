"""Product-integration weights of the fractional Adams-Bashforth-Moulton (PECE) scheme.

Diethelm, Ford & Freed (2002), "A predictor-corrector approach for the numerical solution of
fractional differential equations", Nonlinear Dyn. 29, eqs. (3.9)-(3.11) (with k = n - j):

* predictor (product rectangle)  ``b_k = (k+1)^a - k^a``                          k >= 0
* corrector (product trapezoid)  ``c_k = (k+2)^(a+1) - 2 (k+1)^(a+1) + k^(a+1)``   k >= 0
  (the weight of f_j, 1 <= j <= n, in the step to t_{n+1} is ``c_{n-j}``)
* corrector, starting node       ``s_n = n^(a+1) - (n - a) (n+1)^a``               n >= 0
  (the weight of f_0 in the step to t_{n+1})

The textbook expressions are differences of nearly equal numbers: evaluated as printed in double
precision, ``c_k`` loses ``eps * k^2`` relative accuracy (about 1e-7 at k = 24000) and ``b_k`` and
``s_n`` lose ``eps * k``. Here each weight is written as a product of a power and a series or an
``expm1`` whose terms do not cancel, so every weight is correct to a few ulp for all k (the tests
check this against 50-digit decimal arithmetic).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

#: Terms kept in the binomial series below; at u <= 1/2 (k >= 1) the neglected tail is < 1e-30.
_SERIES_TERMS = 52


def _binomial_coefficients(p: float, count: int) -> np.ndarray:
    """binom(p, j) for j = 0 .. count-1 by the product recurrence (no cancellation)."""
    coefficients = np.empty(count)
    coefficients[0] = 1.0
    for j in range(1, count):
        coefficients[j] = coefficients[j - 1] * (p - (j - 1)) / j
    return coefficients


def _polynomial(coefficients: np.ndarray, v: np.ndarray) -> np.ndarray:
    """sum_j coefficients[j] v^(j+1) by Horner's rule."""
    total = np.zeros_like(v)
    for c in coefficients[::-1]:
        total = (total + c) * v
    return total


def _check(alpha: float, count: int) -> None:
    if not (0.0 < alpha <= 1.0) or not math.isfinite(alpha):
        raise ValueError(f"alpha must be in (0, 1], got {alpha!r}")
    if count < 1:
        raise ValueError(f"count must be >= 1, got {count!r}")


@lru_cache(maxsize=32)
def _predictor(alpha: float, count: int) -> np.ndarray:
    k = np.arange(count, dtype=np.float64)
    weights = np.ones(count)
    big = k[1:]
    # (k+1)^a - k^a = k^a * expm1(a * log1p(1/k)): a product of well-conditioned factors.
    weights[1:] = big**alpha * np.expm1(alpha * np.log1p(1.0 / big))
    weights.flags.writeable = False
    return weights


@lru_cache(maxsize=32)
def _corrector(alpha: float, count: int) -> np.ndarray:
    p = alpha + 1.0
    weights = np.empty(count)
    # k = 0: 2^(a+1) - 2 = 2 expm1(a ln 2).
    weights[0] = 2.0 * math.expm1(alpha * math.log(2.0))
    if count > 1:
        m = np.arange(2, count + 1, dtype=np.float64)  # m = k + 1
        u2 = (1.0 / m) ** 2
        # (m+1)^p - 2 m^p + (m-1)^p = 2 m^p * sum_{j>=1} binom(p, 2j) u^(2j), u = 1/m.
        # For 1 < p <= 2 every binom(p, 2j) is >= 0, so the series has no cancellation.
        even = _binomial_coefficients(p, 2 * _SERIES_TERMS + 1)[2::2]
        weights[1:] = 2.0 * m**p * _polynomial(even, u2)
    weights.flags.writeable = False
    return weights


@lru_cache(maxsize=32)
def _corrector_start(alpha: float, count: int) -> np.ndarray:
    weights = np.empty(count)
    weights[0] = alpha
    if count > 1:
        weights[1] = 1.0 - (1.0 - alpha) * 2.0**alpha
    if count > 2:
        n = np.arange(2, count, dtype=np.float64)
        u = 1.0 / n
        # n^p - (n-a)(n+1)^a = n^p * sum_{j>=2} d_j u^j with d_j = binom(a, j-1) (j-1)(a+1)/j:
        # an alternating series with decreasing terms at u <= 1/2, so at most ~3 ulp are lost.
        binom = _binomial_coefficients(alpha, _SERIES_TERMS + 1)
        j = np.arange(2, _SERIES_TERMS + 1, dtype=np.float64)
        d = binom[1:_SERIES_TERMS] * (j - 1.0) * (alpha + 1.0) / j
        # _polynomial sums c_j v^(j+1); shift by one power of u.
        weights[2:] = n ** (alpha + 1.0) * u * _polynomial(d, u)
    weights.flags.writeable = False
    return weights


def predictor_weights(alpha: float, count: int) -> np.ndarray:
    """Predictor weights ``b_k = (k+1)^a - k^a`` for ``k = 0 .. count-1``; shape ``(count,)``.

    Read-only and cached: the same array is returned for the same ``(alpha, count)``.
    """
    _check(alpha, count)
    return _predictor(float(alpha), int(count))


def corrector_weights(alpha: float, count: int) -> np.ndarray:
    """Corrector weights ``c_k = (k+2)^(a+1) - 2 (k+1)^(a+1) + k^(a+1)``, ``k = 0 .. count-1``."""
    _check(alpha, count)
    return _corrector(float(alpha), int(count))


def corrector_start_weights(alpha: float, count: int) -> np.ndarray:
    """Corrector weight of f_0 in the step to ``t_{n+1}``: ``s_n = n^(a+1) - (n-a)(n+1)^a``."""
    _check(alpha, count)
    return _corrector_start(float(alpha), int(count))


def step_factors(alpha: float, dt: float) -> tuple[float, float]:
    """The scalar factors ``h^a / Gamma(a+1)`` (predictor) and ``h^a / Gamma(a+2)`` (corrector)."""
    scale = dt**alpha
    return scale / math.gamma(alpha + 1.0), scale / math.gamma(alpha + 2.0)
