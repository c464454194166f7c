"""scripts/same_tables.py: bit for bit, and --by-how-much (how far a numbers-changing commit moves
a study's table)."""

import importlib.util
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "same_tables.py"
_spec = importlib.util.spec_from_file_location("same_tables", SCRIPT)
same_tables = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(same_tables)


def _store(folder: Path, table: pd.DataFrame) -> Path:
    folder.mkdir()
    table.to_parquet(folder / "trajectories.parquet")
    return folder


@pytest.fixture
def table() -> pd.DataFrame:
    return pd.DataFrame({
        "trajectory": np.arange(4),
        "converged": [True, True, False, True],
        "convergence_time": [10.0, 20.0, np.nan, 40.0],
        "effort": [1.0, 2.0, 3.0, 0.0],
    })  # fmt: skip


def test_identical_tables_pass_and_one_ulp_fails(tmp_path, table, capsys):
    left = _store(tmp_path / "a", table)
    right = _store(tmp_path / "b", table.copy())
    assert same_tables.main([str(left), str(right)]) == 0
    assert "bitwise identical" in capsys.readouterr().out
    moved = table.copy()
    moved.loc[1, "effort"] = np.nextafter(2.0, 3.0)
    other = _store(tmp_path / "c", moved)
    assert same_tables.main([str(left), str(other)]) == 1
    out = capsys.readouterr().out
    assert "column effort differs" in out and "convergence_time" not in out


def test_by_how_much_states_the_largest_differences_and_the_flips(tmp_path, table, capsys):
    moved = table.copy()
    moved.loc[0, "convergence_time"] = 10.5  # converged in both: rel 0.5 / 10.5
    moved.loc[3, "convergence_time"] = np.nan  # a decision that flipped
    moved.loc[3, "converged"] = False
    moved.loc[2, "effort"] = 3.3  # abs 0.3, rel 0.3 / 3.3 (row 2 converged in neither)
    left, right = _store(tmp_path / "a", table), _store(tmp_path / "b", moved)
    assert same_tables.main(["--by-how-much", str(left), str(right)]) == 1
    lines = capsys.readouterr().out.splitlines()
    text = "\n".join(lines)
    assert "converged in both: 2 rows; converged flips: 1" in text
    time_line = next(line for line in lines if "column convergence_time differs" in line)
    assert f"max abs {0.5:.3g}, max rel {0.5 / 10.5:.3g}" in time_line
    assert "2 of 4 rows differ, 1 NaN in one only" in time_line
    assert f"converged in both: max rel {0.5 / 10.5:.3g}" in time_line
    effort_line = next(line for line in lines if "column effort differs" in line)
    assert f"max abs {0.3:.3g}, max rel {0.3 / 3.3:.3g}" in effort_line
    assert "1 of 4 rows differ, 0 NaN in one only" in effort_line
    # row 2 (the only differing effort) converged in neither: the rows converged in both agree
    assert effort_line.endswith("converged in both: max rel 0)")
    assert "column converged differs" in text and "column trajectory" not in text


def test_tables_of_other_shapes_are_named(tmp_path, table, capsys):
    left = _store(tmp_path / "a", table)
    fewer = _store(tmp_path / "b", table.iloc[:3])
    renamed = _store(tmp_path / "c", table.rename(columns={"effort": "control_effort"}))
    assert same_tables.main([str(left), str(fewer)]) == 1
    assert "rows differ: 4 against 3" in capsys.readouterr().out
    assert same_tables.main(["--by-how-much", str(left), str(renamed)]) == 1
    assert "columns differ: ['control_effort', 'effort']" in capsys.readouterr().out
    assert same_tables.main([str(left)]) == 2


def test_by_a_column_compares_each_group_apart(tmp_path, table, capsys):
    table["controller"] = ["a", "a", "b", "b"]
    moved = table.copy()
    moved.loc[3, "effort"] = 0.5  # only a row of controller b moves
    left, right = _store(tmp_path / "a", table), _store(tmp_path / "b", moved)
    assert same_tables.main(["--by-how-much", "--by", "controller", str(left), str(right)]) == 1
    out = capsys.readouterr().out
    assert "controller = a: bitwise identical" in out
    assert "controller = b: converged in both: 1 rows; converged flips: 0" in out
    assert "column effort differs (max abs 0.5" in out
    # grouped, identical tables pass; an unknown column is named
    assert same_tables.main(["--by", "controller", str(left), str(left)]) == 0
    assert same_tables.main(["--by", "nothing", str(left), str(left)]) == 1
    assert "no column 'nothing'" in capsys.readouterr().out
    assert same_tables.main(["--by"]) == 2
