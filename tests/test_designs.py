"""Per-quantity uncertainty and designs: each law draws what it says, the Latin hypercube and
Sobol' designs are scipy.stats.qmc's, a fixed quantity is its value exactly, the compact form is
shorthand for its spelled-out laws, and the validation of every law names its dotted path."""

import copy
import inspect
import math

import numpy as np
import pytest
from scipy import stats
from scipy.stats import qmc

from fomc.model.plants import get_plant
from fomc.study.config import StudyErrors, study_from_mapping
from fomc.study.designs import DESIGN_KEY, design_generator
from fomc.study.sampling import sample, values

DUFFING = get_plant("duffing")

BASE = {
    "study": {"name": "laws", "seed": 11, "trajectories": 8},
    "plant": {"system": "duffing", "alpha": 0.98, "harmonics": 16},
    "time": {"dt": 0.02, "t_end": "4T", "control_on": "1T"},
    "controllers": {"adaptive": {"kind": "adaptive"}, "linear": {"kind": "linear"}},
    "metrics": {"tolerance": 0.05, "steady_window": "1T"},
    "engine": {"chunk": 4, "samples": 0},
}

#: One law per quantity, every kind (the laws' own definitions are in LAWS_SCIPY).
LAWS = {
    "theta1": {"distribution": "uniform", "low": -1.2, "high": -0.8},
    "theta2": {"distribution": "uniform", "relative": 0.2},
    "theta3": {"distribution": "normal", "mean": 0.15, "std": 0.02},
    "theta4": {"distribution": "normal", "relative": 0.1},
    "x0_1": {"distribution": "truncated-normal", "mean": 0.2, "std": 0.5, "low": -0.5,
             "high": 1.0},
    "x0_2": {"distribution": "lognormal", "median": 0.5, "sigma": 0.3},
    "disturbance1_amplitude": {"distribution": "choice", "values": [0.0, 0.1, 0.3],
                               "weights": [1.0, 2.0, 1.0]},
}  # fmt: skip

#: The same laws as scipy distributions (what each law is defined to be).
LAWS_SCIPY = {
    "theta1": stats.uniform(-1.2, 0.4),
    "theta2": stats.uniform(1.0 * 0.8, 1.0 * 0.4),  # nominal 1 (1 + U(-0.2, 0.2))
    "theta3": stats.norm(0.15, 0.02),
    "theta4": stats.norm(0.3, 0.3 * 0.1),  # nominal 0.3 (1 + N(0, 0.1))
    "x0_1": stats.truncnorm((-0.5 - 0.2) / 0.5, (1.0 - 0.2) / 0.5, loc=0.2, scale=0.5),
    "x0_2": stats.lognorm(0.3, scale=0.5),
}


def study(quantities=None, design=None, **tables):
    data = copy.deepcopy(BASE)
    data["uncertainty"] = {}
    if quantities is not None:
        data["uncertainty"]["quantities"] = quantities
    if design is not None:
        data["uncertainty"]["design"] = design
    data.update(copy.deepcopy(tables))
    return data


def _drawn(design: str, n: int) -> dict:
    data = study(LAWS, design)
    data["study"]["trajectories"] = n
    cell = study_from_mapping(data).cells[0]
    return values(data["study"]["seed"], cell, np.arange(n))


