"""fomc sensitivity on the command line and from Python: bad input is one line naming the field
(exit 2, no traceback, no Taichi, nothing written); a small closed-loop analysis writes its
tidy table, figures and report with the runs it counted."""

import subprocess
import sys
import tomllib
from pathlib import Path

import pandas as pd
import pytest

STUDY = Path(__file__).resolve().parent.parent / "studies" / "duffing_sensitivity.toml"


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "study.toml"
    path.write_text(text)
    return path


def _with(tmp_path: Path, old: str, new: str) -> Path:
    text = STUDY.read_text()
    assert old in text
    return _write(tmp_path, text.replace(old, new))


NO_LAWS = """
[study]
name = "fixed"
trajectories = 4
[plant]
system = "duffing"
[time]
t_end = "10T"
[controllers.linear]
kind = "linear"
"""


@pytest.mark.parametrize("options, field", [
    (["--n", "100"], "--n"),
    (["--n", "1e400"], "--n"),
    (["--n", "32"], "--n"),
    (["--n", "-64"], "--n"),
    (["--metrics", "nope"], "--metrics"),
    (["--metrics", ""], "--metrics"),
    (["--quantities", "theta1,nope"], "--quantities"),
    (["--quantities", "disturbance1_phase"], "--quantities"),  # fixed by the study: no law
    (["--controllers", "pyragas"], "--controllers"),
    (["--confidence", "nan"], "--confidence"),
    (["--confidence", "inf"], "--confidence"),
    (["--levels", "5"], "--levels"),
    (["--morris", "99999999"], "--morris"),
    (["--seed", "x"], "--seed"),
])  # fmt: skip
def test_bad_options_are_one_line_naming_the_option(options, field, tmp_path):
    from fomc.cli import main

    ran = subprocess.run([sys.executable, "-c", "import sys; from fomc.cli import main; "
                          "sys.exit(main(sys.argv[1:]))", "sensitivity", str(STUDY), "--out",
                          str(tmp_path / "out"), *options],
                         capture_output=True, text=True, timeout=120)  # fmt: skip
    assert ran.returncode == 2, ran.stderr
    lines = ran.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"fomc: error: {field}"), ran.stderr
    assert "Traceback" not in ran.stderr and not (tmp_path / "out").exists()
    assert main  # imported: the command exists


@pytest.mark.parametrize("old, new, field", [
    ("n = 256 ", "n = 100 ", "analysis.sensitivity.n"),
    ("n = 256 ", "n = 256.5 ", "analysis.sensitivity.n"),
    ("morris = 10 ", "morris = true ", "analysis.sensitivity.morris"),
    ("resamples = 1000", "resamples = 1000\nbogus = 1", "analysis.sensitivity.bogus"),
    ("confidence = 0.95", "confidence = 1e400", "analysis.sensitivity.confidence"),
    ("[analysis.sensitivity]", "[analysis.other]\n[analysis.sensitivity]", "analysis.other"),
    ('metrics = ["converged",', 'metrics = ["success",', "analysis.sensitivity.metrics"),
    ("morris = 10 ", 'quantities = ["theta9"]\nmorris = 10 ', "analysis.sensitivity.quantities"),
])  # fmt: skip
def test_bad_analysis_tables_are_refused_by_validate_and_by_the_command(old, new, field,
                                                                        tmp_path, capsys):
    from fomc.cli import main

    path = _with(tmp_path, old, new)
    for command in (["validate", str(path)], ["sensitivity", str(path), "--out",
                                              str(tmp_path / "out")]):  # fmt: skip
        assert main(command) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith(f"fomc: error: {field}"), err
    assert not (tmp_path / "out").exists()


def test_a_study_without_uncertainty_or_with_a_sweep_is_refused(tmp_path, capsys):
    from fomc.cli import main

    assert main(["sensitivity", str(_write(tmp_path, NO_LAWS))]) == 2
    assert capsys.readouterr().err.startswith("fomc: error: uncertainty: got 'no quantity drawn")
    swept = _with(tmp_path, "[analysis.sensitivity]", '[sweep]\n"metrics.tolerance" = [0.05, '
                  '0.1]\n\n[analysis.sensitivity]')  # fmt: skip
    assert main(["sensitivity", str(swept)]) == 2
    assert capsys.readouterr().err.startswith("fomc: error: sweep:")
    table = _with(tmp_path, "[analysis.sensitivity]", '[sweep]\n"analysis.sensitivity.n" = [64, '
                  '128]\n\n[analysis.sensitivity]')  # fmt: skip
    assert main(["validate", str(table)]) == 2
    assert "applies to every cell" in capsys.readouterr().err


def test_the_shipped_study_validates_and_its_analysis_does_not_enter_the_digest(tmp_path):
    import fomc

    study = fomc.load_study(STUDY)
    data = tomllib.loads(STUDY.read_text())
    data.pop("analysis")
    assert fomc.Study.from_dict(data).digest == study.digest


def test_a_small_closed_loop_analysis_writes_its_table_figures_and_report(tmp_path):
    import fomc

    data = tomllib.loads(STUDY.read_text())
    data["time"]["t_end"] = "9T"
    keep = ("theta3", "disturbance1_amplitude", "alpha")
    data["uncertainty"]["quantities"] = {k: v for k, v in data["uncertainty"]["quantities"].items()
                                         if k in keep}  # fmt: skip
    data["uncertainty"]["quantities"]["control_on"] = "3T"
    out = tmp_path / "sens"
    result = fomc.sensitivity(data, out=out, n=64, morris=2, resamples=200,
                              metrics=["converged", "periodicity_time"])  # fmt: skip
    assert result.evaluations == 2 * (64 * 5 + 2 * 4)
    table = pd.read_csv(out / "sensitivity.csv")
    assert list(table.columns[:10]) == ["controller", "metric", "quantity", "S1", "S1_low",
                                        "S1_high", "ST", "ST_low", "ST_high", "n"]  # fmt: skip
    assert len(table) == 2 * 2 * 3 and set(table["quantity"]) == set(keep)
    rows = pd.read_parquet(out / "evaluations.parquet")
    assert len(rows) == result.evaluations and set(rows["alpha"]) == {0.95, 0.98}
    report = (out / "report.md").read_text()
    for phrase in ("## Sobol' indices of periodicity_time", "Sum checks", "closed loops per "
                   "second", "Warning: the sample is too small", "## Morris screening"):
        assert phrase in report, phrase
    assert (out / "sensitivity_converged.png").stat().st_size > 1000
    assert "<img" in (out / "report.html").read_text()
    # a rerun into the same folder is its own; a folder of someone else's is refused
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("mine")
    with pytest.raises(fomc.FomcInputError):
        fomc.sensitivity(data, out=tmp_path / "mine", n=64, morris=0)
