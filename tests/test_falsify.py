"""Falsification against an exact answer: the forced linear fractional oscillator
(fomc/model/problems/fractional_oscillator.py), run through the engine.

D^a x1 = x2, D^a x2 = -k x1 - c x2 + A sin(w t), a = 0.9, k = 1, A = 0.1, x(0) = 0: its steady
amplitude is A / |(i w)^(2a) + c (i w)^a + k|. The search runs over w in [0.3, 3] and c in
[0.2, 1.0] (uniform laws, so the box), maximising the amplitude of x1 measured as max |x1| over
the last forcing period 2 pi / w before the horizon.

Why the horizon of 60 s suffices: the transient's modes (s^a = z, z^2 + c z + k = 0) decay as
exp(-0.28 t) at the lightest damping c = 0.2, so by the start of the last period of the slowest
forcing (t = 60 - 2 pi / 0.3 = 39 s) they are below 2e-5 of their start; the algebraic tail
(as t^(-1-a)) is smaller still there: doubling the horizon to 120 s moves the measured amplitude
by at most 1.6e-5 relatively, and the step dt = 0.02 is within 1e-3 of the exact amplitude (both
measured at w = 0.3, 0.8, 1, 1.2, 3: python -c of the module docstring's check, run when this
test was written), far inside the 3 % asked.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy.optimize import minimize_scalar

from fomc.engine import solve
from fomc.model.problems import get_problem
from fomc.model.problems.fractional_oscillator import steady_amplitude
from fomc.search.falsify import falsify, random_search
from fomc.study.uncertainty import Distribution

ALPHA, K, A = 0.9, 1.0, 0.1
W_RANGE, C_RANGE = (0.3, 3.0), (0.2, 1.0)
HORIZON, DT = 60.0, 0.02
#: the stated budget: 24 generations of 10 scenarios
BUDGET = 240


class OscillatorModel:
    """The oscillator as a search model: quantities w and c, metric ``amplitude``."""

    metrics = ("amplitude",)

    def __init__(self) -> None:
        self.laws = (("w", Distribution("uniform", low=W_RANGE[0], high=W_RANGE[1])),
                     ("c", Distribution("uniform", low=C_RANGE[0], high=C_RANGE[1])))  # fmt: skip
        self.closed_loops = 0
        self.launches = 0

    def evaluate(self, design: pd.DataFrame) -> pd.DataFrame:
        w, c = design["w"].to_numpy(), design["c"].to_numpy()
        n = len(design)
        params = np.column_stack([np.full(n, K), c, np.full(n, A), w])
        solution = solve(get_problem("fractional_oscillator"), np.zeros((n, 2)), params,
                         alpha=ALPHA, dt=DT, t_end=HORIZON,
                         memory={"kind": "compressed", "tolerance": 1e-10})  # fmt: skip
        self.launches += 1
        self.closed_loops += n
        t, x1 = solution.t, solution.y[:, :, 0]
        amplitude = np.array([np.max(np.abs(x1[i][t >= HORIZON - 2 * np.pi / w[i]]))
                              for i in range(n)])  # fmt: skip
        status = np.where(np.asarray(solution.status) == 0, "OK", "STOPPED")
        return pd.DataFrame({"amplitude": amplitude, "status": status})


def _exact_maximum() -> tuple[float, float]:
    """The analytic maximum over the box: at the lightest damping (the amplitude falls with c at
    every w), over w by a bounded scalar search of the exact response."""
    assert steady_amplitude(ALPHA, K, 0.2, A, 1.0) > steady_amplitude(ALPHA, K, 0.3, A, 1.0)
    found = minimize_scalar(lambda w: -steady_amplitude(ALPHA, K, C_RANGE[0], A, w),
                            bounds=W_RANGE, method="bounded", options={"xatol": 1e-10})  # fmt: skip
    grid = np.linspace(*W_RANGE, 20001)
    on_grid = max(steady_amplitude(ALPHA, K, c, A, w) for c in (0.2, 0.21) for w in grid)
    assert -found.fun >= on_grid * (1 - 1e-9)  # the scalar search found the global maximum
    return float(found.x), float(-found.fun)


@pytest.fixture(scope="module")
def searches():
    model = OscillatorModel()
    result = falsify(model, objective="amplitude", budget=BUDGET, seed=3)
    baseline = random_search(OscillatorModel(), objective="amplitude", budget=BUDGET, seed=3)
    return model, result, baseline


def test_falsifier_finds_the_exact_maximum_within_its_budget(searches):
    model, result, _ = searches
    w_star, x_star = _exact_maximum()
    assert result.closed_loops <= BUDGET
    assert model.closed_loops == result.closed_loops
    assert model.launches == len(result.history)  # one batched evaluation per generation
    assert abs(result.value - x_star) <= 0.03 * x_star
    assert abs(result.worst["w"] - w_star) <= 0.05 * w_star
    assert result.worst["c"] == pytest.approx(C_RANGE[0], abs=0.02)
    # the history is of the best value so far: it never falls
    assert np.all(np.diff(result.history["best"].to_numpy()) >= 0)


def test_falsifier_beats_random_sampling_with_the_same_budget(searches):
    _, result, baseline = searches
    assert baseline.closed_loops == BUDGET >= result.closed_loops
    assert result.value > baseline.value


def test_same_seed_same_answer_and_another_seed_moves_the_points():
    first = falsify(OscillatorModel(), objective="amplitude", budget=40, seed=11)
    again = falsify(OscillatorModel(), objective="amplitude", budget=40, seed=11)
    other = falsify(OscillatorModel(), objective="amplitude", budget=40, seed=12)
    assert first.worst == again.worst and first.value == again.value
    assert first.worst != other.worst
