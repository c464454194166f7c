"""A trajectory's result is bitwise the same alone and anywhere in a large batch."""

import numpy as np

from fomc.engine import solve
from fomc.problems import get_problem
from fomc.problems.delayed_duffing9 import params_for


def test_trajectory_is_bitwise_identical_alone_and_in_a_batch_of_300(rng):
    problem = get_problem("delayed_duffing9")
    dt, t_end, batch = 0.01, 12.0, 300
    base = np.array(problem.default_initial_state)
    initial = base + rng.uniform(-0.2, 0.2, size=(batch, problem.n_state))
    params = np.tile(params_for(dt), (batch, 1))
    params[:, 0] = rng.uniform(0.0, 1.5, size=batch)  # other parameters in every row
    together = solve(problem, initial, params, alpha=0.98, dt=dt, t_end=t_end)
    assert together.ok.all()
    for position in (0, 1, 137, batch - 1):
        alone = solve(problem, initial[position], params[position], alpha=0.98, dt=dt, t_end=t_end)
        # bitwise: array_equal, not allclose
        assert np.array_equal(alone.y[0], together.y[position]), position
        assert np.array_equal(alone.final_state[0], together.final_state[position])
    # and the rows really differ from each other (the batch is not one trajectory repeated)
    assert np.unique(together.final_state[:, 0]).size == batch


def test_repeated_runs_are_bitwise_identical(rng):
    problem = get_problem("duffing_open_loop")
    initial = np.array(problem.default_initial_state) + rng.uniform(-0.1, 0.1, size=(64, 2))
    runs = [
        solve(problem, initial, problem.default_params, alpha=0.98, dt=0.01, t_end=40.0)
        for _ in range(2)
    ]
    assert np.array_equal(runs[0].y, runs[1].y)


def test_batch_split_into_chunks_gives_the_same_numbers(rng):
    problem = get_problem("duffing_open_loop")
    initial = np.array(problem.default_initial_state) + rng.uniform(-0.1, 0.1, size=(40, 2))
    grid = dict(alpha=0.9, dt=0.01, t_end=20.0)
    whole = solve(problem, initial, problem.default_params, **grid)
    parts = [
        solve(problem, chunk, problem.default_params, **grid)
        for chunk in np.split(initial, [7, 30])
    ]
    assert np.array_equal(whole.y, np.concatenate([part.y for part in parts]))
