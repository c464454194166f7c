"""fomc.analysis.chaos and fomc.cli.chaos: the chaos verdict, the 0-1 test, Poincare sections,
bifurcation diagrams, the CLI.

The Duffing runs use the library's defaults (t_end = 600 s, transient = 300 s) because the verdict
at a = 0.98 depends on them: that trajectory is chaotic for ~200 s and then settles on a period-3
orbit (transient chaos).
"""

import argparse
import json
import math

import numpy as np
import pytest

from fomc.analysis import chaos
from fomc.cli import chaos as chaos_command
from fomc.errors import FomcInputError
from fomc.model.plants import get_plant
from fomc.plots.chaos import plot_bifurcation


@pytest.fixture(scope="module")
def duffing():
    return get_plant("duffing")


@pytest.fixture(scope="module")
def gyro():
    return get_plant("gyro")


# ------------------------------------------------------------------------- synthetic data


def test_zero_one_test_sine_is_regular():
    n = np.arange(2000)
    assert chaos.zero_one_test(np.sin(0.37 * n) + 0.5 * np.cos(1.31 * n)).k < 0.1
    assert chaos.zero_one_test(np.full(100, 3.0)).k == 0.0


def test_zero_one_test_logistic_map_is_chaotic():
    x = np.empty(2000)
    x[0] = 0.3
    for i in range(1, x.size):
        x[i] = 4.0 * x[i - 1] * (1.0 - x[i - 1])
    result = chaos.zero_one_test(x)
    assert result.k > 0.9
    assert len(result.k_c) == 100 and result.n_samples == 2000


def test_zero_one_test_rejects_short_series():
    with pytest.raises(FomcInputError):
        chaos.zero_one_test(np.ones(5))


def test_section_period():
    cycle = np.array([[-0.5, 0.1], [0.5, 0.2], [-1.3, -0.4]])
    assert chaos.section_period(np.tile(cycle, (20, 1))) == 3
    assert chaos.section_period(np.full((40, 2), 1e-7) + 1e-6 * np.arange(40)[:, None]) == 1
    logistic = [0.3]
    for _ in range(200):
        logistic.append(4.0 * logistic[-1] * (1.0 - logistic[-1]))
    assert chaos.section_period(np.array(logistic)) is None


def test_interpolation_is_exact_on_the_grid_and_accurate_between():
    t = np.arange(0.0, 20.0, 0.05)
    y = np.sin(1.3 * t)
    at = np.array([0.0, 0.013, 3.14159, 10.0, 19.9])
    values = chaos._interpolate(t, y, at)
    assert values[0] == y[0] and values[3] == y[200]
    assert np.max(np.abs(values - np.sin(1.3 * at))) < 1e-5


# ------------------------------------------------------------------------------- verdicts


def test_duffing_chaos_statement_order_is_chaotic(duffing):
    verdict = chaos.chaos_test(duffing, alpha=0.96)
    assert verdict.chaotic and verdict.verdict == "chaotic", verdict.reason
    assert verdict.lyapunov > 0.03 and verdict.lyapunov_growth > 10
    assert verdict.k > 0.8
    assert verdict.section_period is None
    assert verdict.status_counts == {"OK": 4}
    assert "chaotic" in verdict.reason and "K = " in verdict.reason
    assert json.loads(json.dumps(verdict.to_dict()))["verdict"] == "chaotic"


def test_duffing_paper_order_is_transient_chaos(duffing):
    # a = 0.98, w = 1 from x(0) = [0.15, 0.1]: separation grows for ~90 s, then period 3
    verdict = chaos.chaos_test(duffing, alpha=0.98)
    assert not verdict.chaotic
    assert verdict.verdict == "transient chaos", verdict.reason
    assert verdict.section_period == 3
    assert verdict.lyapunov > 0.05 and verdict.k < 0.5


def test_strongly_damped_duffing_is_periodic(duffing):
    verdict = chaos.chaos_test(
        duffing, alpha=0.98, theta={"theta3": 1.0}, t_end=200.0, transient=100.0
    )
    assert not verdict.chaotic
    assert verdict.verdict == "periodic", verdict.reason
    assert verdict.section_period == 1
    assert verdict.lyapunov < 0.01 and verdict.k < 0.4
    assert "period-1" in verdict.reason


def test_gyro_near_the_singularity_has_no_verdict(gyro):
    # near |x1| = pi the singular restoring term throws x2 past the engine's state bound
    verdict = chaos.chaos_test(gyro, alpha=0.98, initial_state=(3.0, 2.0), t_end=5.0, transient=2.0)
    assert not verdict.chaotic and verdict.verdict == "stopped"
    assert "OK" not in verdict.status_counts and sum(verdict.status_counts.values()) == 4
    assert verdict.stopped_at is not None and verdict.stopped_at < 5.0
    assert "no verdict" in verdict.reason and "status" in verdict.reason
    assert math.isnan(verdict.lyapunov) and verdict.to_dict()["lyapunov"] is None


def test_forcing_period(duffing, gyro):
    assert chaos.forcing_period(duffing, (1.0,)) == pytest.approx(2 * math.pi)
    assert chaos.forcing_period(gyro, (35.5, 2.0)) == pytest.approx(math.pi)
    assert chaos.forcing_period(gyro, (35.5, 2.0), period=4.0) == 4.0


# ---------------------------------------------------------------------------- bifurcation


