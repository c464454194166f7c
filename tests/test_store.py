"""The results store and the command line around it: nothing outside runs/ by default, a complete
store reused, nothing written before a run can start, fomc's files only (marker, --force), every
file-system and store problem one line with exit status 2, chunk files verified on resume, one
step count, the CLI's checks of --workers / --scheduler / golden files, and no Taichi where no
kernel runs."""

import errno
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from fomc.cli import main
from fomc.errors import FomcInputError
from fomc.grid import step_count
from fomc.study.config import study_from_mapping
from fomc.study.run import TABLE, plan, run_study
from fomc.study.store import STORE_FORMAT

sys.path.insert(0, str(Path(__file__).parent))
from test_study import tiny  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]

# 3 trajectories in chunks of 1, one controller, 3 T: about a second of kernels
SMALL = tiny(**{
    "study.name": "small", "study.trajectories": 3, "sweep": None, "engine.chunk": 1,
    "engine.samples": 0, "time.t_end": "3T", "controllers.adaptive": None,
})  # fmt: skip
SMALL_TOML = """\
study = {name = "small", seed = 7, trajectories = 3}
plant = {system = "duffing", harmonics = 16}
time = {dt = 0.01, t_end = "3T", control_on = "1T"}
metrics = {steady_window = "1T"}
engine = {samples = 1, chunk = 1}
[controllers.linear]
kind = "linear"
"""


def _lines(say_calls: list[str], needle: str) -> list[str]:
    return [line for line in say_calls if needle in line]


def _no_temporaries(folder: Path) -> bool:
    return not [p for p in folder.rglob("*") if p.name.endswith(".tmp")]


def _one_error_line(capsys) -> str:
    """stderr of a main() call: exactly one line, 'fomc: error: ...', no traceback."""
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("fomc: error: "), err
    assert "Traceback" not in err
    return lines[0]


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """SMALL run once, uninterrupted: (store, table)."""
    out = tmp_path_factory.mktemp("reference") / "store"
    run_study(study_from_mapping(SMALL), out)
    return out, pd.read_parquet(out / TABLE)


@pytest.fixture
def store(reference, tmp_path):
    """A copy of the reference store to damage."""
    copy = tmp_path / "store"
    shutil.copytree(reference[0], copy)
    return copy


@pytest.fixture
def study_file(tmp_path):
    path = tmp_path / "small.toml"
    path.write_text(SMALL_TOML)
    return path


# -- 1. the main job leaves the repository as it was ---------------------------------------------


def test_the_readme_commands_write_only_under_the_gitignored_runs_folder(tmp_path):
    """From a fresh git repository holding the project's .gitignore and a tiny study, the README's
    commands (validate, run, run again, --resume, report, simulate --from, upo, chaos, simulate,
    example) leave `git status` clean, and every file they wrote is under runs/."""
    repo = tmp_path / "clone"
    repo.mkdir()
    shutil.copy(ROOT / ".gitignore", repo / ".gitignore")
    (repo / "studies").mkdir()
    (repo / "studies" / "small.toml").write_text(SMALL_TOML)
    git = ["git", "-c", "user.name=t", "-c", "user.email=t@t", "-C", str(repo)]
    subprocess.run([*git, "init", "-q"], check=True)
    subprocess.run([*git, "add", "-A"], check=True)
    subprocess.run([*git, "commit", "-qm", "clone"], check=True)
    commands = [
        ["validate", "studies/small.toml"],
        ["run", "studies/small.toml", "--quiet"],
        ["run", "studies/small.toml"],
        ["run", "studies/small.toml", "--resume", "--quiet", "--no-report"],
        ["report", "runs/small"],
        ["simulate", "--from", "runs/small", "--trajectory", "1", "--controller", "linear",
         "--no-plot"],
        ["upo", "--system", "duffing", "--harmonics", "16"],
        ["chaos", "--system", "duffing", "--t-end", "40", "--transient", "10", "--dt", "0.01",
         "--pairs", "2"],
        ["simulate", "--system", "duffing", "--controllers", "linear", "--t-end", "20",
         "--harmonics", "16", "--no-plot"],
        ["example", "--batch", "4", "--t-end", "2", "--dt", "0.01", "--no-plot"],
    ]  # fmt: skip
    script = (
        "import json, sys; from fomc.cli import main; "
        "codes = [main(c) for c in json.loads(sys.argv[1])]; print(json.dumps(codes))"
    )
    environment = {**os.environ, "PYTHONPATH": str(ROOT)}
    ran = subprocess.run(
        [sys.executable, "-c", script, json.dumps(commands)], cwd=repo, env=environment,
        capture_output=True, text=True, timeout=900,
    )  # fmt: skip
    assert ran.returncode == 0, ran.stderr
    assert json.loads(ran.stdout.strip().splitlines()[-1]) == [0] * len(commands), ran.stderr
    assert "found 3 of 3 chunks complete: reusing them" in ran.stderr
    status = subprocess.run([*git, "status", "--porcelain", "--untracked-files=all"],
                            capture_output=True, text=True, check=True)  # fmt: skip
    assert status.stdout == ""
    written = subprocess.run([*git, "ls-files", "--others", "--ignored", "--exclude-standard"],
                             capture_output=True, text=True, check=True).stdout.split()  # fmt: skip
    written = [name for name in written if "__pycache__" not in name]
    assert written and all(name.startswith("runs/") for name in written), written
    for folder in ("runs/small", "runs/upo/duffing", "runs/chaos/duffing", "runs/simulate/duffing",
                   "runs/example", "runs/small/replay"):  # fmt: skip
        assert any(name.startswith(folder + "/") for name in written), folder


