"""Per-trajectory status: one diverging trajectory never spoils its batch."""

import numpy as np
import pytest
from conftest import BLOW_UP, BLOW_UP_SINGULAR, same_bits

from fomc.engine import Status, solve
from fomc.engine.status import describe

GRID = dict(alpha=0.8, dt=0.01, t_end=3.0)


def test_blow_up_is_flagged_and_neighbours_are_untouched():
    # c y0 = 2 blows up before t = 3; c y0 = -1 decays
    rows = np.array([[-1.0], [2.0], [-1.0]])
    batch = solve(BLOW_UP, [[1.0], [1.0], [1.0]], rows, state_bound=1e3, **GRID)
    assert list(batch.status) == [Status.OK, Status.OUT_OF_BOUNDS, Status.OK]
    assert 0 < batch.steps_completed[1] < batch.n_steps
    assert batch.steps_completed[0] == batch.n_steps
    # the saved series stops (NaN) after the last accepted step, with no NaN before it
    stopped = batch.steps_completed[1]
    assert np.isfinite(batch.y[1, : stopped + 1, 0]).all()
    assert np.isnan(batch.y[1, stopped + 1 :, 0]).all()
    assert abs(batch.final_state[1, 0]) <= 1e3
    alone = solve(BLOW_UP, [1.0], [-1.0], state_bound=1e3, **GRID)
    assert same_bits(alone.y[0], batch.y[2])
    assert batch.status_counts() == {"OK": 2, "OUT_OF_BOUNDS": 1}


def test_non_finite_state_is_flagged_when_no_bound_stops_it_first():
    batch = solve(BLOW_UP, [[1.0], [1.0]], [[-1.0], [5.0]], state_bound=float("inf"), **GRID)
    assert batch.status[0] == Status.OK
    assert batch.status[1] == Status.NON_FINITE
    assert np.isfinite(batch.final_state[1]).all()  # the last accepted state is kept


def test_problem_specific_singularity_gets_its_own_status():
    batch = solve(BLOW_UP_SINGULAR, [[0.5], [0.5]], [[-1.0], [3.0]], **GRID)
    assert list(batch.status) == [Status.OK, Status.SINGULAR]
    assert abs(batch.final_state[1, 0]) < 1.0
    assert describe(16) == "SINGULAR" and describe(42) == "PROBLEM_42"


def test_initial_state_outside_the_bound_stops_at_step_zero():
    batch = solve(BLOW_UP, [[10.0]], [[-1.0]], state_bound=5.0, **GRID)
    assert batch.status[0] == Status.OUT_OF_BOUNDS
    assert batch.steps_completed[0] == 0


@pytest.mark.parametrize("status", list(Status))
def test_every_status_explains_itself(status):
    assert status.message
