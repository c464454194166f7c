"""The report's statistics against values computed independently."""

import math

import numpy as np
import pytest
from scipy import stats as scipy_stats

from fomc.report import stats


@pytest.mark.parametrize("successes, trials", [(0, 20), (3, 20), (10, 20), (20, 20), (412, 500)])
def test_wilson_interval_matches_its_closed_form_and_statsmodels_values(successes, trials):
    p, low, high = stats.wilson(successes, trials)
    z = scipy_stats.norm.ppf(0.975)
    # the Wilson interval solves |p - q| = z sqrt(q (1 - q) / n) for q
    for bound in (low, high):
        if 0.0 < bound < 1.0:
            assert abs(abs(p - bound) - z * math.sqrt(bound * (1 - bound) / trials)) < 1e-12
    assert low <= p <= high
    # a textbook value (Newcombe 1998, table I: 81/263 -> 0.2553, 0.3662)
    _, low_81, high_81 = stats.wilson(81, 263)
    assert low_81 == pytest.approx(0.2553, abs=1e-4) and high_81 == pytest.approx(0.3662, abs=1e-4)


def test_wilson_coverage_is_near_95_percent():
    rng = np.random.default_rng(1)
    for p_true in (0.05, 0.5, 0.9):
        draws = rng.binomial(100, p_true, size=4000)
        covered = np.mean([stats.wilson(k, 100)[1] <= p_true <= stats.wilson(k, 100)[2]
                           for k in draws])  # fmt: skip
        assert 0.92 <= covered <= 0.98, (p_true, covered)


def test_censored_quantiles_count_never_as_infinity():
    values = [1.0, 2.0, np.nan, np.nan, np.nan]
    q = stats.quantiles(values, (0.2, 0.4, 0.5, 0.9))
    assert list(q[:2]) == [1.0, 2.0] and np.isinf(q[2]) and np.isinf(q[3])


def test_bootstrap_interval_of_the_median_covers_it_and_is_seeded():
    rng = np.random.default_rng(2)
    values = rng.exponential(size=400)  # median ln 2
    low, high = stats.bootstrap_median(values, seed=5)
    assert low < np.median(values) < high
    assert low < math.log(2) < high
    assert stats.bootstrap_median(values, seed=5) == (low, high)


def test_sample_sizes():
    assert stats.hoeffding_size(0.02) == 4612  # ln(40) / (2 * 0.02^2)
    n = stats.wilson_size(0.5, 0.02)
    assert stats.wilson(n // 2, n)[2] - stats.wilson(n // 2, n)[1] <= 0.04 + 1e-12
    assert 2300 < n < 2500  # the normal approximation: 1.96^2 / (4 * 0.02^2) = 2401


def test_paired_comparison():
    first = np.array([1.0, 2.0, np.nan, 4.0, np.nan] * 4)
    second = np.array([2.0, 1.0, 3.0, np.nan, np.nan] * 4)
    result = stats.paired(first, second, seed=1)
    assert result["first_better"] == pytest.approx(0.4)  # 1 < 2 and 4 < never
    assert result["second_better"] == pytest.approx(0.4)
    assert result["ties"] == pytest.approx(0.2)  # never and never
    assert result["both_finite"] == 8
    rng = np.random.default_rng(3)
    a = rng.normal(0, 1, 300)
    shifted = stats.paired(a, a + 0.5, seed=2)
    assert shifted["wilcoxon_p"] < 1e-6
    assert shifted["median_difference_low"] <= -0.5 <= shifted["median_difference_high"]


# --- bootstrap streams keyed by (seed, cell, controller, metric) ---------------------------------

def _synthetic_table():
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent))
    import report_tables

    # many trajectories: the bootstrap bounds then move with the stream (with few, the same order
    # statistic is the 2.5 % point of almost every stream, and a changed seed could go unseen)
    return report_tables.table(cells=3, trajectories=400, controllers=("adaptive", "linear",
                                                                        "pyragas"))  # fmt: skip


def _intervals(frame):
    return frame[[c for c in frame.columns if c.endswith(("_low", "_high"))]]


def test_adding_a_column_or_a_metric_changes_no_interval():
    import pandas as pd

    from fomc.report import aggregate

    table = _synthetic_table()
    before = aggregate.summary(table, seed=11)
    # a new table column, and a new sweep-like (dotted) column that the summary copies first
    wider = table.assign(extra_column=1.0, **{"plant.extra_axis": 1.0})
    after = aggregate.summary(wider, seed=11)
    pd.testing.assert_frame_equal(_intervals(before), _intervals(after), check_exact=True)
    # a table without the maximum (an old store) has the same intervals for the other metrics
    older = aggregate.summary(table.drop(columns=["steady_state_error_max",
                                                  "periodicity_error_max"]), seed=11)
    pd.testing.assert_frame_equal(_intervals(older), _intervals(before)[_intervals(older).columns],
                                  check_exact=True)  # fmt: skip
    for build in (aggregate.paired, lambda t, seed: aggregate.robustness(
            t, "uncertainty.disturbance.amplitude.high", seed)):  # fmt: skip
        pd.testing.assert_frame_equal(_intervals(build(table, seed=11)),
                                      _intervals(build(wider, seed=11)), check_exact=True)


def test_the_same_cell_controller_and_metric_give_the_same_interval():
    import pandas as pd

    from fomc.report import aggregate

    table = _synthetic_table()
    full = aggregate.summary(table, seed=5).set_index(["cell", "controller"])
    # one cell alone, its controllers in another order: the same streams, the same intervals
    alone = table[table["cell"] == 2]
    alone = pd.concat([alone[alone["controller"] == c] for c in ("pyragas", "linear", "adaptive")])
    part = aggregate.summary(alone, seed=5).set_index(["cell", "controller"])
    pd.testing.assert_frame_equal(_intervals(part), _intervals(full).loc[part.index],
                                  check_exact=True)  # fmt: skip
    # and a different seed, or another metric of the same values, is another stream
    other = aggregate.summary(table, seed=6).set_index(["cell", "controller"])
    assert not _intervals(other).equals(_intervals(full))
    streams = {aggregate._seed(5, "summary", cell, controller, metric)
               for cell in (0, 1) for controller in ("adaptive", "linear")
               for metric in aggregate.METRICS}  # fmt: skip
    assert len(streams) == 2 * 2 * len(aggregate.METRICS)


def test_the_seed_key_is_stable_across_runs_and_types():
    import numpy as np

    from fomc.report import aggregate

    # a fixed value: the stream of (seed 0, summary, cell 1, adaptive, convergence_time) must not
    # move between Python processes (no hash randomisation) or fomc versions
    assert aggregate._seed(0, "summary", 1, "adaptive", "convergence_time") == \
        aggregate._seed(0, "summary", np.int64(1), "adaptive", "convergence_time")  # fmt: skip
    assert aggregate._seed(3, "robustness", "x", 0.2, "linear", "e") == \
        aggregate._seed(3, "robustness", "x", np.float64(0.2), "linear", "e")  # fmt: skip
    assert aggregate._seed(0, "summary", 1, "adaptive", "convergence_time") == 2904593123