def test_a_study_named_dot_has_no_default_folder(tmp_path, monkeypatch, capsys):
    study = tmp_path / "dot.toml"
    study.write_text(SMALL_TOML.replace('name = "small"', 'name = "."'))
    monkeypatch.chdir(tmp_path)
    assert main(["run", str(study), "--quiet"]) == 2
    assert "study.name" in _one_error_line(capsys)
    assert not (tmp_path / "runs").exists()


def test_the_rebuild_script_names_every_shipped_report():
    """scripts/rebuild_reports.sh is the one writer of reports/: each committed study report and
    reports/paper/run.sh."""
    script = (ROOT / "scripts" / "rebuild_reports.sh").read_text()
    shipped = [p.name for p in (ROOT / "reports").iterdir()
               if (p / "manifest.json").exists()]  # fmt: skip
    assert shipped
    for name in shipped:
        assert name in script and (ROOT / "studies" / f"{name}.toml").exists(), name
    assert '--out "reports/$name" --force' in script and "reports/paper/run.sh" in script


# -- 2. a complete store is reused; nothing is written before a run can start -----------------


def test_a_complete_store_is_reused_not_recomputed(store, reference):
    said = []
    summary = run_study(study_from_mapping(SMALL), store, say=said.append)
    assert summary.chunks_run == 0 and summary.chunks_reused == 3
    assert _lines(said, "found 3 of 3 chunks complete: reusing them")
    pd.testing.assert_frame_equal(pd.read_parquet(store / TABLE), reference[1], check_exact=True)


def test_a_finished_store_without_its_chunk_files_reuses_its_table(store, reference):
    """As in a clone of committed results (chunks/ is not committed): the finished table of the
    same study is reused; a table that is not whole is not, and the chunks are computed."""
    for path in (store / "chunks").iterdir():
        path.unlink()
    said = []
    summary = run_study(study_from_mapping(SMALL), store, say=said.append)
    assert summary.chunks_run == 0
    assert _lines(said, "found its table (3 rows) and 0 of 3 chunk files: reusing the table")
    pd.testing.assert_frame_equal(pd.read_parquet(store / TABLE), reference[1], check_exact=True)
    partial = pd.read_parquet(store / TABLE).iloc[:2]
    partial.to_parquet(store / TABLE, index=False)  # a table that is not the whole study
    said.clear()
    summary = run_study(study_from_mapping(SMALL), store, say=said.append)
    assert summary.chunks_run == 3 and _lines(said, "found 0 of 3 chunks complete")
    pd.testing.assert_frame_equal(pd.read_parquet(store / TABLE), reference[1], check_exact=True)


