"""Every study gets its full report: runs that diverge (some or all), no converged run, one
controller, one trajectory, one cell, many cells, string sweep values, huge finite values, an old
store without the maxima. Synthetic stores (tests/report_tables.py): no kernel runs."""

import re
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from fomc.report.render import build

sys.path.insert(0, str(Path(__file__).parent))
import report_tables  # noqa: E402

SECTIONS = ("## What was run", "## Headline", "## Runs that stopped", "## Is the study big enough?",
            "## Convergence time", "## Time to become T-periodic", "## Steady-state error",
            "## Worst cases")  # fmt: skip


def _huge(frame: pd.DataFrame) -> pd.DataFrame:
    """Finite values at the edge of float64, as a run with initial_state.high = 1.7e308 gives."""
    frame = frame.copy()
    ok = frame["status"] == "OK"
    for column in ("state_peak", "control_peak", "control_rms", "x0_1", "theta1"):
        frame[column] = np.where(np.arange(len(frame)) % 2 == 0, 1.7e308, -1.7e308)
    frame.loc[ok & (frame["trajectory"] % 2 == 0), "steady_state_error"] = 1.7e308
    frame.loc[ok & (frame["trajectory"] % 2 == 0), "steady_state_error_max"] = 1.79e308
    frame.loc[ok & (frame["trajectory"] % 3 == 0), "convergence_time"] = np.nan
    frame.loc[ok & (frame["trajectory"] % 3 == 0), "converged"] = False
    return frame


def _no_reference(frame: pd.DataFrame) -> pd.DataFrame:
    """metrics.reference = "own": a third of the runs found no orbit; no tracking metrics."""
    frame = frame.copy()
    lost = (frame["trajectory"] % 3 == 1) & (frame["status"] == "OK")
    frame.loc[lost, "reference_found"] = False
    frame.loc[lost, ["converged"]] = False
    frame.loc[lost, ["convergence_time", "steady_state_error", "steady_state_error_max"]] = np.nan
    return frame


def _zero_errors(frame: pd.DataFrame) -> pd.DataFrame:
    frame = frame.copy()
    for column in ("steady_state_error", "steady_state_error_max"):
        frame[column] = np.where(frame["status"] == "OK", 0.0, np.nan)
    return frame


CASES = {
    "all diverged": dict(stopped=1.0),
    "half diverged": dict(stopped=0.5),
    "none converged": dict(error_scale={"adaptive": 2.0, "linear": 3.0}),
    "one controller": dict(controllers=("linear",)),
    "one trajectory": dict(trajectories=1),
    "one trajectory, diverged": dict(trajectories=1, stopped=1.0),
    "one cell, no sweep": dict(cells=1, sweep={}),
    "fifty-two cells": dict(cells=52, trajectories=4),
    "string sweep values": dict(cells=3, sweep={"time.t_end": ["4T", "6T", "8T"]}),
    "two axes": dict(cells=4, sweep={"plant.alpha": [0.9, 0.9, 0.95, 0.95],
                                     "uncertainty.theta.relative": [0.0, 0.1, 0.0, 0.1]}),
    "three controllers, some diverged": dict(controllers=("adaptive", "linear", "pyragas"),
                                            stopped=0.25),
    "old store, no maxima": dict(with_max=False, stopped=0.25),
}  # fmt: skip


@pytest.mark.filterwarnings("error::RuntimeWarning")
@pytest.mark.parametrize("name", [*CASES, "huge finite values", "errors exactly zero",
                                  "no reference orbit for some"])
