"""Sentences that state a rule use the quantity the rule uses: "converged" is decided on the
maximum distance to the UPO over the steady window, so a report that explains a run that did
not converge gives that maximum and the tolerance, not only the RMS error."""

import json
import re
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from fomc.report import aggregate
from fomc.report.render import build

sys.path.insert(0, str(Path(__file__).parent))
import report_tables  # noqa: E402


def _periodic_not_converged(with_max: bool = True) -> pd.DataFrame:
    """The issue's case: every linear run T-periodic, RMS error about 0.02 (below the tolerance
    0.05), its maximum over the window about 0.07 (above): none converged."""
    frame = report_tables.table(cells=1, sweep={}, trajectories=20, with_max=with_max, seed=3)
    linear = frame["controller"] == "linear"
    rms = np.linspace(0.015, 0.0458, linear.sum())
    frame.loc[linear, "steady_state_error"] = rms
    if with_max:
        frame.loc[linear, "steady_state_error_max"] = rms + 0.025
    frame.loc[linear, "converged"] = False
    frame.loc[linear, "convergence_time"] = np.nan
    frame.loc[linear, "periodicity_time"] = 3.0
    return frame


def test_periodic_but_not_converged_is_explained_by_the_maximum(tmp_path):
    store = report_tables.store(tmp_path / "store", _periodic_not_converged())
    build(store)
    text = (store / "report.md").read_text()
    assert "not within the tolerance of the UPO" not in text  # the old self-contradiction
    sentence = text[text.index("linear converged to the UPO in 0.0 % of 20 scenarios"):]
    sentence = sentence[:sentence.index("\n")]
    assert ("20 of its runs (100.0 %) became T-periodic without converging (median time 3 s "
            "among these)") in sentence
    found = re.search(r"maximum distance to the UPO over the steady window is not below the "
                      r"tolerance 0\.05 \(median ([0-9.e+-]+); their RMS error, median "
                      r"([0-9.e+-]+), averages", sentence)  # fmt: skip
    assert found, sentence
    largest, rms = float(found.group(1)), float(found.group(2))
    assert largest >= 0.05 > rms  # the numbers agree with the rule they explain
    table = pd.read_parquet(store / "trajectories.parquet")
    linear = table[table["controller"] == "linear"]
    assert largest == float(f"{linear['steady_state_error_max'].median():.3g}")
    # the rule is stated with the tolerance and both quantities
    assert "stays below the metric tolerance (0.05)" in text
    assert "its maximum over the steady window is below the tolerance" in text
    assert "median max error over the steady window [95 % CI]" in text
    assert "median steady-state error, RMS [95 % CI]" in text


def test_a_worst_case_below_the_tolerance_in_rms_shows_its_maximum(tmp_path):
    store = report_tables.store(tmp_path / "store", _periodic_not_converged())
    build(store, k_worst=20)
    text = (store / "report.md").read_text()
    # the 0.0458-RMS run is listed as not converged with its maximum 0.0708 beside it
    row = next(line for line in text.splitlines() if line.startswith("| linear |")
               and "| 0.0458 |" in line)  # fmt: skip
    cells = [c.strip() for c in row.strip("|").split("|")]
    header = next(line for line in text.splitlines() if line.startswith("| controller | cell"))
    names = [c.strip() for c in header.strip("|").split("|")]
    record = dict(zip(names, cells, strict=True))
    assert record["converged"] == "no" and record["convergence time"] == "never"
    assert record["steady-state error, RMS"] == "0.0458"
    assert record["max error over the steady window"] == "0.0708"
    assert record["tolerance"] == "0.05"


def test_an_old_store_without_the_maximum_says_so(tmp_path):
    store = report_tables.store(tmp_path / "store", _periodic_not_converged(with_max=False))
    build(store)
    text = (store / "report.md").read_text()
    assert "this store has no maximum over the window (it predates that column" in text
    assert "reached the tolerance 0.05 somewhere in the steady window (this store has only the " \
        "RMS error" in text  # fmt: skip
    assert "max error over the steady window" not in text.split("## Worst cases")[1]


def test_the_tolerance_is_read_from_the_manifest_per_cell(tmp_path):
    frame = report_tables.table(cells=2, sweep={"metrics.tolerance": [0.02, 0.1]})
    store = report_tables.store(tmp_path / "store", frame, tolerance=0.07)
    build(store)
    summary = pd.read_csv(store / "summary.csv")
    assert dict(zip(summary["cell"], summary["tolerance"], strict=False)) == {0: 0.02, 1: 0.1}
    text = (store / "report.md").read_text()
    assert "metric tolerance (per cell, 0.02 to 0.1)" in text
    assert "(converged: below 0.02)" in text and "(converged: below 0.1)" in text


def test_the_tolerance_falls_back_robustly():
    cells = [0, 1]
    assert aggregate.tolerances({}, cells) == {0: 0.05, 1: 0.05}
    assert aggregate.tolerances({"source": {"metrics": {"tolerance": 0.2}}}, cells) == \
        {0: 0.2, 1: 0.2}  # fmt: skip
    for bad in ("abc", None, -1, float("nan"), [0.1], {"a": 1}, "1e999"):
        manifest = {"source": {"metrics": {"tolerance": bad}},
                    "cells": [{"index": 0, "coordinates": {"metrics.tolerance": bad}}]}
        assert aggregate.tolerances(manifest, cells) == {0: 0.05, 1: 0.05}, bad
    assert aggregate.tolerances({"source": "x", "cells": "y"}, cells) == {0: 0.05, 1: 0.05}


def test_the_manifest_tolerance_is_the_one_stated(tmp_path):
    store = report_tables.store(tmp_path / "store", report_tables.table(), tolerance=0.1)
    manifest = json.loads((store / "manifest.json").read_text())
    assert manifest["source"]["metrics"]["tolerance"] == 0.1
    build(store)
    text = (store / "report.md").read_text()
    assert "stays below the metric tolerance (0.1)" in text and "tolerance 0.05" not in text