def test_a_failing_orbit_search_leaves_nothing_written(tmp_path, monkeypatch, store):
    """A cell that cannot be prepared (here: the orbit search refuses the rule) stops the run
    before any folder or file is made, and leaves an existing store byte for byte as it was."""
    import fomc.orbits

    def refuse(*_, **__):
        raise FomcInputError("plant.orbit_rule", "index:99", "an orbit index below 3")

    monkeypatch.setattr(fomc.orbits, "find_orbits", refuse)
    fresh = tmp_path / "fresh"
    with pytest.raises(FomcInputError) as raised:
        run_study(study_from_mapping(SMALL), fresh)
    assert raised.value.field == "plant.orbit_rule"
    assert not fresh.exists()
    before = {p: p.read_bytes() for p in store.rglob("*") if p.is_file()}
    with pytest.raises(FomcInputError):
        run_study(study_from_mapping(SMALL), store, force=True)
    assert {p: p.read_bytes() for p in store.rglob("*") if p.is_file()} == before


# -- 3. ownership: the marker, foreign folders, --force, temporaries, chunk checks -------------


def test_the_manifest_carries_the_marker_and_every_resolved_setting(reference):
    manifest = json.loads((reference[0] / "manifest.json").read_text())
    assert manifest["fomc_store"] == STORE_FORMAT == 1
    assert isinstance(manifest["resolved"], dict) and manifest["resolved"]
    assert manifest["chunks"] == [c.file_name for c in plan(study_from_mapping(SMALL))]


def test_a_folder_of_someone_else_s_files_is_refused_and_left_alone(tmp_path, study_file, capsys):
    folder = tmp_path / "mine"
    folder.mkdir()
    (folder / "report.md").write_text("my notes")
    (folder / "summary.csv").write_text("a,b\n1,2\n")
    for extra in ([], ["--force"]):
        assert main(["run", str(study_file), "--out", str(folder), "--quiet", *extra]) == 2
        line = _one_error_line(capsys)
        assert str(folder) in line and "no fomc manifest" in line
    assert sorted(p.name for p in folder.iterdir()) == ["report.md", "summary.csv"]
    assert (folder / "report.md").read_text() == "my notes"


def test_force_deletes_only_the_files_fomc_wrote(tmp_path, study_file):
    out = tmp_path / "store"
    assert main(["run", str(study_file), "--out", str(out), "--quiet"]) == 0
    manifest = json.loads((out / "manifest.json").read_text())
    assert "report.md" in manifest["report_files"]
    assert any(name.startswith("figures/") for name in manifest["report_files"])
    theirs = {
        out / "notes.md": "mine",
        out / "chunks" / "mine.parquet": "not fomc's",
        out / "chunks" / "notes.txt": "keep",
        out / "figures" / "my_plot.png": "png",
    }
    for path, text in theirs.items():
        path.write_text(text)
    old_figure = out / "figures" / "convergence_time_ecdf.png"
    old_figure.write_bytes(b"a stale figure")
    # a changed study (chunks of 2 instead of 1) into the same folder: --force starts over
    study_file.write_text(SMALL_TOML.replace("chunk = 1", "chunk = 2"))
    assert main(["run", str(study_file), "--out", str(out), "--quiet", "--force",
                 "--no-report"]) == 0  # fmt: skip
    for path, text in theirs.items():
        assert path.read_text() == text, path
    chunks = sorted(p.name for p in (out / "chunks").glob("cell*.parquet"))
    assert chunks == ["cell0000_traj00000000.parquet", "cell0000_traj00000002.parquet"]
    assert not old_figure.exists()  # fomc's own figure of the old run went with it
    assert json.loads((out / "manifest.json").read_text())["report_files"] == []
    # a report rebuilt beside the user's figure does not claim it
    assert main(["report", str(out)]) == 0
    assert "figures/my_plot.png" not in json.loads((out / "manifest.json").read_text())[
        "report_files"]  # fmt: skip


def test_stale_temporary_files_are_removed_at_start(store):
    stale = [store / ".manifest.json.4242.tmp", store / "chunks" / ".cell0000_traj00000001"
             ".parquet.77.tmp"]  # fmt: skip
    for path in stale:
        path.write_bytes(b"half a file")
    theirs = store / ".notes.tmp"  # not a name fomc makes: not fomc's to remove
    theirs.write_text("mine")
    said = []
    run_study(study_from_mapping(SMALL), store, say=said.append)
    assert not any(path.exists() for path in stale)
    assert theirs.read_text() == "mine"
    assert _lines(said, "removed 2 temporary file(s)")


