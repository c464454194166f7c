"""Global sensitivity (fomc.study.sensitivity): the estimators against indices known exactly (the
Ishigami function) and independently (the engine's fractional relaxation, by quadrature with
pymittagleffler), the intervals' convergence, how censored and stopped runs enter, and the
settings' checks. Every problem goes through the same fomc.study.sensitivity.analyse."""

import math

import numpy as np
import pandas as pd
import pytest

from fomc.errors import FomcInputError
from fomc.study.sensitivity import (
    Model,
    Response,
    SensitivitySettings,
    analyse,
    ishigami,
    metric_values,
    relaxation_model,
)
from fomc.study.sensitivity_settings import parse
from fomc.study.uncertainty import Distribution

ISHIGAMI_S1 = (0.3139, 0.4424, 0.0)
ISHIGAMI_ST = (0.5576, 0.4424, 0.2437)


def _inside(table, name, reference):
    low, high = table[f"{name}_low"].to_numpy(), table[f"{name}_high"].to_numpy()
    return (low <= np.asarray(reference)) & (np.asarray(reference) <= high)


def test_ishigami_indices_lie_in_their_intervals():
    result = analyse(ishigami(), SensitivitySettings(n=4096, morris=20), seed=20261215)
    table = result.sobol.set_index("quantity").loc[["x1", "x2", "x3"]]
    assert _inside(table, "S1", ISHIGAMI_S1).all(), table
    assert _inside(table, "ST", ISHIGAMI_ST).all(), table
    # the intervals are informative at this n, not merely wide
    assert (table["ST_high"] - table["ST_low"]).max() < 0.15
    assert result.evaluations == 4096 * 5 + 20 * 4
    # Morris: x1 and x3 act, and x3 only through its interaction with x1 (mu small, sigma large)
    morris = result.morris.set_index("quantity")
    assert morris.loc["x1", "mu_star"] > 1 and morris.loc["x3", "sigma"] > 1


def test_ishigami_interval_half_width_shrinks_like_one_over_sqrt_n():
    widths = []
    for n in (256, 1024, 4096):
        table = analyse(ishigami(), SensitivitySettings(n=n, morris=0), seed=7).sobol
        widths.append(np.mean(np.r_[table["S1_high"] - table["S1_low"],
                                    table["ST_high"] - table["ST_low"]]))  # fmt: skip
    for wide, narrow in zip(widths, widths[1:], strict=False):
        assert 1.4 < wide / narrow < 2.9, widths  # 2 = sqrt(4), loosely


def _relaxation_reference(x0, rate, alpha, t):
    """S1 and ST of y = x0 E_a(-lambda t^a), x0 ~ U(x0), lambda ~ U(rate), by Gauss-Legendre
    quadrature: y = x0 g(lambda) with independent factors, so V_x0 = Var x0 E[g]^2, V_lambda =
    E[x0]^2 Var g, V_both = Var x0 Var g."""
    import pymittagleffler

    nodes, weights = np.polynomial.legendre.leggauss(64)
    lam = 0.5 * (rate[1] - rate[0]) * nodes + 0.5 * (rate[1] + rate[0])
    g = pymittagleffler.mittag_leffler(-lam * t**alpha, alpha, 1.0).real
    mean_g, mean_g2 = 0.5 * weights @ g, 0.5 * weights @ g**2
    var_g = mean_g2 - mean_g**2
    mean_x, var_x = 0.5 * (x0[0] + x0[1]), (x0[1] - x0[0]) ** 2 / 12
    v_x, v_l, v_xl = var_x * mean_g**2, mean_x**2 * var_g, var_x * var_g
    total = v_x + v_l + v_xl
    return np.array([v_x, v_l]) / total, np.array([v_x + v_xl, v_l + v_xl]) / total


def test_fractional_relaxation_indices_match_quadrature():
    x0, rate, alpha, t_end = (0.5, 1.5), (0.2, 3.0), 0.8, 2.0
    model = relaxation_model(Distribution("uniform", low=x0[0], high=x0[1]),
                             Distribution("uniform", low=rate[0], high=rate[1]),
                             alpha=alpha, t_end=t_end, dt=0.01)  # fmt: skip
    result = analyse(model, SensitivitySettings(n=1024, morris=0), seed=3)
    s1, st = _relaxation_reference(x0, rate, alpha, t_end)
    table = result.sobol.set_index("quantity").loc[["x0", "lambda"]]
    assert _inside(table, "S1", s1).all(), (table, s1)
    assert _inside(table, "ST", st).all(), (table, st)
    # the reference separates the two quantities: a swapped or constant model would fail above
    assert abs(s1[0] - s1[1]) > 0.2
    assert result.sobol["stopped"].eq(0).all()