@pytest.mark.parametrize("design", ["monte-carlo", "sobol", "latin-hypercube"])
def test_each_law_draws_what_it_says(design):
    """n = 4000 values of each law, against its definition: bounds, mean and variance, and a
    Kolmogorov-Smirnov test at level 0.001 (fixed seed: the same numbers every run). Its power:
    the critical distance at n = 4000 is 1.95 / sqrt(n) = 0.031, so a law whose CDF is 0.045 or
    more away anywhere (a uniform 10 % too wide, a normal with its mean moved by 0.12 std) is
    rejected with probability > 0.99; the test checks this on the same draws (a wrong law is
    rejected). The QMC designs spread their points more evenly than random ones: they pass the same
    tests by a wider margin."""
    n = 4000
    drawn = _drawn(design, n)
    for name, law in LAWS_SCIPY.items():
        x = drawn[name]
        low, high = law.support()
        assert np.all((x >= low) & (x <= high)), name
        assert abs(x.mean() - law.mean()) < 5 * law.std() / math.sqrt(n), name
        assert x.var() == pytest.approx(law.var(), rel=0.15), name
        assert stats.kstest(x, law.cdf).pvalue > 1e-3, name
    # the power, shown: the same draws against a law 0.05 away are rejected
    wrong = stats.uniform(-1.2 - 0.02, 0.4 + 0.04)  # theta1's uniform, 10 % wider
    assert stats.kstest(drawn["theta1"], wrong.cdf).pvalue < 1e-3
    shifted = stats.norm(0.15 + 0.12 * 0.02, 0.02)
    assert stats.kstest(drawn["theta3"], shifted.cdf).pvalue < 1e-3
    # the relative uniform's bounds are nominal (1 +- r) and the choice takes its values only,
    # at its weights' rates (binomial: 5 standard deviations)
    assert drawn["theta2"].min() >= 0.8 and drawn["theta2"].max() <= 1.2
    choice = drawn["disturbance1_amplitude"]
    assert set(np.unique(choice)) <= {0.0, 0.1, 0.3}
    for value, p in ((0.0, 0.25), (0.1, 0.5), (0.3, 0.25)):
        share = np.mean(choice == value)
        assert abs(share - p) < 5 * math.sqrt(p * (1 - p) / n), (value, share)


def test_a_truncated_normal_and_a_lognormal_stay_in_their_range_at_the_extremes():
    """An inverse-CDF input of exactly 0 or 1 - 2^-53 gives a finite value in the range."""
    from fomc.study.uncertainty import Distribution

    truncated = Distribution("truncated-normal", mean=0.0, std=1.0, low=3.0, high=3.5)
    ends = truncated.ppf(np.array([0.0, 0.5, 1.0 - 2.0**-53]))
    assert np.all((ends >= 3.0) & (ends <= 3.5)) and np.all(np.isfinite(ends))
    lognormal = Distribution("lognormal", median=2.0, sigma=0.5)
    low, high = lognormal.support()
    assert 0 < low < 2.0 < high < 2.0 * math.exp(0.5 * 8.3)
    assert np.all(np.isfinite(lognormal.ppf(np.array([0.0, 1.0]))))


_RNG = "rng" if "rng" in inspect.signature(qmc.Sobol.__init__).parameters else "seed"


@pytest.mark.parametrize("design, engine", [
    ("sobol", lambda d, rng: qmc.Sobol(d, scramble=True, **{_RNG: rng})),
    ("latin-hypercube", lambda d, rng: qmc.LatinHypercube(d, scramble=True, **{_RNG: rng})),
])  # fmt: skip
def test_the_qmc_designs_are_scipy_s_for_the_same_seed(design, engine):
    """The points scipy.stats.qmc gives for the whole n, keyed by SeedSequence([seed, cell],
    spawn_key=(DESIGN_KEY,)), through each quantity's inverse CDF, are the values of every chunk,
    bit for bit (whatever rows a chunk takes), in the canonical order of the quantities."""
    n = 40
    data = study(LAWS, design)
    data["study"]["trajectories"] = n
    data["sweep"] = {"plant.alpha": [0.97, 0.98]}  # two cells: two designs
    parsed = study_from_mapping(data)
    for cell in parsed.cells:
        rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(
            [parsed.seed, cell.index], spawn_key=(DESIGN_KEY,))))  # fmt: skip
        drawn = cell.uncertainty.drawn
        assert [q.name for q, _ in drawn] == list(LAWS)  # the canonical order
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            points = engine(len(drawn), rng).random(n)
        expected = {q.name: law.ppf(points[:, k]) for k, (q, law) in enumerate(drawn)}
        for start, stop in ((0, n), (0, 7), (7, 23), (23, 40), (39, 40)):
            got = values(parsed.seed, cell, np.arange(start, stop))
            for name in LAWS:
                assert got[name].tobytes() == expected[name][start:stop].tobytes(), (name, start)
    assert design_generator(parsed.seed, 0).random() != np.random.Generator(
        np.random.PCG64(np.random.SeedSequence([parsed.seed, 0, 0]))).random()  # not trajectory 0's