def test_corrupted_foreign_and_misplaced_chunks_are_named_and_recomputed(store, reference,
                                                                         tmp_path):  # fmt: skip
    (store / TABLE).unlink()  # as after an interrupted run: the chunks are all there is
    chunks = store / "chunks"
    names = [c.file_name for c in plan(study_from_mapping(SMALL))]
    truncated = chunks / names[0]
    truncated.write_bytes(truncated.read_bytes()[:300])
    other = tmp_path / "other"  # the same chunk of a study with another seed
    run_study(study_from_mapping({**SMALL, "study": {**SMALL["study"], "seed": 8}}), other)
    shutil.copy(other / "chunks" / names[1], chunks / names[1])
    shutil.copy(reference[0] / "chunks" / names[0], chunks / names[2])  # trajectory 0 as 2
    said = []
    summary = run_study(study_from_mapping(SMALL), store, resume=True, say=said.append)
    assert summary.chunks_run == 3 and summary.chunks_reused == 0
    assert "not a readable parquet file" in _lines(said, names[0])[0]
    assert "a chunk of another study" in _lines(said, names[1])[0]
    assert "expected cell 0 trajectories 2..3" in _lines(said, names[2])[0]
    assert _lines(said, "found 0 of 3 chunks complete")
    pd.testing.assert_frame_equal(pd.read_parquet(store / TABLE), reference[1], check_exact=True)


def _damage(store: Path, how: str) -> None:
    if how == "truncated manifest":
        path = store / "manifest.json"
        path.write_bytes(path.read_bytes()[:200])
    elif how == "manifest not an object":
        (store / "manifest.json").write_text("[1, 2]\n")
    elif how == "manifest without its cells":
        manifest = json.loads((store / "manifest.json").read_text())
        del manifest["cells"]
        (store / "manifest.json").write_text(json.dumps(manifest))
    elif how == "missing manifest":
        (store / "manifest.json").unlink()
    elif how == "truncated table":
        path = store / TABLE
        path.write_bytes(path.read_bytes()[:500])
    # readable parquet files that are not what fomc wrote: a KeyError or IndexError in the report
    elif how == "foreign table":
        pd.DataFrame({"a": [1.0]}).to_parquet(store / TABLE)
    elif how == "empty table":
        pd.read_parquet(store / TABLE).iloc[:0].to_parquet(store / TABLE)
    elif how == "a text column in the table":
        pd.read_parquet(store / TABLE).assign(convergence_time="x").to_parquet(store / TABLE)
    elif how == "corrupted samples":
        (store / "samples.parquet").write_bytes(b"PAR1 and nothing else")
    elif how == "foreign samples":
        pd.DataFrame({"a": [1.0]}).to_parquet(store / "samples.parquet")


@pytest.mark.parametrize("command, damage", [
    ("run", "truncated manifest"),
    ("run", "manifest not an object"),
    ("report", "truncated manifest"),
    ("report", "missing manifest"),
    ("report", "manifest without its cells"),
    ("simulate", "manifest without its cells"),
    ("report", "truncated table"),
    ("report", "foreign table"),
    ("report", "empty table"),
    ("report", "a text column in the table"),
    ("report", "corrupted samples"),
    ("report", "foreign samples"),
    ("simulate", "truncated manifest"),
    ("simulate", "missing manifest"),
    ("regress", "truncated manifest"),
])  # fmt: skip
def test_a_broken_store_is_one_line_and_exit_2(command, damage, store, study_file, tmp_path,
                                              capsys):  # fmt: skip
    _damage(store, damage)
    golden = tmp_path / "golden.json"
    golden.write_text('{"rows": []}\n')
    argv = {
        "run": ["run", str(study_file), "--out", str(store), "--quiet"],
        "report": ["report", str(store)],
        "simulate": ["simulate", "--from", str(store), "--trajectory", "0", "--controller",
                     "linear", "--no-plot"],
        "regress": ["regress", str(study_file), str(golden), "--out", str(store)],
    }[command]  # fmt: skip
    assert main(argv) == 2
    line = _one_error_line(capsys)
    assert str(store) in line


@pytest.mark.parametrize("where", ["a file", "below a file", "ENOSPC on a chunk",
                                   "ENOSPC on the manifest", "a read-only folder"])  # fmt: skip
