"""The command line: version, help, the example run and user errors without tracebacks."""

import subprocess
import sys

import pandas as pd
import pytest

import fomc


def _fomc(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "fomc", *args], capture_output=True, text=True, cwd=cwd, timeout=600
    )


def test_version_and_help():
    version = _fomc("--version")
    assert version.returncode == 0
    assert version.stdout.strip() == f"fomc {fomc.__version__}"
    helped = _fomc("--help")
    assert helped.returncode == 0
    assert "example" in helped.stdout and "bench" in helped.stdout


def test_example_run_writes_its_table_and_figure(tmp_path):
    run = _fomc(
        "example", "--batch", "8", "--t-end", "5", "--dt", "0.01", "--out", str(tmp_path / "out")
    )
    assert run.returncode == 0, run.stderr
    assert "8 trajectories" in run.stdout and "OK: 8" in run.stdout
    table = pd.read_csv(tmp_path / "out" / "final_states.csv")
    assert len(table) == 8 and set(table["status"]) == {"OK"}
    assert (tmp_path / "out" / "duffing_open_loop.png").stat().st_size > 10_000


def test_bad_option_is_one_line_on_stderr_with_status_2(tmp_path):
    run = _fomc("example", "--dt", "-0.5", "--out", str(tmp_path))
    assert run.returncode == 2
    assert run.stderr.strip() == "fomc: error: --dt: got -0.5; allowed: a number in (0, 1.5708]"
    assert "Traceback" not in run.stderr
    # argparse's own refusals are one line too, in the same form
    run = _fomc("example", "--batch", "many", "--out", str(tmp_path))
    assert (run.returncode, run.stderr.strip()) == (
        2, "fomc: error: --batch: got 'many'; allowed: an integer")  # fmt: skip


def test_validate_imports_neither_the_solver_nor_pandas():
    """``fomc.engine`` imports its names on first use: a plant (imported by ``fomc validate``)
    pulls ``fomc.engine.runtime`` only, not the PECE solver and, through its Solution, pandas."""
    from pathlib import Path

    code = (
        "import sys; from fomc.cli import main; status = main(['validate', "
        "'studies/quickstart.toml']); print(status, sorted(m for m in ('pandas', "
        "'fomc.engine.pece', 'fomc.engine.solution') if m in sys.modules))"
    )
    ran = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=Path(__file__).parents[1], timeout=120)  # fmt: skip
    assert ran.stdout.strip().splitlines()[-1] == "0 []", ran.stdout + ran.stderr
    # and the lazy names still resolve
    import fomc.engine as engine

    assert engine.solve.__module__ == "fomc.engine.pece" and "Solution" in dir(engine)
    with pytest.raises(AttributeError):
        engine.no_such_name  # noqa: B018


def test_quick_benchmark_runs_and_reports_every_section():
    """A smoke run of `fomc bench --quick` (the figures come from the full run, not from here)."""
    import io

    from fomc.apps.bench import run_benchmark

    output = io.StringIO()
    results = run_benchmark(quick=True, stream=output)
    text = output.getvalue()
    for memory in ("full", "compressed"):
        assert {1000, 4000} <= set(results[memory])
        assert all(results[memory][n]["rate"] > 0 for n in (1000, 4000))
    # the compressed runs meet their tolerance and stay near the full-memory states
    for tolerance, row in results["tolerances"].items():
        assert row["max_relative_weight_error"] <= tolerance
        assert row["state_error"] < 1e-3
    for phrase in ("NumPy implementation", "pycaputo", "one task per trajectory", "layout"):
        assert phrase in text


def test_only_commands_that_run_kernels_take_arch(capsys):
    """validate and report start no Taichi, so a backend option there would mean nothing; regress
    always runs its study, so it takes one. Every command is one or the other."""
    from fomc.cli import KERNEL_COMMANDS, PLAIN_COMMANDS, _parser, main

    parser = _parser()
    choices = parser._subparsers._group_actions[0].choices
    assert set(choices) == KERNEL_COMMANDS | PLAIN_COMMANDS
    assert not KERNEL_COMMANDS & PLAIN_COMMANDS
    for command in ("validate", "report", "schema", "new"):
        assert main([command, "--arch", "cpu", "x"]) == 2
        assert "unrecognized arguments: --arch" in capsys.readouterr().err
    for command in ("run", "regress", "simulate", "upo", "chaos", "example", "bench"):
        subparser = choices[command]
        assert any("--arch" in action.option_strings for action in subparser._actions), command


def test_a_kernel_command_refused_by_its_checks_starts_no_taichi(tmp_path):
    """Each kernel command checks its arguments (and claims its output folder) before Taichi is
    started: a refused one is a one-line error and leaves the runtime unstarted."""
    import json

    commands = [
        ["example", "--dt", "-0.5", "--out", str(tmp_path / "example")],
        ["bench", "--tolerance", "2"],
        ["simulate", "--system", "no-such-plant", "--out", str(tmp_path / "simulate")],
        ["upo", "--system", "duffing", "--rule", "biggest", "--out", str(tmp_path / "upo")],
        ["chaos", "--system", "duffing", "--pairs", "0", "--out", str(tmp_path / "chaos")],
        ["run", str(tmp_path / "missing.toml")],
    ]
    script = (
        "import json, sys; from fomc.cli import main; from fomc.engine import runtime; "
        "codes = [main(c) for c in json.loads(sys.argv[1])]; "
        "print(json.dumps([codes, runtime.current_runtime() is None]))"
    )
    ran = subprocess.run([sys.executable, "-c", script, json.dumps(commands)],
                         capture_output=True, text=True, timeout=300)  # fmt: skip
    codes, no_runtime = json.loads(ran.stdout.strip().splitlines()[-1])
    assert codes == [2] * len(commands), ran.stderr
    assert no_runtime, "Taichi was started"
    assert not any(path.exists() for path in tmp_path.iterdir()), "a refused command wrote"
