"""The Python API (``fomc.load_study``, ``fomc.Study``, ``fomc.run`` -> ``Results``): the README's
example runs as it is, a run held in memory equals a run into a store and leaves nothing on disk,
its report is a store fomc's commands work on, errors name the study's fields and the functions'
arguments (the command line its options), and the library prints nothing: its messages are
logged, and the command line shows them as it always did."""

import json
import logging
import re
import shutil
import sys
import tempfile
from pathlib import Path

import pandas as pd
import pytest

import fomc
from fomc.cli import main
from fomc.errors import FomcInputError
from fomc.study.config import StudyErrors
from fomc.study.run import TABLE, run_study

sys.path.insert(0, str(Path(__file__).parent))
from test_store import SMALL  # noqa: E402
from test_study import tiny  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def _scratch_runs() -> set[str]:
    return {p.name for p in Path(tempfile.gettempdir()).glob("fomc-run-*")}


@pytest.fixture(scope="module")
def in_memory():
    """SMALL run with out=None, and the temporary folders that existed before it."""
    before = _scratch_runs()
    return fomc.run(fomc.Study.from_dict(SMALL)), before


@pytest.fixture(scope="module")
def stored(tmp_path_factory):
    out = tmp_path_factory.mktemp("stored") / "store"
    run_study(fomc.Study.from_dict(SMALL), out)
    return out


def test_the_readme_example_runs_as_it_is(tmp_path, monkeypatch, capsys):
    text = (ROOT / "README.md").read_text()
    marker = "<!-- tests/test_api.py runs the next code block as it is -->"
    code = re.search(r"```python\n(.*?)```", text[text.index(marker):], re.S).group(1)
    (tmp_path / "studies").mkdir()
    shutil.copy(ROOT / "studies" / "quickstart.toml", tmp_path / "studies")
    monkeypatch.chdir(tmp_path)
    before = _scratch_runs()
    # as in a fresh interpreter: no handler on the root logger (pytest's own are put back after)
    root = logging.getLogger()
    handlers, level = list(root.handlers), root.level
    for handler in handlers:
        root.removeHandler(handler)
    try:
        exec(compile(code, "README.md", "exec"), {"__name__": "readme"})
    finally:  # the example configures logging: leave it as it was
        for handler in root.handlers[:]:
            root.removeHandler(handler)
        for handler in handlers:
            root.addHandler(handler)
        root.setLevel(level)
    printed = capsys.readouterr()
    assert "<fomc Results of study 'quickstart': 2 cell(s) x 20 trajectories" in printed.out
    assert "success_low" in printed.out
    report = tmp_path / "runs" / "quickstart_small"
    assert (report / "report.md").is_file() and (report / "report.html").is_file()
    assert (report / "figures").is_dir()
    # nothing else was written: the in-memory run's store is gone
    assert sorted(p.name for p in tmp_path.iterdir()) == ["runs", "studies"]
    assert _scratch_runs() == before
    # and logging showed fomc's messages (basicConfig's handler writes to stderr)
    assert "cell 0: period-" in printed.err and "scenarios/s" in printed.err


def test_a_run_held_in_memory_is_the_run_into_a_store_and_leaves_nothing(in_memory, stored):
    results, before = in_memory
    assert results.store is None
    assert _scratch_runs() == before
    pd.testing.assert_frame_equal(results.table, pd.read_parquet(stored / TABLE),
                                  check_exact=True)  # fmt: skip
    manifest = json.loads((stored / "manifest.json").read_text())
    assert results.manifest["digest"] == manifest["digest"] == results.study.digest
    assert results.manifest["resolved"] == manifest["resolved"]
    summary = results.summary
    assert list(summary["controller"]) == ["linear"] and int(summary["trajectories"].iloc[0]) == 3
    assert summary["success"].iloc[0] == results.table["converged"].mean()


