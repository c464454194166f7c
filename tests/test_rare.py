"""Rare events against an exact answer: fractional relaxation through the engine.

y(t) = y0 E_a(-lambda t^a) (the reference problem ``relaxation``, D^a y = -lambda y) with
lambda ~ N(mu, sigma). E_a(-lambda t1^a) falls as lambda grows, so y(t1) > y_crit happens exactly
when lambda < lambda_crit, y0 E_a(-lambda_crit t1^a) = y_crit, and P_f = Phi((lambda_crit - mu) /
sigma). Here a = 0.8, t1 = 1, y0 = 1, mu = 1, sigma = 0.25 and lambda_crit = -0.2 (y_crit =
E_0.8(0.2), from pymittagleffler), so P_f = Phi(-4.8) = 7.9e-7. The engine's step 2^-7 moves
y(t1) by about 1e-5 relatively, lambda_crit by as much, and P_f by under 0.1 %: nothing next to
the estimator's CoV (about 0.3).
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from scipy.special import ndtr

from fomc.engine import solve
from fomc.model.problems import get_problem
from fomc.search.rare import crude_monte_carlo, rare
from fomc.study.uncertainty import Distribution

ALPHA, T1, Y0, MU, SIGMA, LAMBDA_CRIT = 0.8, 1.0, 1.0, 1.0, 0.25, -0.2
DT = 2.0**-7
#: Repetitions of the coverage check (the issue's 20; at least 18 must cover) and scenarios per
#: level (p0 = 0.1: 2000 at level 0, then 200 chains of 10, their first states reused)
REPETITIONS, SAMPLES = 20, 2000


def _y_crit() -> float:
    from pymittagleffler import mittag_leffler

    return float(np.real(mittag_leffler(np.array([-LAMBDA_CRIT * T1**ALPHA + 0j]), ALPHA, 1.0)[0]))


EXACT = float(ndtr((LAMBDA_CRIT - MU) / SIGMA))


class RelaxationModel:
    """lambda ~ N(mu, sigma) -> y(t1) through the engine, one batch per call."""

    metrics = ("y_end",)

    def __init__(self) -> None:
        self.laws = (("lambda", Distribution("normal", mean=MU, std=SIGMA)),)
        self.closed_loops = 0
        self.launches = 0

    def evaluate(self, design: pd.DataFrame) -> pd.DataFrame:
        rate = design["lambda"].to_numpy()
        solution = solve(
            get_problem("relaxation"),
            np.full((len(rate), 1), Y0),
            rate[:, None],
            alpha=ALPHA,
            dt=DT,
            t_end=T1,
        )
        self.closed_loops += len(rate)
        self.launches += 1
        status = np.where(np.asarray(solution.status) == 0, "OK", "STOPPED")
        return pd.DataFrame({"y_end": solution.y[:, -1, 0], "status": status})


def test_the_exact_probability_is_near_one_in_a_million():
    assert 5e-7 < EXACT < 2e-6
    # the engine agrees with the Mittag-Leffler value at lambda_crit
    row = RelaxationModel().evaluate(pd.DataFrame({"lambda": [LAMBDA_CRIT]}))
    assert row["y_end"][0] == pytest.approx(_y_crit(), rel=1e-4)


@pytest.fixture(scope="module")
def repetitions():
    failure = f"y_end > {_y_crit():.17g}"
    out = []
    for seed in range(REPETITIONS):
        model = RelaxationModel()
        out.append((rare(model, failure=failure, samples=SAMPLES, p0=0.1, seed=seed), model))
    return out


def test_subset_simulation_covers_the_exact_probability(repetitions):
    # within two of its own CoVs: |P - P_f| <= 2 cov P_f, the relative error against the CoV
    inside = [abs(r.probability - EXACT) <= 2 * r.cov * EXACT for r, _ in repetitions]
    assert sum(inside) >= 18, [(r.probability, r.cov) for r, _ in repetitions]
    mean = np.mean([r.probability for r, _ in repetitions])
    assert mean == pytest.approx(EXACT, rel=0.35)  # no gross bias across the repetitions


def test_subset_simulation_needs_far_fewer_closed_loops_than_crude_monte_carlo(repetitions):
    for result, model in repetitions:
        assert result.method == "subset simulation"
        assert model.closed_loops == result.closed_loops
        # levels of p0 = 0.1 down to 1e-6: 6 to 8 levels, each at most SAMPLES - 200 new runs
        assert 5 <= len(result.levels) <= 8
        assert result.closed_loops <= SAMPLES + (SAMPLES - 200) * 7
        # crude MC needs (1 - P) / (P cov^2) closed loops for the same CoV: hundreds of times more
        assert (1 - EXACT) / (EXACT * result.cov**2) > 300 * result.closed_loops
        assert 0.1 < result.cov < 0.6
    used = np.mean([r.closed_loops for r, _ in repetitions])
    needed = np.mean([(1 - EXACT) / (EXACT * r.cov**2) for r, _ in repetitions])
    assert needed > 1000 * used  # measured: about 8,400 against 1.1e7


def test_same_seed_same_answer():
    failure = f"y_end > {_y_crit():.17g}"
    first = rare(RelaxationModel(), failure=failure, samples=200, p0=0.1, seed=5)
    again = rare(RelaxationModel(), failure=failure, samples=200, p0=0.1, seed=5)
    assert first.probability == again.probability and first.cov == again.cov
    pd.testing.assert_frame_equal(first.levels, again.levels)


def test_crude_monte_carlo_agrees_where_it_can():
    # lambda < 0.5: Phi(-2) = 0.0228, well inside crude Monte Carlo's reach
    from pymittagleffler import mittag_leffler

    y = float(np.real(mittag_leffler(np.array([-0.5 * T1**ALPHA + 0j]), ALPHA, 1.0)[0]))
    exact = float(ndtr(-2.0))
    crude = crude_monte_carlo(RelaxationModel(), failure=f"y_end > {y:.17g}", samples=20000, seed=2)
    subset = rare(RelaxationModel(), failure=f"y_end > {y:.17g}", samples=1000, seed=2)
    assert crude.interval[0] <= exact <= crude.interval[1]
    assert abs(subset.probability - exact) <= 3 * subset.cov * exact
    # the two methods agree within their intervals: the intervals overlap
    assert crude.interval[0] <= subset.interval[1] and subset.interval[0] <= crude.interval[1]
    assert len(subset.levels) == 2  # one intermediate level, then the failure


def test_a_stopped_run_is_a_failure_not_a_crash():
    class Diverging(RelaxationModel):
        def evaluate(self, design):
            rows = super().evaluate(design)
            rows.loc[design["lambda"].to_numpy() < -0.1, "status"] = "OUT_OF_BOUNDS"
            rows.loc[design["lambda"].to_numpy() < -0.1, "y_end"] = math.nan
            return rows

    result = rare(Diverging(), failure="y_end > 1e9", samples=500, p0=0.1, seed=1)
    exact = float(ndtr((-0.1 - MU) / SIGMA))  # the diverged runs are exactly the failures
    assert result.interval[0] <= exact <= result.interval[1]


def test_the_command_writes_the_estimate_and_its_cross_check(tmp_path, capsys):
    import json

    from test_falsify import SMALL_STUDY

    from fomc.cli import main

    study = tmp_path / "small.toml"
    study.write_text(SMALL_STUDY.replace("CHUNK", "50"))
    out = tmp_path / "rare"
    status = main(["rare", str(study), "--controller", "linear", "--failure",
                   "steady_state_error > 0.05 or diverged", "--samples", "20", "--p0", "0.5",
                   "--max-levels", "3", "--crude", "20", "--seed", "1", "--out", str(out),
                   "--quiet"])  # fmt: skip
    assert status == 0
    result = json.loads((out / "result.json").read_text())
    assert result["method"] == "subset simulation"
    assert 0 < result["closed_loops"] <= 20 + 3 * 10
    assert result["crude_monte_carlo"]["closed_loops"] == 20
    assert (out / "levels.csv").is_file() and (out / "levels.png").is_file()
    assert "P = " in capsys.readouterr().out


if __name__ == "__main__":  # the README's figures: python tests/test_rare.py
    failure = f"y_end > {_y_crit():.17g}"
    results = [rare(RelaxationModel(), failure=failure, samples=SAMPLES, seed=s)
               for s in range(REPETITIONS)]  # fmt: skip
    p = np.array([r.probability for r in results])
    cov = np.array([r.cov for r in results])
    loops = np.mean([r.closed_loops for r in results])
    crude = np.mean((1 - EXACT) / (EXACT * cov**2))
    inside = int(np.sum(np.abs(p - EXACT) <= 2 * cov * EXACT))
    print(
        f"exact P_f = {EXACT:.4g}; {inside} of {REPETITIONS} estimates within two CoVs; "
        f"mean estimate {p.mean():.4g}, spread of the estimates (CoV) {p.std() / p.mean():.3g},"
        f" mean stated CoV {cov.mean():.3g}; {loops:.0f} closed loops on average, crude Monte "
        f"Carlo {crude:.3g} for the same CoV ({crude / loops:.0f} times as many)"
    )
