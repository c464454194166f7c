"""What the commands write: only into folders of their own (fomc-output.json), and one JSON
encoding of "never" (+-inf: "inf", "-inf") and "not a number" (NaN: null) in every file."""

import json
import math

import numpy as np
import pandas as pd
import pytest

from fomc import cli
from fomc.io.json_output import number, plain, temporary_path, write_json
from fomc.io.output_folder import MARKER_FILE, claim
from fomc.study.store import StoreError

# -- the JSON encoding -------------------------------------------------------------------------


def test_infinities_are_strings_and_nan_is_null(tmp_path):
    value = {
        "never": math.inf, "minus": -math.inf, "nan": math.nan, "numpy": np.float64(np.inf),
        "array": np.array([1.5, np.nan, -np.inf]), "int": np.int64(3), "flag": np.bool_(True),
        "zero": -0.0, "nested": [{"t": float("inf")}], "text": "inf",
    }  # fmt: skip
    assert plain(value) == {
        "never": "inf", "minus": "-inf", "nan": None, "numpy": "inf", "array": [1.5, None, "-inf"],
        "int": 3, "flag": True, "zero": -0.0, "nested": [{"t": "inf"}], "text": "inf",
    }  # fmt: skip
    path = write_json(tmp_path / "x.json", value)
    read = json.loads(path.read_text(), parse_constant=pytest.fail)  # no Infinity / NaN tokens
    assert [number(read[k]) for k in ("never", "minus", "int")] == [math.inf, -math.inf, 3]
    assert math.isnan(number(read["nan"])) and number("text") == "text"


def test_golden_files_use_the_same_encoding():
    """``fomc regress`` writes its golden files with json_output's own function, not a copy."""
    from fomc.report import regress

    assert regress._plain is plain and regress._number is number
    row = {"t_conv": np.float64(np.inf), "rms": np.nan, "n": np.int64(2)}
    assert {k: regress._plain(v) for k, v in row.items()} == {"t_conv": "inf", "rms": None,
                                                             "n": 2}  # fmt: skip


def test_chaos_verdict_writes_inf_as_a_string(tmp_path):
    from dataclasses import fields

    from fomc.analysis.chaos import ChaosVerdict

    values = {f.name: 0.0 for f in fields(ChaosVerdict)}
    values.update(verdict="periodic", chaotic=False, reason="r", lyapunov=math.nan,
                  lyapunov_slopes=[math.inf, -math.inf], k_values=[], status_counts={},
                  stopped_at=None, section_period=None, x1_range=(0.0, 1.0), settings={})
    document = json.loads(ChaosVerdict(**values).to_json(tmp_path / "v.json").read_text(),
                          parse_constant=pytest.fail)  # fmt: skip
    assert document["lyapunov"] is None and document["lyapunov_slopes"] == ["inf", "-inf"]


# -- output folders ------------------------------------------------------------------------------


def test_a_folder_of_someone_elses_files_is_refused(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(StoreError, match="holds files and no fomc-output.json"):
        claim(tmp_path, "simulate")
    # a study's results store is not a command's output either
    store = tmp_path / "store"
    store.mkdir()
    (store / "manifest.json").write_text('{"fomc_store": 1}')
    with pytest.raises(StoreError, match="no fomc-output.json"):
        claim(store, "upo")
    assert (tmp_path / "notes.txt").read_text() == "mine"


def test_another_commands_or_a_damaged_marker_is_refused(tmp_path):
    claim(tmp_path, "upo").begin(["orbits.json"])
    with pytest.raises(StoreError, match="holds the output of fomc upo, not of fomc chaos"):
        claim(tmp_path, "chaos")
    (tmp_path / MARKER_FILE).write_text("{not json")
    with pytest.raises(StoreError, match="not a fomc output marker"):
        claim(tmp_path, "upo")


def test_a_rerun_replaces_its_own_files_and_removes_its_stale_ones_only(tmp_path):
    out = tmp_path / "out"
    first = claim(out, "simulate")
    assert first.earlier == ()
    first.begin(["metrics.json", "k_hat.png", "states.png"])
    written = [out / "metrics.json", out / "k_hat.png"]
    for path in written:
        path.write_text("first")
    first.finish(written)
    (out / "my_notes.txt").write_text("mine")  # the user's, added later
    temporary = temporary_path(out / "metrics.json")
    temporary.write_text("left by a kill")

    second = claim(out, "simulate")
    assert set(second.earlier) == {"metrics.json", "k_hat.png"}
    second.begin(["metrics.json", "k_hat.png", "states.png"])
    assert not temporary.exists()  # fomc's own leftover
    (out / "metrics.json").write_text("second")
    second.finish([out / "metrics.json"])  # this run draws no k_hat.png
    assert sorted(p.name for p in out.iterdir()) == [MARKER_FILE, "metrics.json", "my_notes.txt"]
    assert (out / "my_notes.txt").read_text() == "mine"
    marker = json.loads((out / MARKER_FILE).read_text())
    assert marker == {"fomc_output": 1, "command": "simulate", "files": ["metrics.json"]}


def test_a_marker_cannot_point_outside_its_folder(tmp_path):
    outside = tmp_path / "precious.txt"
    outside.write_text("keep")
    out = tmp_path / "out"
    out.mkdir()
    (out / MARKER_FILE).write_text(json.dumps(
        {"fomc_output": 1, "command": "example", "files": ["../precious.txt", "/etc/hosts"]}))
    folder = claim(out, "example")
    assert folder.earlier == ()
    folder.begin([])
    folder.finish([])
    assert outside.read_text() == "keep"


def test_example_writes_only_into_its_own_folder(tmp_path, capsys):
    """Through the command line: an empty folder is written (with its marker), a rerun replaces
    its files (the figure of the first run, not drawn by the second, is removed), a folder of the
    user's is refused before anything runs."""
    out = tmp_path / "example"
    argv = ["example", "--batch", "2", "--t-end", "1", "--dt", "0.01", "--out", str(out)]
    assert cli.main(argv) == 0
    assert {p.name for p in out.iterdir()} == {MARKER_FILE, "final_states.csv",
                                               "duffing_open_loop.png"}  # fmt: skip
    (out / "mine.txt").write_text("mine")
    assert cli.main([*argv, "--no-plot"]) == 0
    assert {p.name for p in out.iterdir()} == {MARKER_FILE, "final_states.csv", "mine.txt"}
    assert len(pd.read_csv(out / "final_states.csv")) == 2
    capsys.readouterr()

    users = tmp_path / "users"
    users.mkdir()
    (users / "report.md").write_text("my report")
    assert cli.main([*argv[:-1], str(users)]) == 2
    assert "holds files and no fomc-output.json" in capsys.readouterr().err
    assert [p.name for p in users.iterdir()] == ["report.md"]
