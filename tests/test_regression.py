"""Regression test on summary metrics: a small fixed study against its committed golden file.

Regenerate on purpose (after a change meant to move the numbers):
    fomc regress tests/regression/study.toml tests/regression/golden.json --update
Tolerances and their reasons: fomc/report/regress.py.
"""

import json
import re
import tomllib
from pathlib import Path

from fomc.metrics import TABLE, lookup
from fomc.report.regress import compare, regress

HERE = Path(__file__).parent / "regression"
STUDY, GOLDEN = HERE / "study.toml", HERE / "golden.json"


def test_the_fixed_study_reproduces_its_golden_summary(capsys):
    assert regress(STUDY, GOLDEN, update=False) == 0
    assert "agree" in capsys.readouterr().out


def test_a_moved_metric_fails_and_says_which(tmp_path, capsys):
    golden = json.loads(GOLDEN.read_text())
    row = golden["rows"][1]
    row["steady_state_error_q50"] *= 1 + 1e-4  # beyond 1e-6 relative
    row["converged"] += 1
    moved = tmp_path / "golden.json"
    moved.write_text(json.dumps(golden))
    assert regress(STUDY, moved, update=False) == 1
    out = capsys.readouterr().out
    assert "2 difference(s) from" in out
    assert f"cell {row['cell']} {row['controller']} steady_state_error_q50" in out
    assert f"cell {row['cell']} {row['controller']} converged" in out


def test_a_change_to_the_numerics_fails(tmp_path, capsys):
    """A coarser compressed memory (1e-3 instead of 1e-10) is a numerical change: it must show."""
    text = STUDY.read_text().replace("tolerance = 1e-10", "tolerance = 1e-3")
    assert tomllib.loads(text)["engine"]["memory"]["tolerance"] == 1e-3
    changed = tmp_path / "study.toml"
    changed.write_text(text)
    assert regress(changed, GOLDEN, update=False) == 1
    assert "moved" in capsys.readouterr().out


def test_tolerances_are_those_documented():
    golden = json.loads(GOLDEN.read_text())
    rows = golden["rows"]
    dt = 0.01
    nudged = [dict(row) for row in rows]
    for row in nudged:
        for key, value in row.items():
            if key.endswith("_time_q50") and isinstance(value, float):
                row[key] = value + 1.5 * dt  # within 2 dt: the same
            elif key == "control_rms_median" and isinstance(value, float):
                row[key] = value * (1 + 5e-7)  # within 1e-6 relative: the same
    assert compare(golden, nudged, dt) == []
    nudged[0]["control_rms_median"] *= 1 + 1e-5
    assert len(compare(golden, nudged, dt)) == 1


def test_a_golden_file_lacking_a_metric_fails_instead_of_skipping_it(tmp_path, capsys):
    """A metric the run has and the golden row lacks was never compared: the committed golden
    lacked 16 per row (periodicity-time quantiles, the steady-window maxima) and passed."""
    golden = json.loads(GOLDEN.read_text())
    del golden["rows"][2]["steady_state_error_max_q50"]
    partial = tmp_path / "golden.json"
    partial.write_text(json.dumps(golden))
    assert regress(STUDY, partial, update=False) == 1
    out = capsys.readouterr().out
    assert "cell 1 adaptive: 1 metric(s) not in the golden file, unchecked " in out
    assert "steady_state_error_max_q50" in out


def test_the_golden_file_names_its_metrics_as_the_table_does():
    """Every key of a golden row is a column name of trajectories.parquet (fomc.metrics), such a
    name with a statistic's suffix, or one of the summary's own counts and shares: the golden file
    speaks the one vocabulary (it did before it existed: nothing to migrate)."""
    own = {"trajectories", "success", "success_low", "success_high", "success_half_width",
           "needed_for_2pct", "needed_for_2pct_any_p", "periodic", "stopped"}  # fmt: skip
    statistic = re.compile(r"(.+?)_(q\d+|median_low|median_high|median)")
    keys = {key for row in json.loads(GOLDEN.read_text())["rows"] for key in row}
    assert "convergence_time_q50" in keys and "control_rms_median" in keys
    for key in keys - own:
        if key.startswith("status_") or lookup(key, TABLE) is not None:
            continue
        match = statistic.fullmatch(key)
        assert match and lookup(match[1], TABLE) is not None, key