def test_every_study_gets_its_full_report(tmp_path, name):
    if name == "no reference orbit for some":
        frame = _no_reference(report_tables.table(stopped=0.25))
    elif name == "huge finite values":
        frame = _huge(report_tables.table(stopped=0.25))
    elif name == "errors exactly zero":
        frame = _zero_errors(report_tables.table())
    else:
        frame = report_tables.table(**CASES[name])
    store = report_tables.store(tmp_path / "store", frame)
    written = build(store)
    text = (store / "report.md").read_text()
    for section in SECTIONS:
        assert section in text, (name, section)
    assert "matplotlib could not draw" not in text  # every refusal is foreseen, with its reason
    assert not re.search(r"\bnan\b", text, re.IGNORECASE), "a NaN formatted as a number"
    for path in written:
        assert path.exists() and path.stat().st_size > 0, path
    figures_in_text = re.findall(r"!\[[^]]*\]\((figures/[^)]+)\)", text)
    assert sorted(store / f for f in figures_in_text) == sorted(
        p for p in written if p.suffix == ".png")
    stopped = int((frame["status"] != "OK").sum())
    if stopped:
        assert f"{stopped} of {len(frame)} runs stopped before the horizon" in text
    else:
        assert f"None: all {len(frame)} runs reached the horizon." in text
    lost = int((~frame["reference_found"] & (frame["status"] == "OK")).sum())
    assert (f"{lost} of the runs that reached the horizon found no reference orbit" in text) == \
        bool(lost)  # fmt: skip
    summary = pd.read_csv(store / "summary.csv")
    assert len(summary) == frame.groupby(["cell", "controller"]).ngroups
    assert summary["stopped"].sum() == stopped


def test_all_diverged_figures_say_why_they_are_missing(tmp_path):
    store = report_tables.store(tmp_path / "store", report_tables.table(stopped=1.0))
    build(store)
    text = (store / "report.md").read_text()
    assert "No figure here: no run converged, so there is no convergence time to draw." in text
    assert "No figure here: no run became T-periodic" in text
    assert text.count("No figure here: no run has a finite error above 0") == 2  # RMS and max
    assert "No figure here: no scenario where both adaptive and linear have a finite" in text
    # the figures that can be drawn are: success against the sweep, the example series
    assert "figures/robustness_uncertainty.disturbance.amplitude.high.png" in text
    assert "linear stopped (OUT_OF_BOUNDS)" in text and "linear stopped (NON_FINITE)" in text
    # the stopped runs are counted and shown
    assert "48 of 48 runs stopped before the horizon: 24 left the state bounds (OUT_OF_BOUNDS), " \
        "24 became non-finite (NON_FINITE)." in text  # fmt: skip
    assert "12 of its 12 runs stopped (6 OUT_OF_BOUNDS, 6 NON_FINITE)" in text
    assert "| disturbance amplitude bound = 0 | adaptive | 12 | 0 | 6 | 6 | 0 |" in text


def test_huge_finite_values_keep_their_numbers(tmp_path):
    frame = _huge(report_tables.table(stopped=0.25))
    store = report_tables.store(tmp_path / "store", frame)
    build(store, k_worst=12)  # past the 6 stopped runs of each controller
    worst = pd.read_csv(store / "worst_cases.csv")
    assert (worst["steady_state_error_max"].dropna() == 1.79e308).any()  # not clipped in data
    assert "1.79e+308" in (store / "report.md").read_text()


def test_no_worst_cases_asked_for(tmp_path):
    store = report_tables.store(tmp_path / "store", report_tables.table())
    build(store, k_worst=0)
    text = (store / "report.md").read_text()
    assert "## Worst cases (0 per controller)\n\nStopped runs first" in text
    assert text.rstrip().endswith("None listed (0 per controller asked for).")
    assert pd.read_csv(store / "worst_cases.csv").empty


@pytest.mark.parametrize("manifest", [{}, {"seed": "abc", "cells": "none", "source": [1]},
                                      {"cells": [{"index": 0, "control_on": "x"}, 7]}])
def test_a_sparse_manifest_still_gives_a_report(tmp_path, manifest):
    import json

    store = report_tables.store(tmp_path / "store", report_tables.table())
    (store / "manifest.json").write_text(json.dumps(manifest))
    build(store)
    text = (store / "report.md").read_text()
    assert text.startswith("# Study store\n")  # named after its folder
    assert "metric tolerance (0.05)" in text and "## Worst cases" in text


def test_a_study_where_every_run_stopped_says_so_without_self_contradiction(tmp_path):
    """Seen on a study whose initial states sit at the state bound: 'so the error figures show
    the other runs' (there were none) and '93 to 93 scenarios', '24.5 to 24.5 points'."""
    store = report_tables.store(tmp_path / "store", report_tables.table(stopped=1.0))
    build(store)
    text = " ".join((store / "report.md").read_text().split())
    assert "so the error figures show no run." in text and "the other runs" not in text
    assert not re.search(r"\b([\d.]+) to \1\b", text), re.search(r"\b([\d.]+) to \1\b", text)