def test_a_fixed_quantity_is_its_value_exactly():
    """Fixed (by the compact form's default, a number, { distribution = "fixed" }, a relative
    law of width 0) in Monte Carlo and in a Sobol' design: the nominal value, bit for bit."""
    quantities = {
        "theta1": {"distribution": "fixed", "value": -1.0},
        "theta2": 1.0,
        "theta3": {"distribution": "uniform", "relative": 0.0},
        "x0_1": {"distribution": "uniform", "low": -1.0, "high": 1.0},  # one drawn quantity
    }
    for design in ("monte-carlo", "sobol", "latin-hypercube"):
        parsed = study_from_mapping(study(quantities, design))
        scenarios = sample(parsed.seed, parsed.cells[0], np.arange(8))
        for j in range(4):  # theta4: the compact form's default (no law: nominal)
            assert np.all(scenarios.theta[:, j] == DUFFING.theta[j]), (design, j)
        assert np.all(scenarios.initial_state[:, 1] == DUFFING.initial_state[1])
        assert np.all(scenarios.disturbance == 0.0)
        assert len(np.unique(scenarios.initial_state[:, 0])) == 8


def test_the_compact_form_is_shorthand_for_its_laws():
    """The compact tables and the same laws spelled out quantity by quantity: the same resolved
    study (digest) and the same draws, bit for bit."""
    compact = study()
    compact["uncertainty"] = {
        "theta": {"distribution": "uniform", "relative": 0.1},
        "initial_state": {"distribution": "normal", "mean": [0.0, 0.1], "std": [0.5, 0.2]},
        "disturbance": {"components": 1, "amplitude": {"distribution": "uniform", "low": 0.0,
                                                       "high": 0.2},
                        "frequency": 2.0, "phase": {"distribution": "uniform", "low": 0.0,
                                                    "high": 6.28}},
    }  # fmt: skip
    spelled = study({
        **{f"theta{j + 1}": {"distribution": "uniform", "relative": 0.1} for j in range(4)},
        "x0_1": {"distribution": "normal", "mean": 0.0, "std": 0.5},
        "x0_2": {"distribution": "normal", "mean": 0.1, "std": 0.2},
        "disturbance1_amplitude": {"distribution": "uniform", "low": 0.0, "high": 0.2},
        "disturbance1_frequency": 2.0,
        "disturbance1_phase": {"distribution": "uniform", "low": 0.0, "high": 6.28},
    })  # fmt: skip
    mixed = copy.deepcopy(compact)  # compact, with one law replaced by name
    mixed["uncertainty"]["quantities"] = {"x0_2": {"distribution": "normal", "mean": 0.1,
                                                   "std": 0.2}}  # fmt: skip
    first, second, third = (study_from_mapping(d) for d in (compact, spelled, mixed))
    assert first.digest == second.digest == third.digest
    a = sample(first.seed, first.cells[0], np.arange(8))
    b = sample(second.seed, second.cells[0], np.arange(8))
    for key in ("theta", "initial_state", "disturbance"):
        assert getattr(a, key).tobytes() == getattr(b, key).tobytes(), key
    # the draws are those of the generator in the old order: theta (4), x0 (2), then the tone
    draws = np.random.Generator(np.random.PCG64(np.random.SeedSequence([first.seed, 0, 3])))
    theta = np.asarray(DUFFING.theta) * (1.0 + draws.uniform(-0.1, 0.1, 4))
    x0 = [draws.normal(0.0, 0.5), draws.normal(0.1, 0.2)]
    amplitude = draws.uniform(0.0, 0.2)
    phase = draws.uniform(0.0, 6.28)
    assert a.theta[3].tobytes() == theta.tobytes()
    assert a.initial_state[3].tolist() == x0
    assert a.disturbance[3, 1:4].tolist() == [amplitude, 2.0, phase]


