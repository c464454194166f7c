"""``fomc simulate`` end to end on a short horizon: the files, their columns, the metrics."""

import json
import math

import numpy as np
import pandas as pd
import pytest

from fomc import cli
from fomc.apps.simulate import SUMMARY_METRICS
from fomc.metrics import METRICS_JSON, SERIES, TABLE, lookup, names
from fomc.metrics.from_series import first_time_below


def test_convergence_time_definition():
    t = np.arange(10.0)
    error = np.array([5, 4, 0.01, 3, 0.01, 0.01, 0.01, 0.01, 0.01, 0.01])
    assert first_time_below(t, error, 0.1, t_on=0.0) == 4.0
    assert first_time_below(t, error, 0.1, t_on=6.0) == 6.0
    assert math.isnan(first_time_below(t, np.append(error[:-1], 1.0), 0.1, t_on=0.0))
    assert math.isnan(first_time_below(t, np.append(error[:-1], np.nan), 0.1, t_on=0.0))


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
    # the summary's table: a row per metric, named and in the units of the vocabulary
    rows = {line.split()[0]: line for line in printed.splitlines() if line.strip()}
    for name in SUMMARY_METRICS:
        assert lookup(name, METRICS_JSON).unit in rows[name], name
    assert "s after switch-on" in rows["convergence_time"]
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
    undocumented = [column for column in frame.columns if lookup(column, SERIES) is None]
    assert not undocumented, f"timeseries.parquet columns missing from fomc.metrics: {undocumented}"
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
    assert linear["steady_state_error"] < 0.1 and linear["matignon_margin_rad"] > 0
    # every key is in the vocabulary (a new one cannot appear undocumented), and every controller
    # has the columns of a study's table that one run has, under the table's names
    shared = [name for name in names(METRICS_JSON) if name in names(TABLE)]
    for name, m in metrics["controllers"].items():
        undocumented = [key for key in m if lookup(key, METRICS_JSON) is None]
        assert not undocumented, f"{name}: keys missing from fomc.metrics: {undocumented}"
        assert set(shared) <= set(m), name
    # a time is there exactly when its reason is not; the rule and the maximum agree
    for m in metrics["controllers"].values():
        assert m["converged"] == (m["convergence_time"] is not None) and m["reference_found"]
        for time, reason, largest in (
            ("convergence_time", "convergence_time_missing_reason", "steady_state_error_max"),
            ("periodicity_time", "periodicity_time_missing_reason", "periodicity_error_max"),
        ):  # fmt: skip
            assert (m[time] is None) == (m[reason] is not None)
            if m[time] is not None:
                assert m[largest] < metrics["scenario"]["tolerance"]
    for name in ["states", "control_and_surface", "k_hat", "tracking_errors", "errors_log"]:
        assert (out / f"{name}.png").stat().st_size > 10_000


@pytest.mark.parametrize(
    "error, t_on, dwell, stopped_at, expected",
    [
        ([5, 4, 0.01, 3, 0.01, 0.01, 0.01, 0.01, 0.01, 0.01], 0.0, 6, None, None),
        ([5, 4, 0.01, 3, 0.01, 0.01, 0.01, 0.01, 0.01, 0.01], 0.0, 7,
         None, "from t = 4 s to the end (6 s), but it must stay below over the whole steady "
         "window (7 s): the horizon is 1 s too short (t_end >= 10 s)"),
        ([5, 4, 0.01, 3, 0.01, 0.01, 0.01, 0.01, 0.01, 1.0], 0.0, 1,
         None, "the error is 1 at the end (t = 9 s), not below the tolerance 0.1"),
        ([5, 4, 3, 3, 3, 3, 3, 3, 3, 3], 0.0, 1, None, "never below the tolerance 0.1"),
        ([np.nan] * 10, 0.0, 1, None, "never below the tolerance 0.1"),  # undefined everywhere
        ([0.01] * 10, 12.0, 1, None, "switches on at t = 12 s, after the horizon"),
        ([0.01] * 10, 0.0, 1, 6.5, "the trajectory stopped at t = 6.5 s, before the horizon"),
    ],
)  # fmt: skip
def test_a_missing_convergence_time_says_why(error, t_on, dwell, stopped_at, expected):
    from fomc.metrics.from_series import missing_time_reason

    t, error = np.arange(10.0), np.array(error, dtype=float)
    reason = missing_time_reason(t, error, 0.1, t_on, dwell, stopped_at)
    if expected is None:
        assert reason is None and first_time_below(t, error, 0.1, t_on, dwell) == 4.0
    else:
        assert expected in reason
        # a reason exactly when there is no time (a stopped run has no time, whatever its error)
        assert stopped_at is not None or math.isnan(first_time_below(t, error, 0.1, t_on, dwell))


