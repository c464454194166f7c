"""A trajectory's result is bitwise the same alone and anywhere in a large batch."""

import numpy as np
import pytest
from conftest import same_bits

from fomc.engine import solve
from fomc.model.problems import get_problem
from fomc.model.problems.delayed_duffing9 import params_for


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
        # bitwise: the bit patterns, not allclose
        assert same_bits(alone.y[0], together.y[position]), position
        assert same_bits(alone.final_state[0], together.final_state[position])
    # and the rows really differ from each other (the batch is not one trajectory repeated)
    assert np.unique(together.final_state[:, 0]).size == batch


def test_repeated_runs_are_bitwise_identical(rng):
    problem = get_problem("duffing_open_loop")
    initial = np.array(problem.default_initial_state) + rng.uniform(-0.1, 0.1, size=(64, 2))
    runs = [
        solve(problem, initial, problem.default_params, alpha=0.98, dt=0.01, t_end=40.0)
        for _ in range(2)
    ]
    assert same_bits(runs[0].y, runs[1].y)


def test_batch_split_into_chunks_gives_the_same_numbers(rng):
    problem = get_problem("duffing_open_loop")
    initial = np.array(problem.default_initial_state) + rng.uniform(-0.1, 0.1, size=(40, 2))
    grid = dict(alpha=0.9, dt=0.01, t_end=20.0)
    whole = solve(problem, initial, problem.default_params, **grid)
    parts = [
        solve(problem, chunk, problem.default_params, **grid)
        for chunk in np.split(initial, [7, 30])
    ]
    assert same_bits(whole.y, np.concatenate([part.y for part in parts]))


# A one-cell study whose tracking error is to each sampled plant's own orbit (the batched Newton
# of fomc.orbits.harmonic_balance, run per chunk): its table must not depend on the chunk size.
OWN_REFERENCE_STUDY = {
    "study": {"name": "own-reference", "seed": 11, "trajectories": 7},
    "plant": {"system": "duffing", "alpha": 0.98, "harmonics": 16},
    "time": {"dt": 0.01, "t_end": "4T", "control_on": "1T"},
    "uncertainty": {
        "theta": {"distribution": "uniform", "relative": 0.1},
        "initial_state": {"distribution": "uniform", "low": [-1.0, -1.0], "high": [1.0, 1.0]},
    },
    "controllers": {"adaptive": {"kind": "adaptive"}, "linear": {"kind": "linear"}},
    "metrics": {"tolerance": 0.05, "steady_window": "1T", "reference": "own"},
    "engine": {"memory": {"kind": "compressed", "tolerance": 1e-10}, "samples": 0},
}


@pytest.fixture(scope="module")
def own_reference_tables(tmp_path_factory):
    """The study's table for chunk sizes 7 (one chunk), 1 and 3."""
    import copy

    import pandas as pd

    from fomc.study.config import study_from_mapping
    from fomc.study.run import TABLE, run_study

    tables = {}
    for chunk in (7, 1, 3):
        data = copy.deepcopy(OWN_REFERENCE_STUDY)
        data["engine"]["chunk"] = chunk
        out = tmp_path_factory.mktemp(f"chunk{chunk}")
        run_study(study_from_mapping(data), out)
        tables[chunk] = pd.read_parquet(out / TABLE)
    return tables


def test_study_table_with_own_references_is_bitwise_the_same_for_every_chunk_size(
    own_reference_tables,
):
    import pandas as pd

    whole = own_reference_tables[7]
    assert whole["reference_found"].all() and whole["steady_state_error"].notna().all()
    for chunk in (1, 3):
        pd.testing.assert_frame_equal(own_reference_tables[chunk], whole, check_exact=True)


def test_the_table_holds_the_maximum_the_convergence_rule_uses(own_reference_tables):
    """The steady window (the last T) starts after t_on = T: a row has converged exactly when the
    maximum of its error over the window is below the tolerance, and max >= RMS."""
    table = own_reference_tables[7]
    tolerance = OWN_REFERENCE_STUDY["metrics"]["tolerance"]
    for time, rms, largest in (
        ("convergence_time", "steady_state_error", "steady_state_error_max"),
        ("periodicity_time", "periodicity_error", "periodicity_error_max"),
    ):
        converged = table[time].notna().to_numpy()
        assert np.array_equal(converged, (table[largest] < tolerance).to_numpy()), time
        assert (table[largest] >= table[rms]).all(), time
    assert np.array_equal(table["converged"], table["steady_state_error_max"] < tolerance)
    assert 0 < table["converged"].sum() < len(table)  # both outcomes occur


def test_in_kernel_metrics_with_per_row_references_do_not_depend_on_the_batch():
    """The observer's reference series is each trajectory's own (a list of orbits): a trajectory's
    observed values are bitwise the same alone as in the batch."""
    from conftest import perturbed_duffing_loops

    from fomc.metrics import in_kernel as loop_metrics
    from fomc.model.controllers.linear import Linear
    from fomc.model.loop import run_loop
    from fomc.orbits.harmonic_balance import solve_harmonic_balance_batch

    plant, period, delay_steps, orbit, inputs = perturbed_duffing_loops(
        4, 3, x0_spread=0.3, theta_spread=0.05, tone=(0.05, 1.5, 0.1), t_end=30.0
    )
    own = solve_harmonic_balance_batch(
        plant, orbit.coefficients[0], period=period, alpha=inputs["alpha"],
        thetas=inputs["theta"], constants=plant.constants,
    )  # fmt: skip
    own[2] = None  # a row without a reference, between rows with one
    settings = loop_metrics.MetricSettings(0.05, delay_steps)
    together = run_loop(plant, Linear(), observe=loop_metrics.LoopMetrics(settings, own), **inputs)
    for b in range(4):
        row = {
            **inputs, "initial_states": inputs["initial_states"][b : b + 1],
            "theta": inputs["theta"][b : b + 1], "disturbances": inputs["disturbances"][b : b + 1],
        }  # fmt: skip
        observe = loop_metrics.LoopMetrics(settings, [own[b]])
        alone = run_loop(plant, Linear(), observe=observe, **row)
        assert same_bits(alone.observed[0], together.observed[b]), b
    assert np.unique(together.observed[:, loop_metrics.NAMES.index("steady_tracking_sq")]).size == 4