def test_a_file_system_problem_is_one_line_exit_2_and_leaves_no_temporary(
    where, tmp_path, study_file, monkeypatch, capsys
):
    out = tmp_path / "out"
    if where == "a file":
        out.write_text("a file of mine")
    elif where == "below a file":
        (tmp_path / "plain").write_text("a file of mine")
        out = tmp_path / "plain" / "out"
    elif where == "ENOSPC on a chunk":
        import pyarrow.parquet as pq

        real_write_table = pq.write_table

        def full_disk(table, path, *args, **kwargs):  # half a chunk, then the disk is full
            if "cell0000" not in str(path):
                return real_write_table(table, path, *args, **kwargs)
            Path(path).write_bytes(b"PAR1 half a chunk")
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))

        monkeypatch.setattr(pq, "write_table", full_disk)
    elif where == "ENOSPC on the manifest":
        import pathlib

        real_write_text = pathlib.Path.write_text

        def full_disk(self, text, *args, **kwargs):  # half the manifest, then the disk is full
            if not self.name.startswith(".manifest.json"):
                return real_write_text(self, text, *args, **kwargs)
            real_write_text(self, text[:10], *args, **kwargs)
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(self))

        monkeypatch.setattr(pathlib.Path, "write_text", full_disk)
    elif where == "a read-only folder":
        out.mkdir()
        out.chmod(0o500)
        if os.geteuid() == 0:  # root writes anyway: let the permission check see what a user would
            real_access = os.access
            monkeypatch.setattr(os, "access", lambda p, mode: real_access(p, mode) and p != out)
    assert main(["run", str(study_file), "--out", str(out), "--quiet", "--no-report"]) == 2
    line = _one_error_line(capsys)
    if where.startswith("ENOSPC"):
        assert "No space left on device" in line
    assert _no_temporaries(tmp_path)


def test_an_os_error_is_one_line_and_a_bug_stays_a_traceback(monkeypatch, capsys, study_file):
    from fomc.cli import study as cli_study

    def denied(_):
        raise PermissionError(errno.EACCES, "Permission denied", "/somewhere/manifest.json")

    monkeypatch.setattr(cli_study, "run_validate", denied)
    assert main(["validate", str(study_file)]) == 2
    assert _one_error_line(capsys) == ("fomc: error: /somewhere/manifest.json: Permission denied")

    def bug(_):
        raise ZeroDivisionError("a bug")

    monkeypatch.setattr(cli_study, "run_validate", bug)
    with pytest.raises(ZeroDivisionError):
        main(["validate", str(study_file)])


def test_write_json_is_atomic(tmp_path, monkeypatch):
    import pathlib

    from fomc.io.json_output import write_json

    path = write_json(tmp_path / "m.json", {"a": 1})
    real = pathlib.Path.write_text

    def full(self, text, *args, **kwargs):
        real(self, text[:3], *args, **kwargs)
        raise OSError(errno.ENOSPC, "No space left on device", str(self))

    monkeypatch.setattr(pathlib.Path, "write_text", full)
    with pytest.raises(OSError):
        write_json(path, {"a": 2})
    assert json.loads(path.read_text()) == {"a": 1}  # the old file, whole
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.json"]


# -- 4. provenance: versions, --no-cache ---------------------------------------------------------


def _edit_manifest(store: Path, change) -> None:
    path = store / "manifest.json"
    manifest = json.loads(path.read_text())
    change(manifest)
    path.write_text(json.dumps(manifest))


def test_resuming_a_store_of_another_fomc_version_or_format_is_refused(store, capsys,
                                                                        study_file):  # fmt: skip
    _edit_manifest(store, lambda m: m["versions"].update(fomc="0.0.1"))
    with pytest.raises(FomcInputError) as raised:
        run_study(study_from_mapping(SMALL), store, resume=True)
    # the argument of run_study that asked for it (fomc run names its option: --resume)
    assert raised.value.field == "resume" and "written by fomc 0.0.1" in str(raised.value)
    _edit_manifest(store, lambda m: m.pop("fomc_store"))  # a manifest from before the marker
    with pytest.raises(FomcInputError) as raised:
        run_study(study_from_mapping(SMALL), store)
    assert "format 0" in str(raised.value)
    # --force starts such a store over, deleting the chunk files its manifest lists
    summary = run_study(study_from_mapping(SMALL), store, force=True)
    assert summary.chunks_run == 3 and summary.chunks_reused == 0