def test_the_repr_says_what_ran_and_how_it_went(in_memory):
    results, _ = in_memory
    text = repr(results)
    assert text.startswith("<fomc Results of study 'small': 1 cell(s) x 3 trajectories x 1 "
                           "controller(s) = 3 rows, in memory (no store)")  # fmt: skip
    share = 100 * results.table["converged"].mean()
    assert f"cell 0: linear {share:.1f} %" in text
    assert repr(results.study).startswith("<Study 'small': 3 trajectories x 1 cell(s) x 1 "
                                          "controller(s) (linear); duffing")  # fmt: skip


def test_a_report_of_an_in_memory_run_is_a_store_fomc_works_on(in_memory, tmp_path, capsys):
    results, _ = in_memory
    folder = tmp_path / "report"
    written = results.report(folder)
    assert folder / "report.md" in written and (folder / "report.html").is_file()
    back = fomc.load_results(folder)
    pd.testing.assert_frame_equal(back.table, results.table, check_exact=True)
    assert back.store == folder and back.study.digest == results.study.digest
    manifest = json.loads((folder / "manifest.json").read_text())
    assert "report.md" in manifest["report_files"]
    # fomc report rebuilds it, and a replay command of the report runs against it
    assert main(["report", str(folder)]) == 0
    assert main(["simulate", "--from", str(folder), "--cell", "0", "--trajectory", "1",
                 "--controller", "linear", "--no-plot"]) == 0  # fmt: skip
    capsys.readouterr()
    # again into the same folder: the same study, rebuilt; a store of another study is refused
    assert results.report(folder)
    other = tmp_path / "other"
    run_study(fomc.Study.from_dict(tiny(**{**_small_changes(), "study.seed": 8})), other)
    with pytest.raises(FomcInputError) as raised:
        results.report(other)
    assert raised.value.field == "path" and "a results store of this study" in raised.value.allowed
    with pytest.raises(FomcInputError) as raised:
        results.report()
    assert raised.value.field == "path" and "out=None" in raised.value.allowed


def _small_changes() -> dict:
    return {"study.name": "small", "study.trajectories": 3, "sweep": None, "engine.chunk": 1,
            "engine.samples": 0, "time.t_end": "3T", "controllers.adaptive": None}  # fmt: skip


def test_a_run_into_a_folder_is_its_store_and_reused(tmp_path):
    out = tmp_path / "store"
    results = fomc.run(SMALL, out=out)  # the study's tables as a dict work too
    assert results.store == out and (out / TABLE).is_file()
    again = fomc.run(fomc.Study.from_dict(SMALL), out=out)  # finished: reused, the same table
    pd.testing.assert_frame_equal(again.table, results.table, check_exact=True)
    written = again.report()  # into the store
    assert out / "report.md" in written
    assert "report.md" in json.loads((out / "manifest.json").read_text())["report_files"]


def test_a_study_is_built_and_changed_from_python():
    study = fomc.Study.from_dict(SMALL)
    changed = study.with_values({"study.trajectories": 5, "time.t_end": "4T",
                                 "sweep": {"plant.alpha": [0.95, 0.98]}})  # fmt: skip
    assert (changed.trajectories, len(changed.cells)) == (5, 2)
    assert changed.cells[0].t_end == pytest.approx(4 * changed.cells[0].period)
    assert study.trajectories == 3 and len(study.cells) == 1  # the original is untouched
    assert changed.with_values({"sweep": None}).digest != changed.digest
    with pytest.raises(StudyErrors) as raised:
        study.with_values({"plant.alpha": 1.5, "study.trajectories": 0})
    assert {e.field for e in raised.value.errors} == {"plant.alpha", "study.trajectories"}
    with pytest.raises(FomcInputError) as raised:
        study.with_values({"plant.alpha.x": 1})
    assert raised.value.field == "plant.alpha.x"
    with pytest.raises(FomcInputError) as raised:
        fomc.run(42)
    assert raised.value.field == "study"


