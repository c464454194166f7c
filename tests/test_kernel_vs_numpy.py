"""The Taichi kernel against the NumPy implementation of the same scheme (fomc.engine.reference).

Same weights and the same arithmetic up to summation order and fast-math contraction, so the two
agree to round-off: a few ulp per step, grown by the dynamics over the run.
"""

import numpy as np
import pytest
from conftest import RECORDED_INPUT

from fomc.engine import solve, solve_reference
from fomc.model.problems import get_problem
from fomc.model.problems.delayed_duffing9 import params_for


def _compare(problem, initial, params, tolerance, **grid):
    ours = solve(problem, initial, params, **grid)
    _, reference = solve_reference(problem, initial, params, **grid)
    scale = max(1.0, np.max(np.abs(reference)))
    difference = np.max(np.abs(ours.y[0] - reference)) / scale
    assert difference < tolerance, difference
    return difference


@pytest.mark.parametrize("alpha", [0.3, 0.98, 1.0])
def test_relaxation(alpha):
    _compare(get_problem("relaxation"), [1.0], [1.5], 1e-14, alpha=alpha, dt=0.01, t_end=10.0)


@pytest.mark.parametrize("corrector_iterations", [1, 3])
def test_duffing_open_loop(corrector_iterations):
    problem = get_problem("duffing_open_loop")
    _compare(
        problem, problem.default_initial_state, problem.default_params, 1e-11,
        alpha=0.9, dt=0.01, t_end=10.0, corrector_iterations=corrector_iterations,
    )  # fmt: skip


def test_nine_state_system_with_delayed_arguments():
    problem = get_problem("delayed_duffing9")
    dt = 0.01
    _compare(
        problem, problem.default_initial_state, params_for(dt), 1e-11,
        alpha=0.98, dt=dt, t_end=20.0,
    )  # fmt: skip


def test_recorded_auxiliary_signal_read_with_a_delay():
    """u is recorded per step (aux channel) and read back as u(t - D dt) by the right side."""
    _compare(RECORDED_INPUT, [0.3, -0.2], [0.8, 40.0], 1e-12, alpha=0.95, dt=0.025, t_end=15.0)


def test_the_reference_notices_a_read_beyond_max_delay():
    """A right side reading further back than max_delay gets NaN from the reference, so such a
    bug fails the cross-check rather than passing by luck (the ring would hold stale values)."""
    _, reference = solve_reference(
        RECORDED_INPUT, [0.3, -0.2], [0.8, 80.0], alpha=0.95, dt=0.025, t_end=5.0
    )
    assert np.isnan(reference[-1]).all()