def test_no_cache_reaches_the_orbit_search(tmp_path, study_file, monkeypatch):
    import fomc.orbits

    seen, original = [], fomc.orbits.find_orbits

    def recording(*args, **options):
        seen.append(options.get("use_cache"))
        return original(*args, **options)

    monkeypatch.setattr(fomc.orbits, "find_orbits", recording)
    out = tmp_path / "out"
    assert main(["run", str(study_file), "--out", str(out), "--quiet", "--no-report",
                 "--no-cache"]) == 0  # fmt: skip
    assert seen == [False]
    assert json.loads((out / "manifest.json").read_text())["orbit_cache"] is False


# -- 5. one step count ---------------------------------------------------------------------------


def test_the_manifest_and_the_throughput_count_the_engine_s_steps(tmp_path):
    """t_end = 25 s at dt = T / 628: 2498.7 steps, which round() makes 2499 and the engine 2498."""
    data = tiny(**{"study.trajectories": 2, "sweep": None, "controllers.adaptive": None,
                   "engine.samples": 0, "time.t_end": 25.0})  # fmt: skip
    study = study_from_mapping(data)
    cell = study.cells[0]
    steps = step_count(cell.t_end, cell.dt)
    assert (steps, round(cell.t_end / cell.dt)) == (2498, 2499)
    summary = run_study(study, tmp_path)
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    table = pd.read_parquet(tmp_path / TABLE)
    assert manifest["cells"][0]["steps"] == steps
    assert (table.loc[table["status"] == "OK", "steps_completed"] == steps).all()
    assert summary.trajectory_steps == 2 * steps


# -- 6. --workers, --scheduler --------------------------------------------------------------------


@pytest.mark.parametrize("workers", ["0", "-2"])
def test_workers_below_one_is_an_error_naming_workers(workers, study_file, capsys):
    assert main(["run", str(study_file), "--workers", workers]) == 2
    assert _one_error_line(capsys).startswith(f"fomc: error: --workers: got {workers}")


def test_a_malformed_scheduler_address_says_so(study_file, capsys, tmp_path):
    pytest.importorskip("distributed", reason="Dask is an optional extra")
    out = tmp_path / "out"
    assert main(["run", str(study_file), "--scheduler", "not-an-address", "--out", str(out),
                 "--quiet"]) == 2  # fmt: skip
    line = _one_error_line(capsys)
    assert "--scheduler" in line and "not an address" in line and "no answer" not in line
    assert not out.exists()


# -- 7. regress: golden files ----------------------------------------------------------------------


def test_a_missing_golden_file_is_an_error_naming_it(tmp_path, study_file, capsys):
    missing = tmp_path / "golden" / "missing.json"
    assert main(["regress", str(study_file), str(missing)]) == 2
    assert str(missing) in _one_error_line(capsys)
    assert not missing.exists() and not missing.parent.exists()


@pytest.mark.parametrize("text", ['{"rows": [{"cell": 0, "contr', '{"rows": 3}', "\xff\xfe"])
def test_a_corrupted_golden_file_is_one_line_exit_2(text, tmp_path, study_file, capsys):
    golden = tmp_path / "golden.json"
    golden.write_bytes(text.encode("latin-1"))
    assert main(["regress", str(study_file), str(golden)]) == 2
    assert "not a valid golden file" in _one_error_line(capsys)


# -- 8. no Taichi where no kernel runs ------------------------------------------------------------


def test_validate_report_and_a_refused_regress_start_no_taichi(reference, study_file, tmp_path):
    script = (
        "import json, sys; from fomc.cli import main; from fomc.engine import runtime; "
        "codes = [main(c) for c in json.loads(sys.argv[1])]; "
        "print(json.dumps([codes, runtime.current_runtime() is None]))"
    )
    report_copy = tmp_path / "store"
    shutil.copytree(reference[0], report_copy)
    commands = [["validate", str(study_file)], ["report", str(report_copy)],
                ["regress", str(study_file), str(tmp_path / "missing.json")]]  # fmt: skip
    ran = subprocess.run(
        [sys.executable, "-c", script, json.dumps(commands)], capture_output=True, text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)}, timeout=600,
    )  # fmt: skip
    codes, no_runtime = json.loads(ran.stdout.strip().splitlines()[-1])
    assert codes == [0, 0, 2], ran.stderr
    assert no_runtime, "Taichi was started"


