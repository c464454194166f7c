"""The open-loop FO Duffing oscillator against pycaputo's PECE, an independent implementation.

Both implement the same Diethelm-Ford-Freed PECE on the same grid, so they must agree far below the
scheme's own error. They differ only in rounding: pycaputo evaluates the printed weight formulas
(cancellation of order eps k^2 in the corrector weights), fomc the stable forms, the summation order
differs, and fomc's kernel is compiled with fast-math. The oscillator is chaotic, so rounding
differences grow roughly like exp(lambda t); over [0, 20] s (before the ensemble spread of the
example run opens, about t = 20 s) the measured difference is 8e-12 (a = 0.98, dt = 0.005). We
assert 1e-9: three orders above what we measured, six below the scheme's error at this step.
"""

import numpy as np
import pytest

pycaputo = pytest.importorskip("pycaputo")
from pycaputo.controller import make_fixed_controller  # noqa: E402
from pycaputo.derivatives import CaputoDerivative  # noqa: E402
from pycaputo.events import StepCompleted  # noqa: E402
from pycaputo.fode import caputo  # noqa: E402
from pycaputo.stepping import evolve  # noqa: E402

from fomc.engine import solve  # noqa: E402
from fomc.engine.reference import rhs_function  # noqa: E402
from fomc.model.problems import get_problem  # noqa: E402


def _pycaputo_pece(problem, alpha, dt, t_end):
    method = caputo.PECE(
        ds=(CaputoDerivative(alpha),) * problem.n_state,
        control=make_fixed_controller(dt, tstart=0.0, tfinal=t_end),
        source=rhs_function(problem, problem.default_params),
        y0=(np.array(problem.default_initial_state),),
        corrector_iterations=1,
    )
    times, states = [], []
    for event in evolve(method, dtinit=dt):
        if isinstance(event, StepCompleted):
            times.append(event.t)
            states.append(event.y.copy())
    return np.array(times), np.array(states)


def test_duffing_open_loop_agrees_with_pycaputo():
    problem = get_problem("duffing_open_loop")
    alpha, dt, t_end = 0.98, 0.005, 20.0
    ours = solve(
        problem, problem.default_initial_state, problem.default_params,
        alpha=alpha, dt=dt, t_end=t_end,
    )  # fmt: skip
    times, theirs = _pycaputo_pece(problem, alpha, dt, t_end)
    steps = np.round(times / dt).astype(int)
    np.testing.assert_allclose(times, steps * dt, atol=1e-9)  # same grid
    assert steps[-1] == ours.n_steps
    difference = np.max(np.abs(ours.y[0, steps] - theirs))
    assert difference < 1e-9, difference
    # and the trajectory is not trivial: it moves by O(1)
    assert np.ptp(ours.y[0, :, 0]) > 1.0