def _errors(data) -> list:
    with pytest.raises(StudyErrors) as raised:
        study_from_mapping(data)
    lines = str(raised.value).splitlines()
    assert all(": got " in line and "; allowed: " in line for line in lines), lines
    return raised.value.errors


@pytest.mark.parametrize("quantities, field, allowed", [
    ({"theta9": 1.0}, "uncertainty.quantities.theta9", "theta1, theta2"),
    ({"theta1": {"distribution": "cauchy"}}, "uncertainty.quantities.theta1.distribution",
     "'truncated-normal'"),
    ({"theta1": {"distribution": "uniform", "low": 1.0}},
     "uncertainty.quantities.theta1.high", "required"),
    ({"theta1": {"distribution": "uniform", "low": 1.0, "high": 0.5}},
     "uncertainty.quantities.theta1.low", "low <= high"),
    ({"theta1": {"distribution": "uniform", "relative": 1.5}},
     "uncertainty.quantities.theta1.relative", "0 <= x <= 1"),
    ({"theta1": {"distribution": "uniform", "relative": 0.1, "low": 0.0}},
     "uncertainty.quantities.theta1.low", "nothing beside relative"),
    ({"theta1": {"distribution": "normal", "mean": 1.0, "std": -1.0}},
     "uncertainty.quantities.theta1.std", ">= 0"),
    ({"x0_1": {"distribution": "truncated-normal", "mean": 0.0, "std": 1.0, "low": 1.0,
               "high": 1.0}}, "uncertainty.quantities.x0_1.low", "low < high"),
    ({"x0_1": {"distribution": "truncated-normal", "mean": 0.0, "std": 0.01, "low": 1.0,
               "high": 2.0}}, "uncertainty.quantities.x0_1.mean", "within 30 std"),
    ({"x0_1": {"distribution": "lognormal", "median": -1.0, "sigma": 0.1}},
     "uncertainty.quantities.x0_1.median", "> 0"),
    ({"disturbance1_frequency": {"distribution": "lognormal", "median": 100.0, "sigma": 1.0}},
     "uncertainty.quantities.disturbance1_frequency.sigma", "values stay in"),
    ({"disturbance1_amplitude": -0.1}, "uncertainty.quantities.disturbance1_amplitude",
     "0 <= x"),
    ({"x0_1": {"distribution": "choice", "values": []}},
     "uncertainty.quantities.x0_1.values", "a list of 1 to"),
    ({"x0_1": {"distribution": "choice", "values": [1.0, 1.0]}},
     "uncertainty.quantities.x0_1.values", "distinct"),
    ({"x0_1": {"distribution": "choice", "values": [1.0, 2.0], "weights": [1.0]}},
     "uncertainty.quantities.x0_1.weights", "a list of 2 numbers"),
    ({"x0_1": {"distribution": "choice", "values": [1.0, 2.0], "weights": [0.0, 0.0]}},
     "uncertainty.quantities.x0_1.weights", "positive sum"),
    ({"alpha": {"distribution": "uniform", "low": 0.9, "high": 1.0}},
     "uncertainty.quantities.alpha.distribution", "'choice'"),
    ({"alpha": {"distribution": "choice", "values": [0.9, 1.2]}},
     "uncertainty.quantities.alpha.values[1]", "an order in"),
    ({"alpha": {"distribution": "choice", "values": [0.5 + 0.01 * i for i in range(17)]}},
     "uncertainty.quantities.alpha.values", "at most 16 orders"),
    ({"control_on": {"distribution": "normal", "mean": 5.0, "std": 1.0}},
     "uncertainty.quantities.control_on.distribution", "bounded support"),
    ({"control_on": {"distribution": "uniform", "low": "1T", "high": "3T"}},
     "uncertainty.quantities.control_on.high", "control_on + T + metrics.steady_window"),
    ({"control_on": {"distribution": "uniform", "low": "1T", "high": "xT"}},
     "uncertainty.quantities.control_on.high", "multiple of the period"),
    ({"linear_bandwidth": {"distribution": "uniform", "low": -1.0, "high": 2.0}},
     "uncertainty.quantities.linear_bandwidth", "linear.bandwidth"),
    ({"adaptive_u_max": {"distribution": "uniform", "relative": 0.1}},
     "uncertainty.quantities.adaptive_u_max.relative", "no nominal value"),
    ({"adaptive_eta": 1.0}, "uncertainty.quantities.adaptive_eta", "adaptive_mu"),
])  # fmt: skip
def test_a_wrong_law_is_named_by_its_dotted_path(quantities, field, allowed):
    errors = _errors(study(quantities))
    matches = [e for e in errors if e.field == field]
    assert matches, [str(e) for e in errors]
    assert allowed in str(matches[0]), str(matches[0])


