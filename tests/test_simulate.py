"""``fomc simulate`` end to end on a short horizon: the files, their columns, the metrics."""

import json
import math

import numpy as np
import pandas as pd
import pytest

from fomc import cli
from fomc.metrics import convergence_time


def test_convergence_time_definition():
    t = np.arange(10.0)
    error = np.array([5, 4, 0.01, 3, 0.01, 0.01, 0.01, 0.01, 0.01, 0.01])
    assert convergence_time(t, error, 0.1, t_on=0.0) == 4.0
    assert convergence_time(t, error, 0.1, t_on=6.0) == 6.0
    assert math.isnan(convergence_time(t, np.append(error[:-1], 1.0), 0.1, t_on=0.0))
    assert math.isnan(convergence_time(t, np.append(error[:-1], np.nan), 0.1, t_on=0.0))


def test_simulate_writes_series_metrics_and_figures(tmp_path, capsys):
    out = tmp_path / "sim"
    argv = [
        "simulate",
        "--system",
        "duffing",
        "--controllers",
        "adaptive,linear,pyragas,none",
        "--t-end",
        "60",
        "--out",
        str(out),
    ]
    assert cli.main(argv) == 0
    printed = capsys.readouterr().out
    assert "adjusted from 0.005" in printed and "adaptive" in printed
    frame = pd.read_parquet(out / "timeseries.parquet")
    for column in [
        "controller",
        "t",
        "x1",
        "x2",
        "u",
        "S",
        "k_hat",
        "theta_hat1",
        "theta_hat4",
        "x1_upo",
        "e1",
        "e2",
        "delay_error",
        "tracking_error",
    ]:
        assert column in frame
    assert set(frame["controller"]) == {"adaptive", "linear", "pyragas", "none"}
    # strict JSON: NaN (a controller that never converged) is written as null
    metrics = json.loads((out / "metrics.json").read_text(), parse_constant=pytest.fail)
    adaptive, linear = metrics["controllers"]["adaptive"], metrics["controllers"]["linear"]
    assert adaptive["status"] == "OK" and len(adaptive["theta_hat_final"]) == 4
    assert metrics["scenario"]["delay_steps"] == 1257
    assert metrics["scenario"]["dt"] == pytest.approx(2 * math.pi / 1257)
    # the open loop applies nothing; the controllers act only from t_on = 4T
    none = frame[frame["controller"] == "none"]
    assert np.all(none["u"] == 0.0)
    before = frame[(frame["controller"] == "adaptive") & (frame["t"] < metrics["scenario"]["t_on"])]
    assert np.all(before["u"] == 0.0) and np.all(before["k_hat"] == 0.1)
    # the linear loop holds the orbit up to the disturbance's effect
    assert linear["tracking_steady_rms"] < 0.1 and linear["matignon_margin_rad"] > 0
    for name in ["states", "control_and_surface", "k_hat", "tracking_errors", "errors_log"]:
        assert (out / f"{name}.png").stat().st_size > 10_000