# -- 9. found by trying it as a new user -------------------------------------------------------

_HOLD_LOCK = (
    "import fcntl, os, sys, time; "
    "descriptor = os.open(sys.argv[1], os.O_RDWR | os.O_CREAT); "
    "fcntl.flock(descriptor, fcntl.LOCK_EX); print('held', flush=True); time.sleep(60)"
)


def test_a_second_run_into_a_store_being_written_is_refused_with_one_line(store, study_file,
                                                                          capsys):  # fmt: skip
    """Two runs into one --out at once: the second used to remove the first one's temporary
    chunk files (the first then failed: '.cell0000_traj00000010.parquet.29732.tmp: No such file
    or directory'). Now the one writing holds ``.fomc.lock`` and the other stops at once."""
    manifest_before = (store / "manifest.json").read_bytes()
    holder = subprocess.Popen([sys.executable, "-c", _HOLD_LOCK, str(store / ".fomc.lock")],
                              stdout=subprocess.PIPE, text=True)  # fmt: skip
    try:
        assert holder.stdout.readline().strip() == "held"
        assert main(["run", str(study_file), "--out", str(store), "--quiet"]) == 2
        line = _one_error_line(capsys)
        assert str(store) in line and "another fomc command is writing this store" in line
        assert main(["report", str(store)]) == 2
        assert "another fomc command" in _one_error_line(capsys)
        with pytest.raises(FomcInputError, match="another fomc command"):
            run_study(study_from_mapping(SMALL), store)
        assert (store / "manifest.json").read_bytes() == manifest_before  # nothing touched
    finally:
        holder.kill()
        holder.wait()
    # the holder is gone (killed): its lock went with it, and the next run goes ahead
    summary = run_study(study_from_mapping(SMALL), store)
    assert summary.chunks_reused == 3 and not (store / ".fomc.lock").exists()


def test_the_store_lock_is_reentrant_and_leaves_no_trace(tmp_path):
    from fomc.study.store import LOCK, exclusive

    out = tmp_path / "new"
    with exclusive(out):
        assert (out / LOCK).is_file()
        with exclusive(out):  # the CLI holds it around run_study, which takes it again
            pass
        assert (out / LOCK).is_file()
    assert not out.exists()  # created for the lock, nothing written: removed again
    kept = tmp_path / "kept"
    with exclusive(kept):
        (kept / "manifest.json").write_text("{}")
    assert sorted(p.name for p in kept.iterdir()) == ["manifest.json"]


def test_a_broken_chunk_of_a_finished_store_is_named_and_recomputed(store, reference):
    """A finished store whose table is whole used to reuse the table and say nothing about a
    truncated chunk file beside it ('0 chunks run, 3 reused'): the chunk stayed broken."""
    name = plan(study_from_mapping(SMALL))[1].file_name
    chunk = store / "chunks" / name
    chunk.write_bytes(chunk.read_bytes()[:100])
    said = []
    summary = run_study(study_from_mapping(SMALL), store, resume=True, say=said.append)
    assert summary.chunks_run == 1 and summary.chunks_reused == 2
    assert "not a readable parquet file" in _lines(said, name)[0]
    reread = pd.read_parquet(chunk)
    assert len(reread) == 1
    pd.testing.assert_frame_equal(pd.read_parquet(store / TABLE), reference[1], check_exact=True)


def test_a_full_disk_in_a_parquet_write_names_the_file(tmp_path, monkeypatch, capsys):
    """pyarrow's OSError of a full disk names no file ('fomc: error: Error writing bytes to file.
    Detail: [errno 28] No space left on device'): the line now names the file."""
    import pyarrow.parquet as pq

    from fomc.study.store import write_parquet

    def full_disk(table, where, **options):
        Path(where).write_bytes(b"PAR1 half")
        raise OSError("Error writing bytes to file. Detail: [errno 28] No space left on device")

    monkeypatch.setattr(pq, "write_table", full_disk)
    target = tmp_path / "chunk.parquet"
    with pytest.raises(OSError) as raised:
        write_parquet(pd.DataFrame({"a": [1.0]}), target)
    assert raised.value.filename == str(target) and "No space left" in raised.value.strerror
    assert list(tmp_path.iterdir()) == []  # neither the file nor its temporary