def test_errors_raised_in_python_name_arguments_and_the_command_line_its_options(
        stored, tmp_path, capsys):  # fmt: skip
    from fomc.study.replay import replay_config

    changed = fomc.Study.from_dict({**SMALL, "study": {**SMALL["study"], "seed": 99}})
    for options, field in (({}, "out"), ({"resume": True}, "resume")):
        with pytest.raises(FomcInputError) as raised:
            fomc.run(changed, out=stored, **options)
        assert raised.value.field == field and "the study changed" in raised.value.allowed
        assert "`force`" in raised.value.allowed and "--" not in raised.value.allowed
    for argument, value in (("cell", 3), ("trajectory", 3), ("controller", "pid")):
        arguments = {"cell": 0, "trajectory": 0, "controller": "linear", argument: value}
        with pytest.raises(FomcInputError) as raised:
            replay_config(stored, **arguments)
        assert raised.value.field == argument
    with pytest.raises(FomcInputError) as raised:
        fomc.run(changed, resume=True)
    assert raised.value.field == "resume" and "out=None" in raised.value.allowed
    # the command line maps them to its options
    study = tmp_path / "changed.toml"
    study.write_text(_toml(changed.source))
    capsys.readouterr()
    assert main(["run", str(study), "--out", str(stored), "--resume", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("fomc: error: --resume: ") and "start over with --force" in err
    assert main(["run", str(study), "--out", str(stored), "--quiet", "--no-report"]) == 2
    assert capsys.readouterr().err.startswith("fomc: error: --out: ")
    assert main(["simulate", "--from", str(stored), "--cell", "3", "--trajectory", "0",
                 "--controller", "linear"]) == 2  # fmt: skip
    assert capsys.readouterr().err.startswith("fomc: error: --cell: got 3")


def _toml(data: dict) -> str:
    lines = []

    def value(v):
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{" + ", ".join(f"{json.dumps(k)} = {value(x)}" for k, x in v.items()) + "}"
        return repr(v)

    for table, content in data.items():
        lines.append(f"{table} = {value(content)}")
    return "\n".join(lines) + "\n"


def test_the_library_prints_nothing_and_logs_its_messages(tmp_path, capsys, caplog):
    with caplog.at_level(logging.INFO, logger="fomc"):
        fomc.run(SMALL, out=tmp_path / "store")
    printed = capsys.readouterr()
    assert (printed.out, printed.err) == ("", "")
    by_logger = {}
    for record in caplog.records:
        by_logger.setdefault(record.name, []).append(record.getMessage())
    assert any(m.startswith("cell 0: period-") for m in by_logger["fomc.study.run"])
    assert by_logger["fomc.study.progress"][-1].startswith("100.0% 3/3 scenarios")
    # a callback still hears them too
    said = []
    run_study(fomc.Study.from_dict(SMALL), tmp_path / "store", say=said.append)
    assert any("holds a run of this study: found 3 of 3 chunks" in line for line in said)
    assert capsys.readouterr().err == ""


def test_the_command_line_shows_the_messages_on_stderr_as_before(tmp_path, capsys):
    study = tmp_path / "small.toml"
    study.write_text(_toml(SMALL))
    assert main(["run", str(study), "--out", str(tmp_path / "a"), "--no-report"]) == 0
    err = capsys.readouterr().err.splitlines()
    assert err[0].startswith("study 'small': 3 trajectories x 1 cell(s)")
    assert err[1].startswith("cell 0: period-6.283 orbits of duffing (harmonic balance)")
    progress = [line for line in err if "scenarios/s" in line]
    assert progress[-1].startswith("100.0% 3/3 scenarios") and len(progress) == 3  # a chunk each
    assert main(["run", str(study), "--out", str(tmp_path / "b"), "--no-report", "--quiet"]) == 0
    assert capsys.readouterr().err == ""
    # the handler is the command's: gone once it returned
    assert not [h for h in logging.getLogger("fomc").handlers
                if not isinstance(h, logging.NullHandler)]
