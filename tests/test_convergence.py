"""D^a y = -lambda y against the exact solution y(t) = E_a(-lambda t^a) (pymittagleffler).

What the theory gives for this scheme and this solution: the fractional Adams method converges with
order 1 + a when D^a y is smooth (Diethelm, Ford & Freed 2004, "Detailed error analysis for a
fractional Adams method", Numer. Algorithms 36). Here D^a y = -lambda y behaves like
1 - lambda t^a / Gamma(1 + a) near 0: not smooth at t = 0. The singular behaviour is confined to the
first steps, whose local error decays with its own rate; the global error at a fixed time t > 0 is
still O(h^(1 + a)), which is what we assert at t = 1 (it is 2 for a = 1, the trapezoidal PECE). The
maximum error over [0, 1] sits at the first steps and converges more slowly, so it is not asserted.
Measured by this test (h = 2^-6 .. 2^-10, fitted slope at t = 1):
a = 0.3: 1.40 (pre-asymptotic, falling towards 1.3), 0.5: 1.52, 0.8: 1.79, 0.98: 1.98, 1.0: 2.00.
"""

import numpy as np
import pymittagleffler
import pytest

from fomc.engine import solve
from fomc.model.problems import get_problem

STEPS = [2.0**-m for m in range(6, 11)]


def _error_at(alpha: float, dt: float, rate: float, t_end: float = 1.0) -> float:
    solution = solve(get_problem("relaxation"), [1.0], [rate], alpha=alpha, dt=dt, t_end=t_end)
    exact = pymittagleffler.mittag_leffler(-rate * t_end**alpha, alpha, 1.0).real
    assert solution.t[-1] == pytest.approx(t_end)
    return abs(solution.y[0, -1, 0] - exact)


@pytest.mark.parametrize("alpha", [0.3, 0.5, 0.8, 0.98, 1.0])
def test_observed_order_matches_one_plus_alpha(alpha):
    errors = np.array([_error_at(alpha, dt, rate=1.0) for dt in STEPS])
    slope = np.polyfit(np.log(STEPS), np.log(errors), 1)[0]
    assert 1.0 + alpha - 0.12 <= slope <= 1.0 + alpha + 0.15, (alpha, slope, errors)
    # the errors fall at every refinement, and the finest is small in absolute terms
    assert np.all(np.diff(errors) < 0)
    assert errors[-1] < 5e-6


def test_vector_state_and_batch_of_rates_converge_alike():
    """A batch of rates and a 3-component state: each component is the scalar solution."""
    from fomc.model.problems.relaxation import relaxation_problem

    rates = np.array([[0.5], [1.0], [2.0]])
    solution = solve(
        relaxation_problem(3), np.ones((3, 3)), rates, alpha=0.7, dt=2.0**-9, t_end=1.0
    )
    exact = pymittagleffler.mittag_leffler(-rates[:, 0], 0.7, 1.0).real
    np.testing.assert_allclose(
        solution.final_state, np.repeat(exact[:, None], 3, axis=1), atol=2e-5
    )
