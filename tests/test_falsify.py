"""Falsification against an exact answer: the forced linear fractional oscillator
(fomc/model/problems/fractional_oscillator.py), run through the engine.

D^a x1 = x2, D^a x2 = -k x1 - c x2 + A sin(w t), a = 0.9, k = 1, A = 0.1, x(0) = 0: its steady
amplitude is A / |(i w)^(2a) + c (i w)^a + k|. The search runs over w in [0.3, 3] and c in
[0.2, 1.0] (uniform laws, so the box), maximising the amplitude of x1 measured as max |x1| over
the last forcing period 2 pi / w before the horizon.

Why the horizon of 60 s suffices: the transient's modes (s^a = z, z^2 + c z + k = 0) decay as
exp(-0.28 t) at the lightest damping c = 0.2, so by the start of the last period of the slowest
forcing (t = 60 - 2 pi / 0.3 = 39 s) they are below 2e-5 of their start; the algebraic tail
(as t^(-1-a)) is smaller still there: doubling the horizon to 120 s moves the measured amplitude
by at most 1.6e-5 relatively, and the step dt = 0.02 is within 1e-3 of the exact amplitude (both
measured at w = 0.3, 0.8, 1, 1.2, 3: python -c of the module docstring's check, run when this
test was written), far inside the 3 % asked.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy.optimize import minimize_scalar

from fomc.engine import solve
from fomc.model.problems import get_problem
from fomc.model.problems.fractional_oscillator import steady_amplitude
from fomc.search.falsify import falsify, random_search
from fomc.study.uncertainty import Distribution

ALPHA, K, A = 0.9, 1.0, 0.1
W_RANGE, C_RANGE = (0.3, 3.0), (0.2, 1.0)
HORIZON, DT = 60.0, 0.02
#: the stated budget: 24 generations of 10 scenarios
BUDGET = 240


class OscillatorModel:
    """The oscillator as a search model: quantities w and c, metric ``amplitude``."""

    metrics = ("amplitude",)

    def __init__(self) -> None:
        self.laws = (
            ("w", Distribution("uniform", low=W_RANGE[0], high=W_RANGE[1])),
            ("c", Distribution("uniform", low=C_RANGE[0], high=C_RANGE[1])),
        )
        self.closed_loops = 0
        self.launches = 0

    def evaluate(self, design: pd.DataFrame) -> pd.DataFrame:
        w, c = design["w"].to_numpy(), design["c"].to_numpy()
        n = len(design)
        params = np.column_stack([np.full(n, K), c, np.full(n, A), w])
        solution = solve(
            get_problem("fractional_oscillator"),
            np.zeros((n, 2)),
            params,
            alpha=ALPHA,
            dt=DT,
            t_end=HORIZON,
            memory={"kind": "compressed", "tolerance": 1e-10},
        )
        self.launches += 1
        self.closed_loops += n
        t, x1 = solution.t, solution.y[:, :, 0]
        amplitude = np.array(
            [np.max(np.abs(x1[i][t >= HORIZON - 2 * np.pi / w[i]])) for i in range(n)]
        )
        status = np.where(np.asarray(solution.status) == 0, "OK", "STOPPED")
        return pd.DataFrame({"amplitude": amplitude, "status": status})


def _exact_maximum() -> tuple[float, float]:
    """The analytic maximum over the box: at the lightest damping (the amplitude falls with c at
    every w), over w by a bounded scalar search of the exact response."""
    assert steady_amplitude(ALPHA, K, 0.2, A, 1.0) > steady_amplitude(ALPHA, K, 0.3, A, 1.0)
    found = minimize_scalar(
        lambda w: -steady_amplitude(ALPHA, K, C_RANGE[0], A, w),
        bounds=W_RANGE,
        method="bounded",
        options={"xatol": 1e-10},
    )
    grid = np.linspace(*W_RANGE, 20001)
    on_grid = max(steady_amplitude(ALPHA, K, c, A, w) for c in (0.2, 0.21) for w in grid)
    assert -found.fun >= on_grid * (1 - 1e-9)  # the scalar search found the global maximum
    return float(found.x), float(-found.fun)


@pytest.fixture(scope="module")
def searches():
    model = OscillatorModel()
    result = falsify(model, objective="amplitude", budget=BUDGET, seed=3)
    baseline = random_search(OscillatorModel(), objective="amplitude", budget=BUDGET, seed=3)
    return model, result, baseline


def test_falsifier_finds_the_exact_maximum_within_its_budget(searches):
    model, result, _ = searches
    w_star, x_star = _exact_maximum()
    assert result.closed_loops <= BUDGET
    assert model.closed_loops == result.closed_loops
    assert model.launches == len(result.history)  # one batched evaluation per generation
    assert abs(result.value - x_star) <= 0.03 * x_star
    assert abs(result.worst["w"] - w_star) <= 0.05 * w_star
    assert result.worst["c"] == pytest.approx(C_RANGE[0], abs=0.02)
    # the history is of the best value so far: it never falls
    assert np.all(np.diff(result.history["best"].to_numpy()) >= 0)


def test_falsifier_beats_random_sampling_with_the_same_budget(searches):
    _, result, baseline = searches
    assert baseline.closed_loops == BUDGET >= result.closed_loops
    assert result.value > baseline.value


def test_same_seed_same_answer_and_another_seed_moves_the_points():
    first = falsify(OscillatorModel(), objective="amplitude", budget=40, seed=11)
    again = falsify(OscillatorModel(), objective="amplitude", budget=40, seed=11)
    other = falsify(OscillatorModel(), objective="amplitude", budget=40, seed=12)
    assert first.worst == again.worst and first.value == again.value
    assert first.worst != other.worst


def test_a_diverged_run_is_the_worst_case_not_a_crash():
    class Diverging(OscillatorModel):
        def evaluate(self, design):
            rows = super().evaluate(design)
            far = design["w"].to_numpy() > 2.5
            rows.loc[far, "status"] = "OUT_OF_BOUNDS"
            rows.loc[far, "amplitude"] = np.nan
            return rows

    result = falsify(Diverging(), objective="amplitude", budget=400, seed=0)
    assert result.value == np.inf
    assert result.worst["w"] > 2.5
    assert "diverged" in result.stopped
    assert result.closed_loops < 400  # it stopped there: nothing is worse


def test_until_stops_at_the_first_violation():
    result = falsify(OscillatorModel(), until="amplitude > 0.15", budget=BUDGET, seed=3)
    assert result.violated is True
    assert result.worst_row["amplitude"] > 0.15
    assert result.closed_loops < BUDGET
    held = falsify(OscillatorModel(), until="amplitude > 0.5", budget=40, seed=3)
    assert held.violated is False and held.closed_loops == 40


SMALL_STUDY = """
[study]
name = "small_search"
seed = 7
trajectories = 10