def test_a_design_s_name_and_the_sweep_of_a_sampled_setting_are_checked():
    errors = _errors(study({"x0_1": 0.1}, "sobolev"))
    assert [e.field for e in errors] == ["uncertainty.design"]
    assert "'latin-hypercube'" in str(errors[0])
    data = study({"linear_bandwidth": {"distribution": "uniform", "low": 1.0, "high": 2.0}})
    data["sweep"] = {"controllers.linear.bandwidth": [1.0, 2.0]}
    errors = _errors(data)
    assert any(e.field == "uncertainty.quantities.linear_bandwidth" and "not swept" in str(e)
               for e in errors)  # fmt: skip


def test_a_latin_hypercube_is_bounded():
    data = study({"x0_1": {"distribution": "uniform", "low": 0.0, "high": 1.0}}, "latin-hypercube")
    data["study"]["trajectories"] = 2_000_000
    errors = _errors(data)
    assert any(e.field == "uncertainty.design" and "'sobol'" in str(e) for e in errors)


def test_sampled_order_switch_on_and_settings_are_columns_of_their_own():
    parsed = study_from_mapping(study({
        "alpha": {"distribution": "choice", "values": [0.95, 0.98]},
        "control_on": {"distribution": "uniform", "low": "0.5T", "high": "1T"},
        "linear_bandwidth": {"distribution": "choice", "values": [1.0, 3.0]},
    }, "sobol"))  # fmt: skip
    scenarios = sample(parsed.seed, parsed.cells[0], np.arange(8))
    columns = scenarios.columns(DUFFING)
    assert set(np.unique(columns["alpha"])) == {0.95, 0.98}
    period = parsed.cells[0].period
    assert np.all((columns["control_on"] >= 0.5 * period) & (columns["control_on"] <= period))
    assert set(np.unique(columns["linear_bandwidth"])) == {1.0, 3.0}
    assert parsed.cells[0].uncertainty.orders(0.98) == (0.95, 0.98)


def test_the_fuzz_s_per_quantity_study_validates_and_runs(tmp_path):
    """tests/study_fuzz.py's QUANTITIES (a law of every kind, a sampled order, switch-on and two
    controller settings, a Sobol' design, two cells), as TOML, runs to its whole table."""
    import pandas as pd
    from study_fuzz import QUANTITIES, to_toml

    from fomc.study.config import load_study
    from fomc.study.run import TABLE, run_study

    path = tmp_path / "quantities.toml"
    path.write_text(to_toml(QUANTITIES))
    parsed = load_study(path)
    assert parsed.digest == study_from_mapping(QUANTITIES).digest
    run_study(parsed, tmp_path / "store")
    table = pd.read_parquet(tmp_path / "store" / TABLE)
    assert len(table) == 4 * 3 * 2  # trajectories x controllers x cells
    for column in ("alpha", "control_on", "linear_bandwidth", "adaptive_mu", "theta4", "x0_1"):
        assert column in table, column
    assert table["status"].isin(["OK", "OUT_OF_BOUNDS", "NON_FINITE", "SINGULAR"]).all()
    linear = table["controller"] == "linear"
    assert table.loc[~linear, "linear_bandwidth"].isna().all()
    assert table.loc[linear, "linear_bandwidth"].notna().all()
