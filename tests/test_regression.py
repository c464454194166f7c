"""Regression test on summary metrics: a small fixed study against its committed golden file.

Regenerate on purpose (after a change meant to move the numbers):
    fomc regress tests/regression/study.toml tests/regression/golden.json --update
Tolerances and their reasons: fomc/report/regress.py.
"""

import json
import re
import tomllib
from pathlib import Path

import pytest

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
    marked = golden["rounding_sensitive"]  # a row the probes left strict (linear) next
    strict = next(i for i, row in enumerate(rows)
                  if f"{row['cell']} {row['controller']}" not in marked)  # fmt: skip
    nudged[strict]["control_rms_median"] *= 1 + 1e-5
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


PREVIOUS_MACHINE = HERE / "previous_machine.json"


def test_another_cpus_summary_agrees_with_the_golden_file():
    """The fixed study's summary as the previous development machine computed it (other last
    bits, hence 4 adaptive metrics 0.03-3.6 % away) agrees, because the golden file marks the
    metrics that rounding decides; held to 1e-6 it would not."""
    golden = json.loads(GOLDEN.read_text())
    other = json.loads(PREVIOUS_MACHINE.read_text())["rows"]
    assert compare(golden, other, 0.01) == []
    strict = {**golden, "rounding_sensitive": {}}
    moved = compare(strict, other, 0.01)
    assert moved and all(" adaptive " in line for line in moved)


def test_only_the_loops_that_do_not_contract_are_held_loosely():
    """The probes mark the adaptive rows (8 of their 48 trajectories chaotic) and no linear one;
    a marked metric moved by 10 % passes, by 50 % fails and says why; an unmarked metric of the
    same row still fails at 1e-4."""
    golden = json.loads(GOLDEN.read_text())
    marked = golden["rounding_sensitive"]
    assert marked and all(key.endswith(" adaptive") for key in marked)
    assert "steady_state_error_max_q75" in marked["0 adaptive"]
    rows = [dict(row) for row in golden["rows"]]
    adaptive = next(row for row in rows if row["cell"] == 0 and row["controller"] == "adaptive")
    adaptive["steady_state_error_max_q75"] *= 1.1
    assert compare(golden, rows, 0.01) == []
    adaptive["steady_state_error_max_q75"] *= 1.5 / 1.1
    (line,) = compare(golden, rows, 0.01)
    assert "cell 0 adaptive steady_state_error_max_q75" in line and "decided by rounding" in line
    adaptive["steady_state_error_max_q75"] /= 1.5
    unmarked = sorted(set(adaptive) - set(marked["0 adaptive"]) - {"cell", "controller"})
    number = next(key for key in unmarked if isinstance(adaptive[key], float)
                  and adaptive[key] != 0.0 and abs(adaptive[key]) != float("inf"))  # fmt: skip
    adaptive[number] *= 1 + 1e-4
    assert len(compare(golden, rows, 0.01)) == 1


def test_the_probe_marks_what_rests_on_a_moved_trajectory():
    """rounding_sensitive on two small tables: a value moved beyond 1e-4 relative marks the
    summary metrics of its column in its row only; a flipped decision marks the counts; moves
    below 1e-4 mark nothing."""
    import pandas as pd

    from fomc.report.regress import rounding_sensitive, trajectory_moves

    base = pd.DataFrame({
        "cell": [0, 0, 0, 0], "controller": ["a", "a", "b", "b"], "trajectory": [0, 1, 0, 1],
        "converged": [True, False, True, True], "steady_state_error": [0.5, 0.7, 0.01, 0.02],
        "steady_state_error_max": [0.6, 0.8, 0.02, 0.03], "control_rms": [1.0, 2.0, 3.0, 4.0],
    })  # fmt: skip
    rows = [{"cell": 0, "controller": name, "converged": 1, "success": 0.5,
             "needed_for_2pct": 9, "steady_state_error_q50": 0.6, "steady_state_error_max_q50": 1.0,
             "control_rms_median": 1.5} for name in ("a", "b")]  # fmt: skip
    quiet = base.copy()
    quiet["steady_state_error"] *= 1 + 1e-6
    assert rounding_sensitive(base, [quiet], rows) == {}
    chaotic = base.copy()
    chaotic.loc[1, "steady_state_error"] = 0.75
    chaotic.loc[3, "converged"] = False
    marked = rounding_sensitive(base, [quiet, chaotic], rows)
    assert set(marked) == {"0 a", "0 b"}
    assert set(marked["0 a"]) == {"steady_state_error_q50"}
    assert set(marked["0 b"]) == {"converged", "success", "needed_for_2pct"}
    stopped = base.assign(status=["OK", "OK", "OK", "OK"])
    moved_status = stopped.copy()
    moved_status.loc[0, "status"] = "OUT_OF_BOUNDS"
    rows_with_counts = [{**row, "stopped": 0, "status_OK": 1.0} for row in rows]
    marked = rounding_sensitive(stopped, [moved_status], rows_with_counts)
    assert set(marked) == {"0 a"} and set(marked["0 a"]) == {"stopped", "status_OK"}
    # what --update prints: each trajectory's largest relative move over both probes
    moves = trajectory_moves(base, [quiet, chaotic])
    assert moves[1] == pytest.approx(0.05 / 0.75) and moves[0] == pytest.approx(1e-6, rel=1e-5)
    assert moves[2] == pytest.approx(1e-6, rel=1e-5)


def test_a_golden_file_with_a_malformed_rounding_mark_is_refused(tmp_path):
    import pytest

    from fomc.report.regress import read_golden
    from fomc.study.store import StoreError

    golden = json.loads(GOLDEN.read_text())
    for bad in ("all", [1, 2], {"0 adaptive": ["x"]}, {"0 adaptive": {"x": -1.0}},
                {"0 adaptive": {"x": float("nan")}}, {"0 adaptive": {"x": True}},
                {"0 adaptive": {"x": "1"}}):  # fmt: skip
        path = tmp_path / "golden.json"
        path.write_text(json.dumps({**golden, "rounding_sensitive": bad}))
        with pytest.raises(StoreError, match="rounding_sensitive"):
            read_golden(path)


def test_the_probes_perturb_the_memory_and_never_repeat_the_study():
    from fomc.report.regress import probe_values
    from fomc.study.config import load_study

    study = load_study(STUDY)
    tolerances = [p["engine.memory"]["tolerance"] for p in probe_values(study)]
    assert tolerances == pytest.approx([1e-11, 3e-11], rel=1e-12)
    at_the_bound = {"kind": "compressed", "tolerance": 1e-13}
    for memory, expected in (("full", [1e-13, 3e-13]), (at_the_bound, [1e-12, 1e-13 / 0.3])):
        probes = probe_values(study.with_values({"engine.memory": memory}))
        got = [p["engine.memory"]["tolerance"] for p in probes]
        assert got == pytest.approx(expected, rel=1e-12)
        assert all(p["engine.memory"]["kind"] == "compressed" for p in probes)
