"""The product-integration weights against 50-digit decimal arithmetic."""

from decimal import Decimal, getcontext

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fomc.engine.weights import corrector_start_weights, corrector_weights, predictor_weights

getcontext().prec = 50
ORDERS = [0.3, 0.5, 0.9, 0.98, 1.0]
INDICES = [0, 1, 2, 3, 4, 7, 10, 99, 1000, 23999, 24000, 123456, 10**6]


def _exact(alpha: float, k: int) -> tuple[Decimal, Decimal, Decimal]:
    a = Decimal(repr(alpha))
    p = a + 1
    kk = Decimal(k)
    zero_or = lambda x: x if k else Decimal(0)  # noqa: E731  (0^p = 0, Decimal says 0 too)
    b = (kk + 1) ** a - zero_or(kk**a)
    c = (kk + 2) ** p - 2 * (kk + 1) ** p + zero_or(kk**p)
    s = zero_or(kk**p) - (kk - a) * (kk + 1) ** a
    return b, c, s


@pytest.mark.parametrize("alpha", ORDERS)
def test_weights_match_50_digit_arithmetic(alpha):
    count = 10**6 + 1
    computed = (
        predictor_weights(alpha, count),
        corrector_weights(alpha, count),
        corrector_start_weights(alpha, count),
    )
    for k in INDICES:
        for name, weights, exact in zip("bcs", computed, _exact(alpha, k), strict=True):
            relative = abs((Decimal(float(weights[k])) - exact) / exact)
            assert relative < Decimal("4e-15"), (name, alpha, k, float(relative))


def test_textbook_corrector_formula_is_what_we_avoid():
    """The printed formula really does lose ~1e-7 at k = 24000 (so the stable form matters)."""
    alpha, k = 0.5, 24000
    p = alpha + 1.0
    textbook = (k + 2) ** p - 2 * (k + 1) ** p + k**p
    exact = _exact(alpha, k)[1]
    assert abs((Decimal(textbook) - exact) / exact) > Decimal("1e-9")
    assert abs((Decimal(float(corrector_weights(alpha, k + 1)[k])) - exact) / exact) < Decimal(
        "4e-15"
    )


@settings(max_examples=40, deadline=None)
@given(alpha=st.floats(0.05, 1.0), n=st.integers(1, 5000))
def test_weights_sum_to_the_integral_of_the_kernel(alpha, n):
    """Product rules integrate constants exactly: sum_k b_k = (n+1)^a, and the corrector weights
    of the step to t_{n+1} sum to (a + 1) (n + 1)^a (including the weight 1 of f_{n+1})."""
    b = predictor_weights(alpha, n + 1)
    c = corrector_weights(alpha, n + 1)
    s = corrector_start_weights(alpha, n + 1)
    assert np.isclose(np.sum(b[: n + 1]), (n + 1) ** alpha, rtol=1e-13)
    corrector_total = 1.0 + s[n] + np.sum(c[:n])
    assert np.isclose(corrector_total, (alpha + 1.0) * (n + 1) ** alpha, rtol=1e-12)


def test_weights_are_cached_and_read_only():
    first = corrector_weights(0.7, 100)
    assert corrector_weights(0.7, 100) is first
    with pytest.raises(ValueError):
        first[0] = 1.0


@pytest.mark.parametrize("alpha", [0.0, -0.5, 1.5, float("nan")])
def test_weights_reject_orders_outside_the_range(alpha):
    with pytest.raises(ValueError, match=r"alpha must be in \(0, 1\]"):
        predictor_weights(alpha, 10)