[plant]
system = "duffing"
alpha = 0.98

[time]
dt = 0.01
t_end = "8T"
control_on = "2T"

[uncertainty.theta]
distribution = "uniform"
relative = 0.1

[uncertainty.initial_state]
distribution = "uniform"
low = [-1.0, -1.0]
high = [1.0, 1.0]

[uncertainty.disturbance]
components = 1
amplitude = { distribution = "uniform", low = 0.0, high = 0.3 }
frequency = { distribution = "uniform", low = 0.5, high = 3.0 }
phase = { distribution = "uniform", low = 0.0, high = 6.283185307 }

[controllers.linear]
kind = "linear"

[metrics]
tolerance = 0.05
steady_window = "2T"

[engine]
memory = { kind = "compressed", tolerance = 1e-10 }
chunk = CHUNK
"""


def _small(tmp_path, chunk: int):
    path = tmp_path / f"small_{chunk}.toml"
    path.write_text(SMALL_STUDY.replace("CHUNK", str(chunk)))
    return path


def test_a_study_is_falsified_alike_whatever_its_chunks(tmp_path):
    import fomc

    big = fomc.falsify(
        _small(tmp_path, 50),
        controller="linear",
        objective="steady_state_error",
        budget=20,
        popsize=10,
        seed=4,
    )
    small = fomc.falsify(
        _small(tmp_path, 3),
        controller="linear",
        objective="steady_state_error",
        budget=20,
        popsize=10,
        seed=4,
    )
    assert big.worst == small.worst and big.value == small.value
    assert big.closed_loops == 20 and len(big.history) == 2


def test_the_command_writes_the_worst_case_and_its_replay(tmp_path, capsys):
    import json

    from fomc.cli import main

    out = tmp_path / "out"
    status = main(
        [
            "falsify",
            str(_small(tmp_path, 50)),
            "--controller",
            "linear",
            "--objective",
            "state_peak",
            "--budget",
            "20",
            "--popsize",
            "10",
            "--seed",
            "2",
            "--out",
            str(out),
            "--quiet",
        ]
    )
    assert status == 0
    result = json.loads((out / "result.json").read_text())
    assert result["closed_loops"] == 20
    # the replay store's row is the worst case the search saw, bit for bit
    assert result["replayed_value"] == result["value"]
    assert result["replay_command"].startswith("fomc simulate --from ")
    for name in (
        "history.csv",
        "worst_scenario.csv",
        "convergence.png",
        "worst_case.png",
        "report.md",
    ):
        assert (out / name).is_file(), name
    assert "lower bound" in (out / "report.md").read_text()


@pytest.mark.parametrize(
    ("arguments", "option"),
    [
        (["--controller", "nope", "--objective", "state_peak"], "--controller"),
        (["--controller", "linear", "--objective", "speed"], "--objective"),
        (["--controller", "linear"], "--objective"),
        (["--controller", "linear", "--until", "state_peak >> 1"], "--until"),
        (["--controller", "linear", "--until", "__import__('os') > 1"], "--until"),
        (["--controller", "linear", "--objective", "state_peak", "--budget", "0"], "--budget"),
        (["--controller", "linear", "--objective", "state_peak", "--cell", "3"], "--cell"),
        (["--controller", "linear", "--objective", "state_peak", "--budget", "x"], "--budget"),
        (["--controller", "linear", "--objective", "state_peak", "--tail", "0.7"], "--tail"),
    ],
)
def test_falsify_refuses_bad_input_in_one_line(tmp_path, capsys, arguments, option):
    from fomc.cli import main

    status = main(["falsify", str(_small(tmp_path, 50)), *arguments])
    err = capsys.readouterr().err
    assert status == 2
    assert err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith(f"fomc: error: {option}"), err


@pytest.mark.parametrize(
    ("arguments", "option"),
    [
        (["--controller", "linear", "--failure", "state_peak >"], "--failure"),
        (["--controller", "linear", "--failure", "x > 1"], "--failure"),
        (["--controller", "linear", "--failure", "(" * 200], "--failure"),
        (["--controller", "linear", "--failure", "state_peak > 1", "--p0", "0.3"], "--p0"),
        (["--controller", "linear", "--failure", "state_peak > 1", "--samples", "5"], "--samples"),
        (["--controller", "linear", "--failure", "state_peak > 1", "--crude", "-1"], "--crude"),
        (["--controller", "adaptive", "--failure", "state_peak > 1"], "--controller"),
    ],
)
def test_rare_refuses_bad_input_in_one_line(tmp_path, capsys, arguments, option):
    from fomc.cli import main

    status = main(["rare", str(_small(tmp_path, 50)), *arguments])
    err = capsys.readouterr().err
    assert status == 2
    assert err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith(f"fomc: error: {option}"), err


def test_a_missing_study_file_is_one_line(tmp_path, capsys):
    from fomc.cli import main

    status = main(
        [
            "falsify",
            str(tmp_path / "none.toml"),
            "--controller",
            "linear",
            "--objective",
            "state_peak",
        ]
    )
    err = capsys.readouterr().err
    assert status == 2 and err.count("\n") == 1 and err.startswith("fomc: error: study file")


if __name__ == "__main__":  # the README's figures: python tests/test_falsify.py
    w_star, x_star = _exact_maximum()
    print(f"exact maximum {x_star:.6g} at w = {w_star:.6g}, c = 0.2")
    for seed in range(5):
        found = falsify(OscillatorModel(), objective="amplitude", budget=BUDGET, seed=seed)
        baseline = random_search(OscillatorModel(), objective="amplitude", budget=BUDGET,
                                 seed=seed)  # fmt: skip
        print(
            f"seed {seed}: CMA-ES {found.value:.6g} at w = {found.worst['w']:.6g}, c = "
            f"{found.worst['c']:.4g} ({found.closed_loops} closed loops); random sampling "
            f"{baseline.value:.6g} ({baseline.closed_loops})"
        )