def test_simulate_says_why_a_visibly_converged_loop_has_no_time(tmp_path, capsys):
    """40 s: the linear loop holds the UPO from about t_on + 1 s, but the steady window (5 T =
    31 s) does not fit after it. No k_hat figure for a linear controller."""
    out = tmp_path / "sim"
    argv = ["simulate", "--controllers", "linear", "--t-end", "40", "--out", str(out)]
    assert cli.main(argv) == 0
    printed = capsys.readouterr().out
    metrics = json.loads((out / "metrics.json").read_text(), parse_constant=pytest.fail)
    linear = metrics["controllers"]["linear"]
    assert linear["convergence_time"] is None  # NaN: no time
    reason = linear["convergence_time_missing_reason"]
    assert "below the tolerance 0.05 from t = " in reason and "steady window (31.42 s)" in reason
    assert f"linear convergence_time: none: {reason}" in printed
    assert linear["periodicity_time_missing_reason"] is not None
    # the maximum over the window, beside the RMS, under the table's names
    assert linear["steady_state_error_max"] >= linear["steady_state_error"] > 0
    assert linear["periodicity_error_max"] >= linear["periodicity_error"] > 0
    assert not (out / "k_hat.png").exists()
    assert "k_hat.png" not in printed
    for name in ["states", "control_and_surface", "tracking_errors", "errors_log"]:
        assert (out / f"{name}.png").stat().st_size > 10_000


def test_rerun_into_its_own_folder_replaces_its_figures_and_keeps_the_users_files(
    tmp_path, capsys
):
    """An adaptive run draws k_hat.png; a linear-only rerun into the same folder draws none and
    removes the old one (it is not listed as written either); the user's file stays; a study's
    results store or a folder of the user's is refused before anything runs."""
    from fomc.io.output_folder import MARKER_FILE

    out = tmp_path / "sim"
    argv = ["simulate", "--t-end", "30", "--dt", "0.02", "--no-disturbance", "--out", str(out)]
    assert cli.main([*argv, "--controllers", "adaptive"]) == 0
    assert (out / "k_hat.png").is_file()
    (out / "notes.txt").write_text("mine")
    capsys.readouterr()
    assert cli.main([*argv, "--controllers", "linear"]) == 0
    printed = capsys.readouterr().out
    assert not (out / "k_hat.png").exists() and "k_hat.png" not in printed
    assert (out / "notes.txt").read_text() == "mine"
    marker = json.loads((out / MARKER_FILE).read_text())
    assert marker["command"] == "simulate" and "k_hat.png" not in marker["files"]
    assert {f"wrote {out / name}" for name in marker["files"]} == {
        line for line in printed.splitlines() if line.startswith("wrote ")
    }
    assert set(pd.read_parquet(out / "timeseries.parquet")["controller"]) == {"linear"}

    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "metrics.json").write_text("{}")
    assert cli.main([*argv[:-1], str(mine)]) == 2
    assert "holds files and no fomc-output.json" in capsys.readouterr().err
    assert (mine / "metrics.json").read_text() == "{}"
