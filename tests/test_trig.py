"""fomc.engine.trig against NumPy's (correctly rounded to within an ulp) sine and cosine.

The stated bound: |error| <= 2 eps + |x| eps, the second term being the reduction's (one
multiplication by 1/(2 pi)), as large as the rounding an argument such as w t already carries."""

import numpy as np
import pytest
import taichi as ti

from fomc.engine.runtime import ensure_runtime

EPS = np.finfo(np.float64).eps

_kernels = {}


def _sincos(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    ensure_runtime("cpu")
    from fomc.engine import trig

    if "sincos" not in _kernels:
        array = ti.types.ndarray(dtype=ti.f64, ndim=1)

        @ti.kernel
        def evaluate(x: array, sine: array, cosine: array, sine_alone: array, cosine_alone: array):
            for i in range(x.shape[0]):
                sine[i], cosine[i] = trig.sincos(x[i])
                sine_alone[i] = trig.sin(x[i])
                cosine_alone[i] = trig.cos(x[i])

        _kernels["sincos"] = evaluate
    out = [np.empty_like(x) for _ in range(4)]
    _kernels["sincos"](x, *out)
    sine, cosine, sine_alone, cosine_alone = out
    # one reduction and one pair of polynomials serve all three entry points
    np.testing.assert_array_equal(sine, sine_alone)
    np.testing.assert_array_equal(cosine, cosine_alone)
    return sine, cosine


@pytest.mark.parametrize("scale", [1e-300, 1e-8, 0.7, 3.2, 50.0, 1e3, 1e4, 1e6])
def test_within_the_stated_bound(scale):
    rng = np.random.default_rng(int(np.log10(scale) + 400))
    x = rng.uniform(-scale, scale, 200_000)
    sine, cosine = _sincos(x)
    bound = 2 * EPS + np.abs(x) * EPS
    assert np.max(np.abs(sine - np.sin(x)) / bound) <= 1.0
    assert np.max(np.abs(cosine - np.cos(x)) / bound) <= 1.0


def test_quadrant_boundaries_and_special_points():
    # multiples of pi/4 (where the reduction changes quadrant) and their neighbours
    k = np.arange(-4000, 4001, dtype=np.float64)
    centres = k * (np.pi / 4)
    x = np.concatenate([centres, np.nextafter(centres, np.inf), np.nextafter(centres, -np.inf)])
    sine, cosine = _sincos(x)
    bound = 2 * EPS + np.abs(x) * EPS
    assert np.max(np.abs(sine - np.sin(x)) / bound) <= 1.0
    assert np.max(np.abs(cosine - np.cos(x)) / bound) <= 1.0
    # small arguments keep their relative accuracy (sin x ~ x)
    tiny = np.array([1e-300, -1e-200, 1e-20, 3e-9])
    sine, cosine = _sincos(tiny)
    np.testing.assert_allclose(sine, np.sin(tiny), rtol=4 * EPS, atol=0)
    np.testing.assert_array_equal(cosine, np.ones(4))
    sine, cosine = _sincos(np.array([0.0]))
    assert sine[0] == 0.0 and cosine[0] == 1.0


def test_the_bound_is_not_loose_for_large_arguments():
    # the |x| eps term is real (a check that cannot fail would not say so): far from 0 the
    # error reaches a good part of it, so the docstring's bound is the one to state
    x = np.random.default_rng(5).uniform(1e5, 1e6, 200_000)
    sine, _ = _sincos(x)
    assert np.max(np.abs(sine - np.sin(x)) / (np.abs(x) * EPS)) > 0.25