def test_bifurcation_over_a_theta_entry(duffing, tmp_path):
    result = chaos.bifurcation(
        duffing, "theta4", [0.1, 0.2, 0.3], alpha=0.98, t_end=60.0, transient=30.0
    )
    # sections at k 2 pi for k = 5..9
    assert result.shape == (3, 1, 5)
    assert np.all(np.isfinite(result.samples))
    assert np.allclose(result.times[0], 2 * math.pi * np.arange(5, 10))
    table = result.to_pandas()
    assert list(table.columns) == ["theta4", "initial", "k", "t", "x1", "status"]
    assert len(table) == 15 and set(table["status"]) == {"OK"}
    assert plot_bifurcation(result, tmp_path / "b.png").stat().st_size > 1000


def test_bifurcation_over_the_frequency_uses_each_values_period(gyro):
    result = chaos.bifurcation(
        gyro, "omega", [2.0, 4.0], alpha=0.98, t_end=20.0, transient=10.0,
        initial_state=[[0.15, 0.1], [-0.3, 0.0]], max_points=50,
    )  # fmt: skip
    assert result.samples.shape[:2] == (2, 2)
    assert np.allclose(result.forcing_periods, [math.pi, math.pi / 2])
    assert np.nanmax(result.times[0]) <= 20.0 + 1e-9 and np.nanmin(result.times[1]) >= 10.0
    # omega = 2 has 4 sections in [10, 20] (k = 4..6 -> 3 points), omega = 4 more
    assert np.isfinite(result.samples[1]).sum() > np.isfinite(result.samples[0]).sum()


def test_bifurcation_over_alpha_runs_one_batch_per_value(duffing):
    result = chaos.bifurcation(duffing, "alpha", [0.96, 1.0], alpha=0.98, t_end=40.0,
                               transient=20.0)  # fmt: skip
    assert result.alpha is None and result.shape == (2, 1, 3)
    assert not np.allclose(result.samples[0], result.samples[1])


@pytest.mark.parametrize(
    "call",
    [
        lambda p: chaos.bifurcation(p, "nope", [1.0], alpha=0.98),
        lambda p: chaos.bifurcation(p, "alpha", [0.5, 1.5], alpha=0.98),
        lambda p: chaos.bifurcation(p, "w", [], alpha=0.98),
        lambda p: chaos.bifurcation(p, "w", [1.0], alpha=0.98, t_end=10.0, transient=20.0),
        lambda p: chaos.chaos_test(p, alpha=0.98, constants={"omega": 2.0}),
        lambda p: chaos.chaos_test(p, alpha=0.98, theta=(1.0, 2.0)),
        lambda p: chaos.chaos_test(p, alpha=1.5),
        lambda p: chaos.chaos_test(p, alpha=0.98, constants={"w": 0.0}),
        lambda p: chaos.chaos_test(p, alpha=0.98, t_end=20.0, transient=10.0),
        lambda p: chaos.chaos_test(p, alpha=0.98, pairs=1),
    ],
)
def test_bad_inputs_raise(duffing, call):
    with pytest.raises(FomcInputError):
        call(duffing)


# -------------------------------------------------------------------------- command line


def _parse(argv):
    parser = argparse.ArgumentParser(prog="fomc")
    chaos_command.configure_parser(parser.add_subparsers(dest="command"))
    return parser.parse_args(["chaos", *argv])


@pytest.mark.parametrize(
    "argv",
    [
        ["--system", "pendulum"],
        ["--system", "gyro", "--scenario", "nope"],
        ["--system", "gyro", "--set", "nope=1"],
        ["--system", "gyro", "--set", "omega"],
        ["--system", "gyro", "--set", "omega=abc"],
        ["--system", "gyro", "--sweep", "nope:1:2:3"],
        ["--system", "gyro", "--sweep", "omega:1:2"],
        ["--system", "gyro", "--sweep", "omega:2:2:10"],
        ["--system", "gyro", "--sweep", "omega:1:2:1"],
        ["--system", "gyro", "--sweep", "omega:-1:2:5"],
        ["--system", "gyro", "--sweep", "alpha:0.9:1.2:5"],
        ["--system", "gyro", "--x0", "1,x"],
    ],
)
def test_cli_rejects_bad_input(argv, tmp_path):
    with pytest.raises(FomcInputError):
        chaos_command.run_command(_parse([*argv, "--out", str(tmp_path)]))


def test_cli_writes_verdict_and_diagram(tmp_path, capsys):
    args = _parse([
        "--system", "duffing", "--scenario", "chaos-statement", "--set", "theta3=1.0",
        "--t-end", "120", "--transient", "60", "--sweep", "theta4:0.2:0.3:3",
        "--sweep-t-end", "40", "--sweep-transient", "20", "--out", str(tmp_path),
    ])  # fmt: skip
    assert chaos_command.run_command(args) == 0
    printed = capsys.readouterr().out
    assert "verdict: periodic" in printed and "reason:" in printed
    document = json.loads((tmp_path / "verdict.json").read_text())
    assert document["scenario"] == "chaos-statement" and document["alpha"] == 0.96
    assert document["theta"]["theta3"] == 1.0 and document["verdict"] == "periodic"
    assert (tmp_path / "bifurcation_theta4.png").exists()
    assert (tmp_path / "bifurcation_theta4.csv").read_text().startswith("theta4,initial,k,t,x1")