def test_a_golden_path_that_cannot_be_a_file_is_refused_before_the_run(tmp_path, study_file,
                                                                       capsys):  # fmt: skip
    """``fomc regress STUDY FOLDER`` used to run the study, then say 'FOLDER: Is a directory';
    a golden path below a file said 'File exists'."""
    assert main(["regress", str(study_file), str(tmp_path)]) == 2
    assert "a folder, not a golden file" in _one_error_line(capsys)
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    assert main(["regress", str(study_file), str(blocker / "golden.json"), "--update"]) == 2
    assert f"below {blocker}, which is a file" in _one_error_line(capsys)


def test_report_worst_below_zero_is_an_error(reference, capsys):
    assert main(["report", str(reference[0]), "--worst", "-3"]) == 2
    assert _one_error_line(capsys).startswith("fomc: error: --worst: got -3")


def test_a_report_deletes_no_figure_of_the_user_s_that_matches_its_names(store, capsys):
    """The report removed every ``figures/paired_*.png`` (its names) before drawing, a user's
    file of that name in a fomc store too; now only the files the manifest lists as fomc's."""
    assert main(["report", str(store)]) == 0
    mine = store / "figures" / "paired_mine_vs_theirs.png"
    mine.write_bytes(b"the user's figure")
    assert main(["report", str(store)]) == 0
    assert mine.read_bytes() == b"the user's figure"
    listed = json.loads((store / "manifest.json").read_text())["report_files"]
    assert "figures/paired_mine_vs_theirs.png" not in listed


def test_a_plant_without_a_upo_for_a_linear_controller_is_one_line_naming_it(tmp_path,
                                                                             monkeypatch):
    """The line read "controllers.linear: got 'no unstable period-T orbit found in cell 0';
    allowed: a plant with a UPO": it now says what the controller needs, where the search ran
    and what to change; nothing is written."""
    from types import SimpleNamespace

    import fomc.orbits

    monkeypatch.setattr(fomc.orbits, "find_orbits", lambda *_, **__: SimpleNamespace(
        target=None, target_index=None, orbits=[]))  # fmt: skip
    out = tmp_path / "out"
    with pytest.raises(FomcInputError) as raised:
        run_study(study_from_mapping(SMALL), out)
    assert raised.value.field == "controllers.linear"
    assert "kind = 'linear' (it tracks the UPO)" in str(raised.value)
    assert "the orbit search of duffing at alpha = " in str(raised.value)
    assert "found none in cell 0" in str(raised.value) and not out.exists()


def test_force_on_a_store_from_before_the_marker_removes_its_report_too(store, capsys):
    """The committed reports were written before the manifest listed the report's files:
    scripts/rebuild_reports.sh (--force) left their old figures (paired_steady_state_error.png)
    beside the new report. Format 0: the report's files by their names are fomc's."""
    assert main(["report", str(store)]) == 0
    old_figure = store / "figures" / "paired_steady_state_error.png"
    old_figure.write_bytes(b"a figure of an older fomc")
    mine = store / "figures" / "my_plot.png"
    mine.write_bytes(b"the user's")

    def to_format_0(manifest):
        del manifest["fomc_store"], manifest["report_files"]

    _edit_manifest(store, to_format_0)
    said = []
    run_study(study_from_mapping(SMALL), store, force=True, say=said.append)
    assert not old_figure.exists() and not (store / "report.md").exists()
    assert not (store / "summary.csv").exists()
    assert mine.read_bytes() == b"the user's"


def test_a_rerun_replaces_sample_series_that_are_not_this_study_s(tmp_path, study_file, capsys):
    """A finished store's samples.parquet was reused whenever it read as parquet: a foreign one
    stayed, and every report of the store failed on it. Now only series labelled with the
    study's digest are reused."""
    out = tmp_path / "out"
    assert main(["run", str(study_file), "--out", str(out), "--quiet", "--no-report"]) == 0
    written = pd.read_parquet(out / "samples.parquet")
    pd.DataFrame({"a": [1.0]}).to_parquet(out / "samples.parquet")
    assert main(["run", str(study_file), "--out", str(out), "--quiet"]) == 0
    pd.testing.assert_frame_equal(pd.read_parquet(out / "samples.parquet"), written,
                                  check_exact=True)  # fmt: skip
    assert (out / "report.md").is_file()