def _rows(**columns):
    base = {"status": ["OK"] * 4, "converged": [True, False, False, False],
            "convergence_time": [3.0, math.nan, math.nan, math.nan],
            "control_rms": [0.1, 1.0, 10.0, math.nan],
            "steady_state_error": [1e-3, 0.2, 0.0, math.nan],
            "control_on": [10.0, 20.0, 10.0, 10.0]}  # fmt: skip
    base.update(columns)
    return pd.DataFrame(base)


def test_never_converged_runs_enter_at_the_horizon_and_stopped_runs_at_the_worst_value():
    rows = _rows(status=["OK", "OK", "OK", "OUT_OF_BOUNDS"])
    times, stopped, censored = metric_values(rows, "convergence_time", 100.0, 25.0)
    # every never-converged run at t_end - the earliest switch-on: one value, above every time
    assert times.tolist() == [3.0, 90.0, 90.0, 90.0]
    assert stopped.tolist() == [False, False, False, True] and censored.sum() == 3
    effort, _, censored = metric_values(rows, "control_rms", 100.0, 25.0)
    assert np.allclose(effort, [-1.0, 0.0, 1.0, 1.0]) and censored.tolist() == [0, 0, 0, 1]
    error, _, _ = metric_values(rows, "steady_state_error", 100.0, 25.0)
    assert np.allclose(error, [-3.0, math.log10(0.2), -16.0, math.log10(0.2)])
    success, stopped, _ = metric_values(rows.assign(converged=[True, True, True, True]),
                                        "converged", 100.0, 25.0)  # fmt: skip
    assert success.tolist() == [1.0, 1.0, 1.0, 0.0]  # a stopped run did not converge
    # without a sampled switch-on, the cell's
    times, _, _ = metric_values(rows.drop(columns="control_on"), "convergence_time", 100.0, 25.0)
    assert times.tolist() == [3.0, 75.0, 75.0, 75.0]


def test_a_metric_that_does_not_vary_has_no_index_and_is_reported():
    law = Distribution("uniform", low=0.0, high=1.0)

    def run(design):
        flat = np.zeros(len(design))
        stopped = np.arange(len(design)) % 7 == 0
        return Response({("c", "converged"): flat}, {("c", "converged"): stopped},
                        {("c", "converged"): stopped}, len(design))  # fmt: skip

    model = Model("flat", (("a", law), ("b", law)), ("c",), ("converged",), run)
    result = analyse(model, SensitivitySettings(n=64, morris=2), seed=1)
    assert result.sobol["ST"].isna().all() and len(result.sobol) == 2
    outcome = result.outcomes.iloc[0]
    assert not outcome["varies"] and outcome["stopped"] == outcome["censored"] == 256 // 7 + 1
    assert outcome["reason"] == "every run has the value 0"


def test_the_design_follows_each_quantitys_law():
    seen = {}
    laws = (("u", Distribution("uniform", low=2.0, high=3.0)),
            ("alpha", Distribution("choice", values=(0.9, 0.95), weights=(1.0, 3.0))),
            ("z", Distribution("normal", mean=5.0, std=2.0)))  # fmt: skip

    def run(design):
        seen["design"] = design
        y = design["u"].to_numpy() + design["z"].to_numpy()
        none = np.zeros(len(y), dtype=bool)
        return Response({("g", "y"): y}, {("g", "y"): none}, {("g", "y"): none}, len(y))

    analyse(Model("laws", laws, ("g",), ("y",), run), SensitivitySettings(n=1024, morris=4), 5)
    design = seen["design"]
    assert len(design) == 1024 * 5 + 4 * 4
    assert design["u"].between(2.0, 3.0).all()
    assert set(design["alpha"]) == {0.9, 0.95}
    assert abs((design["alpha"] == 0.95).mean() - 0.75) < 0.03
    assert abs(design["z"].mean() - 5.0) < 0.1 and abs(design["z"].std() - 2.0) < 0.1


@pytest.mark.parametrize("key, value, allowed", [
    ("n", 100, "power of 2"), ("n", 32, "[64,"), ("n", 2**40, "[64,"), ("n", True, "integer"),
    ("n", 256.0, "integer"), ("n", "256", "integer"), ("n", 10**400, "integer"),
    ("metrics", ["nope"], "metric among"), ("metrics", [], "non-empty"),
    ("metrics", ["converged", "converged"], "once"), ("metrics", [1], "names"),
    ("confidence", math.nan, "[0.5, 1)"), ("confidence", 1.0, "[0.5, 1)"),
    ("confidence", "high", "[0.5, 1)"), ("levels", 3, "even"), ("morris", -1, "[0,"),
    ("resamples", 10, "[100,"), ("seed", -5, "integer"), ("bogus", 1, "a key among"),
])  # fmt: skip
def test_bad_settings_are_one_error_naming_the_field(key, value, allowed):
    with pytest.raises(FomcInputError) as caught:
        parse({key: value}, "analysis.sensitivity.")
    assert caught.value.field == f"analysis.sensitivity.{key}"
    assert allowed in str(caught.value) and "\n" not in str(caught.value)
